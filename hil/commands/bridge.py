"""``phoenix-hil bridge``: the instrument emulators standalone, on real serial ports.

The bench's sensor side (README "On the bench"): the device bridge
(:mod:`hil.device_bridge`) fed by a running realtime plant's truth over Zenoh, each named
device on a serial port or pyserial URL (``--port dvl=/dev/ttyUSB0``, ``socket://``,
``rfc2217://``, or ``tcplisten://HOST:PORT`` to serve the line on a TCP port that the
vehicle opens as ``socket://HOST:PORT``) at its own baud rate and framing, answering the
instrument's command dialogue there; the devices not named on ptys. Prints
``ports {device: path-or-URL}`` at once, ``ready {...}`` once linked to the plant, log
lines (a port lost, reopened) on stderr, and at the end (SIGINT/SIGTERM) one
``stats {...}`` line (bytes in/out/dropped, frames, port losses and reopens per device).

Exit codes: 0 stopped by a signal, 1 the bridge failed (no plant, a plant in lockstep),
2 bad usage - a device or port that does not exist, is busy or cannot be opened, named in
the message, with nothing left running.
"""

from __future__ import annotations

import argparse
import json
import sys

from drivers.zenoh_config import LOOPBACK_ENDPOINT, parse_endpoint
from hil.cli import UsageError, add_json_argument, add_scenario_argument, positive_float
from hil.scenario import DEFAULT_SCENARIO


def run(args: argparse.Namespace) -> int:
    from hil.children import HilError
    from hil.commands.sim import scenario_and_faults_from_args
    from hil.device_bridge import PortError, parse_port_specs
    from hil.device_bridge import run as run_bridge
    from hil.fault_routes import fault_arg
    from hil.firmware_params import device_settings
    from plant.faults import KINDS as PLANT_KINDS

    try:
        urls = parse_port_specs(args.port or [])
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        endpoint = parse_endpoint(args.plant, "--plant")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    scenario, plan = scenario_and_faults_from_args(args)
    try:
        settings = device_settings(scenario)
    except HilError as exc:
        raise UsageError(str(exc)) from None
    faults = [fault_arg(f) for f in plan if f.kind not in PLANT_KINDS]
    stdout = sys.stdout
    stats: dict = {}

    class Tee:  # the bridge's protocol lines go to stdout; the final stats to --json too
        def write(self, text: str) -> int:
            if text.startswith("stats "):
                stats.update(json.loads(text[6:]))
            return stdout.write(text)

        def flush(self) -> None:
            stdout.flush()

    sys.stdout = Tee()
    try:
        code = run_bridge([endpoint], args.vehicle, "realtime", scenario.run.seed,
                          1.0 / scenario.run.control_rate_hz, settings, args.wait, faults,
                          urls, control=False)
    except PortError as exc:
        raise UsageError(str(exc)) from None
    finally:
        sys.stdout = stdout
    if args.json is not None and stats:
        from hil.cli import write_json

        write_json(stats, args.json)
    return code


def register(sub: argparse._SubParsersAction) -> None:
    from hil.commands.sim import add_override_arguments

    p = sub.add_parser(
        "bridge",
        help="the instrument emulators on real serial ports, fed by a running plant",
        description="Run the device bridge standalone (realtime): DVL, ADV, TCM2, depth, "
        "leak and battery emulators fed by the truth of the realtime plant at --plant, "
        "each --port DEVICE=URL on that serial port or pyserial URL at the device's baud "
        "rate, answering its command dialogue; the other devices on ptys (paths printed). "
        "URLs: /dev/ttyUSB0, socket://HOST:PORT (connect to a TCP serial server), "
        "rfc2217://HOST:PORT, tcplisten://HOST:PORT (serve the line on TCP; the vehicle "
        "opens socket://HOST:PORT). A port lost mid-run is logged and reopened when it "
        "returns. Stop with Ctrl-C or SIGTERM.",
    )
    add_scenario_argument(p, default=DEFAULT_SCENARIO)
    p.add_argument("--plant", default=LOOPBACK_ENDPOINT, metavar="ENDPOINT",
                   help=f"zenoh endpoint of the running realtime plant (phoenix-hil plant "
                   f"--realtime); default {LOOPBACK_ENDPOINT}")
    p.add_argument("--port", action="append", metavar="DEVICE=URL",
                   help="put DEVICE (dvl, adv, tcm2, depth, leak, battery) on this serial port "
                   "or pyserial URL (repeatable)")
    p.add_argument("--vehicle", default="phoenix", metavar="NAME",
                   help="vehicle name of the plant's keys (default phoenix)")
    p.add_argument("--wait", type=positive_float("--wait"), default=60.0, metavar="S",
                   help="how long to wait for the plant (s, default 60)")
    p.add_argument("--fault", action="append", metavar="SPEC",
                   help="device or plant-link fault (hil.faults syntax, repeatable), e.g. "
                   "garbage:target=adv,start_s=20,rate=0.01; plant kinds are ignored")
    add_override_arguments(p, duration=False)
    add_json_argument(p)
    p.set_defaults(handler=run)
