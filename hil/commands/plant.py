"""``phoenix-hil plant``: run the plant process (vehicle + seaway over Zenoh) until stopped.

Runs until SIGINT/SIGTERM (or, realtime with ``--duration``, until that much simulated
time), then closes every Zenoh entity and the session and prints a one-line JSON summary.
Keys and payloads: see :mod:`plant.server` and :mod:`drivers.plant_link`.

Examples::

    phoenix-hil plant --lockstep                         # loopback tcp/127.0.0.1:7447
    phoenix-hil plant --realtime --listen tcp/0.0.0.0:7447   # reachable from other hosts
    phoenix-hil plant --connect tcp/ROUTER:7447          # through a zenoh router
    phoenix-hil plant --realtime --can socketcan:can0    # motor controllers on a real bus
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading

from drivers.zenoh_config import (
    DEFAULT_LEASE_MS,
    LOCKSTEP_LEASE_MS,
    LOOPBACK_ENDPOINT,
    MODES,
    parse_endpoint,
)
from hil.cli import (
    UsageError,
    add_cpu_hold_argument,
    add_json_argument,
    add_scenario_argument,
    positive_float,
    write_json,
)
from hil.scenario import DEFAULT_SCENARIO


def _endpoint(option: str):
    def parse(text: str) -> str:
        try:
            return parse_endpoint(text, option)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def _substeps(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--substeps must be an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"--substeps must be >= 1, got {text!r}")
    return v


def can_spec(text: str) -> dict:
    """argparse ``type=`` of ``--can``: :func:`drivers.motor_can.parse_can_spec`."""
    from drivers.motor_can import CanSpecError, parse_can_spec

    try:
        return parse_can_spec(text)
    except CanSpecError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


CAN_HELP = ("python-can bus of the motor controllers as INTERFACE:CHANNEL[,key=value...] "
            "(python-can's interface names), e.g. socketcan:can0, "
            "pcan:PCAN_USBBUS1,bitrate=500000, zenoh:KEY,listen=tcp/127.0.0.1:7450; default: "
            "CAN over Zenoh on phoenix/<vehicle>/can/motor of the plant's own session")


def run(args: argparse.Namespace) -> int:
    from drivers.motor_can import CanSpecError
    from firmware_sim.rt import CpuLatencyHold
    from hil.commands.sim import scenario_and_faults_from_args
    from hil.world import world_from_scenario
    from plant.faults import KINDS as PLANT_FAULT_KINDS
    from plant.server import PlantCore, PlantServer, plant_keys

    scenario, plan = scenario_and_faults_from_args(args)  # [[faults]], then --fault
    plant_side = tuple(f for f in plan if f.kind in PLANT_FAULT_KINDS)
    try:
        plant_keys(args.vehicle)
    except ValueError as exc:
        raise UsageError(f"--vehicle: {exc}") from None
    try:
        world = world_from_scenario(scenario, substeps=args.substeps, faults=plant_side)
    except ValueError as exc:
        raise UsageError(f"--scenario: {exc}") from None
    substeps = args.substeps or scenario.run.plant_substeps
    core = PlantCore(world, 1.0 / scenario.run.control_rate_hz, substeps)
    listen = tuple(args.listen or ([] if args.connect else [LOOPBACK_ENDPOINT]))
    mode = "realtime" if args.realtime else "lockstep"
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        server = PlantServer(core, mode=mode, vehicle_name=args.vehicle, listen=listen,
                             connect=tuple(args.connect or ()), session_mode=args.session_mode,
                             lease_ms=args.lease_ms, scenario=scenario.name,
                             seed=scenario.run.seed, can_bus=args.can)
        try:
            server.open()
        except CanSpecError as exc:  # named, and nothing left open (open() closes first)
            raise UsageError(str(exc)) from None
        except OSError as exc:
            print(f"phoenix-hil plant: error: {exc}", file=sys.stderr)
            return 1
        policy = None
        if args.realtime:
            from firmware_sim.rt import set_policy

            policy = set_policy(args.priority)
        hold = None if args.no_cpu_hold else CpuLatencyHold()
        held = None if hold is None else hold.held  # (released at the end)
        try:
            where = ", ".join([f"listen {e}" for e in listen] +
                              [f"connect {e}" for e in args.connect or ()])
            print(f"phoenix-hil plant: ready vehicle={args.vehicle} mode={mode} {where} "
                  f"scenario={scenario.name} seed={scenario.run.seed} "
                  f"can={server.can_bus_text}", flush=True)
            duration = args.plant_duration if args.realtime else None
            server.serve(stop, duration)
        finally:
            if hold is not None:
                hold.release()
            server.close()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    summary = {"scenario": scenario.name, "seed": scenario.run.seed,
               "policy": policy.note if policy else "lockstep (no pacing)",
               "cpu_latency_held": held,
               "cpu_latency_note": None if hold is None else hold.note,
               "faults": [f.as_dict() for f in plant_side], **server.summary()}
    print(json.dumps({"plant_summary": summary}, sort_keys=True), flush=True)
    write_json(summary, args.json)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from hil.commands.sim import add_override_arguments

    p = sub.add_parser(
        "plant",
        help="run the plant process (vehicle + seaway) linked over Zenoh",
        description="Serve the vehicle and seaway of SCENARIO over Zenoh until SIGINT/SIGTERM: "
        "truth on phoenix/<vehicle>/truth, motor CAN on phoenix/<vehicle>/can/motor, lockstep "
        "steps on phoenix/<vehicle>/step. Loopback only unless --listen/--connect say "
        "otherwise; multicast scouting off.",
    )
    add_scenario_argument(p, default=DEFAULT_SCENARIO)
    group = p.add_mutually_exclusive_group()
    group.add_argument("--realtime", action="store_true",
                       help="pace to the wall clock (absolute deadlines)")
    group.add_argument("--lockstep", action="store_true",
                       help="advance one control period per step request (default)")
    p.add_argument("--listen", action="append", metavar="ENDPOINT", type=_endpoint("--listen"),
                   help=f"zenoh endpoint to listen on (repeatable; default {LOOPBACK_ENDPOINT} "
                   "unless --connect is given), e.g. tcp/0.0.0.0:7447")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   type=_endpoint("--connect"),
                   help="zenoh endpoint to connect to, e.g. a router's tcp/HOST:7447 (repeatable)")
    p.add_argument("--session-mode", choices=MODES, default="peer",
                   help="zenoh session mode (default peer; client to go through a router)")
    p.add_argument("--vehicle", default="phoenix", metavar="NAME",
                   help="vehicle name: keys live under phoenix/NAME/ (default phoenix)")
    p.add_argument("--substeps", type=_substeps, metavar="N",
                   help="RK4 steps per control period (default: the scenario's run.plant_substeps)")
    p.add_argument("--priority", type=int, metavar="N",
                   help="realtime: run under SCHED_FIFO at priority N (1-99) where permitted "
                   "(falls back to SCHED_OTHER with a note in the summary)")
    p.add_argument("--fault", action="append", metavar="KIND:key=value,...",
                   help="schedule a fault (hil.faults syntax, repeatable), e.g. "
                   "shaft_stopped:target=shaft_stbd,start_s=50; the plant applies the physical "
                   "kinds (shaft_*, thrust_loss, current_step, buoyancy_change, low_battery, "
                   "leak) and ignores the others")
    p.add_argument("--can", type=can_spec, metavar="INTERFACE:CHANNEL", help=CAN_HELP)
    p.add_argument("--lease-ms", type=int, metavar="MS",
                   help=f"zenoh link lease (default {DEFAULT_LEASE_MS} ms realtime, "
                   f"{LOCKSTEP_LEASE_MS} ms lockstep, where the step timeout catches a hung "
                   f"plant)")
    p.add_argument("--duration", dest="plant_duration", type=positive_float("--duration"),
                   metavar="S",
                   help="realtime: stop after S simulated seconds (default: run until stopped)")
    add_override_arguments(p, duration=False)
    add_cpu_hold_argument(p, "the plant")
    add_json_argument(p)
    p.set_defaults(handler=run)
