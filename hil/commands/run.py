"""``phoenix-hil run``: the full hardware-in-the-loop stack (plant, devices, executive).

Starts the plant process (unless ``--plant ENDPOINT`` names a running one), the device
bridge (emulators on ptys) and the executive (the Phoenix's tasks), waits until every part
reports ready, runs ``--duration`` seconds of vehicle time in lockstep (as fast as it goes,
deterministic) or realtime (wall clock, 8 Hz), then stops everything (also on Ctrl-C) and
writes DIR/run.mcap (every bus field every tick), DIR/run.png and DIR/summary.json (or
``--json FILE``). Protocol and processes: :mod:`hil.runner`.

On the bench (README "On the bench"): ``--can INTERFACE:CHANNEL`` puts the motor task on
any python-can bus (with ``--plant``: the plant started with its own ``--can``; a
non-Zenoh bus is opened once first, so a bus that cannot open exits 2 naming it);
``--realtime --serial LINE=URL`` makes that sensor task configure and read the real
instrument at URL instead of the bridge's emulator (refused in lockstep, exit 2).

Missions: ``--mission FILE|NAME`` flies a mission file (hil.mission; the shipped ones in
hil/missions/ by name, e.g. ``auvfest-1104-12``) through the same stack: the firmware's
mission manager, dead reckoning and sliding-mode autopilots; the scenario is the
mission's ``scenario`` unless one is given, the duration the mission's unless
``--duration`` is; the summary gets the legs' outcomes (``mission``) and DIR/track.png
the north/east track. A bad mission file exits 2 naming its line and field, before any
process starts.

Exit codes: 0 run completed (or stopped by Ctrl-C), 1 a part failed (the reason is printed
and in ``exit_reason``), 2 bad usage (names the option).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hil.cli import (
    UsageError,
    add_cpu_hold_argument,
    add_json_argument,
    add_scenario_argument,
    positive_float,
    write_json,
)
from hil.scenario import DEFAULT_SCENARIO

PRINTED = ("position_std_m", "ground_velocity_std_mps", "fluid_velocity_std_mps", "drr",
           "rpm_std_norm", "rpm_max_abs", "mode", "ticks", "wall_s", "speedup",
           "deadline_misses", "lateness_p99_ms", "exit_reason")


SERIAL_LINKS = {"dvl": "dvl", "adv": "adv", "compass": "tcm2", "tcm2": "tcm2",
                "depth": "depth", "leak": "leak", "battery": "battery"}
"""``--serial`` names (sensor or line) -> the line (:data:`LINK_NAMES` order)."""


def serial_from_args(args: argparse.Namespace) -> dict[str, str]:
    """``--serial LINE=URL`` -> {line: URL}, each URL opened once and closed to check it
    (UsageError naming it: absent, busy, a URL pyserial cannot open); realtime only."""
    import serial

    from drivers.serial_link import open_serial

    out: dict[str, str] = {}
    for spec in args.serial or []:
        name, sep, url = spec.partition("=")
        line = SERIAL_LINKS.get(name.strip())
        if not sep or not url.strip() or line is None:
            raise UsageError(f"--serial {spec!r}: expected LINE=URL with LINE one of "
                             f"{', '.join(SERIAL_LINKS)}, e.g. dvl=/dev/ttyUSB0")
        if line in out:
            raise UsageError(f"--serial {spec!r}: {name} given twice")
        out[line] = url.strip()
    if out and not args.realtime:
        raise UsageError(f"--serial {next(iter(out))}: a real instrument works in realtime "
                         f"only (lockstep reads exactly the bytes the device bridge reports "
                         f"writing); add --realtime")
    for line, url in out.items():
        try:
            open_serial(url, timeout=0, exclusive=True).close()
        except (serial.SerialException, OSError, ValueError) as exc:
            raise UsageError(f"--serial {line}={url}: cannot open {url!r}: {exc}") from None
    return out


def mission_from_args(args: argparse.Namespace):
    """The ``--mission`` file parsed and validated (None without it); a bad file is a
    UsageError naming its line and field (exit 2)."""
    from hil.mission import MissionError, load

    if getattr(args, "mission", None) is None:
        if getattr(args, "no_shortest_turn", False):
            raise UsageError("--no-shortest-turn: only with --mission")
        return None
    try:
        mission = load(args.mission)
    except MissionError as exc:
        raise UsageError(f"--mission: {exc}") from None
    if args.no_shortest_turn:
        from dataclasses import replace

        mission = replace(mission, shortest_turn=False)
    return mission


def print_mission(m: dict) -> None:
    """One line per leg of a flown mission (hil.mission_report.summary)."""
    print(f"{'mission':26s} {m['name']} (shortest_turn={m['shortest_turn']}): "
          f"{m['arrived']} waypoints arrived, timed out: {m['timed_out'] or 'none'}")
    for r in m["legs"]:
        tgt = "" if r["target"] is None else f" to ({r['target'][0]:g}, {r['target'][1]:g})"
        dur = "-" if r["duration_s"] is None else f"{r['duration_s']:.1f} s"
        dist = "" if r["true_distance_m"] is None else f", {r['true_distance_m']:.2f} m off"
        print(f"  leg {r['leg'] + 1:2d} {r['kind']:8s}{tgt}: {r['outcome']} after {dur}{dist}")


def run(args: argparse.Namespace) -> int:
    from drivers.zenoh_config import parse_endpoint
    from hil.commands.sim import overrides_from_args, scenario_and_faults_from_args
    from hil.runner import HilRun, RunConfig
    from hil.runner import run as run_hil
    from hil.scenario import DEFAULT_SCENARIO as default

    mission = mission_from_args(args)  # a bad mission file -> exit 2, line and field named
    if mission is not None and not (args.scenario_pos or args.scenario_opt):
        args.scenario_pos = mission.scenario
    # unknown scenario, bad override or bad fault (the file's [[faults]] or --fault) -> exit 2
    # naming it, before any process starts
    scenario_and_faults_from_args(args)
    from hil.cli import scenario_argument

    name = scenario_argument(args) or default
    if args.plant is not None:
        try:
            parse_endpoint(args.plant, "--plant")
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    if args.fault and args.plant is not None:
        raise UsageError("--fault: faults go to the plant this run starts; give them to the "
                         "external plant (phoenix-hil plant --fault ...) instead")
    serial_urls = serial_from_args(args)
    if args.can is not None and args.plant is None and args.can["interface"] in (
            "virtual", "zenoh"):
        raise UsageError(f"--can {args.can['interface']}: the plant this run starts is "
                         f"another process (virtual is in-process only; two zenoh buses of "
                         f"one spec would both listen or both dial): start the plant with "
                         f"its own --can and give --plant ENDPOINT")
    if args.can is not None and args.can["interface"] != "zenoh":  # named now (exit 2), not
        from drivers.motor_can import CanSpecError, open_can_spec  # by a child at boot

        try:
            open_can_spec(args.can).shutdown()
        except CanSpecError as exc:
            raise UsageError(str(exc)) from None
    out_dir = args.out if args.out is not None else Path("out") / f"run-{Path(name).stem}"
    overrides = overrides_from_args(args)
    if mission is not None and "run.duration_s" not in overrides:
        overrides["run.duration_s"] = mission.run_duration_s()
    if mission is not None and "run.settle_s" not in overrides:
        overrides["run.settle_s"] = 0.0  # a mission has no settling: its legs are the result
    cfg = RunConfig(scenario=name, overrides=overrides, mission=mission, faults=tuple(
                    args.fault or ()),
                    mode="realtime" if args.realtime else "lockstep",
                    out_dir=out_dir, plant=args.plant, vehicle=args.vehicle,
                    status=not args.quiet, plot=not args.no_plot,
                    override_at_s=args.override_at, can=args.can, serial=serial_urls,
                    cpu_latency_hold=not args.no_cpu_hold)
    try:  # the run's configuration (fault routing included) is checked before any process
        configured = HilRun(cfg)
    except ValueError as exc:
        raise UsageError(str(exc) if str(exc).startswith("--") else f"--fault: {exc}") from None
    summary = run_hil(cfg, configured)
    for key in PRINTED:
        v = summary.get(key)
        print(f"{key:26s} {v:.5g}" if isinstance(v, float) else f"{key:26s} {v}")
    if "mission" in summary:
        print_mission(summary["mission"])
    print(f"{'written to':26s} {out_dir}")
    write_json(summary, args.json)
    if summary["exit_code"]:
        print(f"phoenix-hil run: error: {summary['exit_reason']}", file=sys.stderr)
        for name, lines in summary.get("stderr_tail", {}).items():
            if lines:  # the children's stderr is captured: show how it ended
                print(f"--- {name} stderr (last {len(lines)} lines):", *lines, sep="\n",
                      file=sys.stderr)
    return int(summary["exit_code"])


def register(sub: argparse._SubParsersAction) -> None:
    from hil.commands.plant import CAN_HELP, can_spec
    from hil.commands.sim import add_override_arguments

    p = sub.add_parser(
        "run",
        help="hardware in the loop: plant + serial devices + executive, every link real",
        description="Run SCENARIO with the firmware emulator (executive, DCC) holding station "
        "against the plant process over Zenoh, sensor bytes on ptys and motor commands as CAN "
        "frames; writes the MCAP log, a plot and a JSON summary.",
    )
    add_scenario_argument(p, default=DEFAULT_SCENARIO)
    group = p.add_mutually_exclusive_group()
    group.add_argument("--realtime", action="store_true", help="wall-clock 8 Hz")
    group.add_argument("--lockstep", action="store_true",
                       help="step by step, as fast as possible, deterministic (default)")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="directory for run.mcap, run.png and summary.json "
                   "(default: out/run-SCENARIO)")
    p.add_argument("--plant", metavar="ENDPOINT",
                   help="use the plant already running at this zenoh endpoint, e.g. "
                   "tcp/HOST:7447 (default: start one on a free loopback port)")
    p.add_argument("--vehicle", default="phoenix", metavar="NAME",
                   help="vehicle name of the plant's keys (default phoenix)")
    p.add_argument("--fault", action="append", metavar="SPEC",
                   help="inject a fault (repeatable; hil.faults syntax, e.g. "
                   "shaft_stopped:target=shaft_stbd,start_s=50): physical kinds act in the "
                   "plant, device kinds (garbage:target=adv,...) in the device bridge")
    p.add_argument("--override-at", type=positive_float, metavar="S",
                   help="operator's drive-home override of a leak/low-battery abort from S s "
                   "of sim time on (safety_override)")
    p.add_argument("--can", type=can_spec, metavar="INTERFACE:CHANNEL",
                   help="the motor task's python-can bus (and the plant's, when this run "
                   "starts the plant): " + CAN_HELP.split(" as ", 1)[1])
    p.add_argument("--serial", action="append", metavar="LINE=URL",
                   help="realtime only: the sensor task of LINE (dvl, adv, compass, depth, "
                   "leak, battery) reads the real instrument at this serial port / pyserial "
                   "URL instead of the emulator, configured through the same command "
                   "dialogue (repeatable); refused in lockstep (exit 2)")
    p.add_argument("--mission", metavar="FILE|NAME",
                   help="fly a mission file (TOML; shipped: auvfest-1104-12, "
                   "auvfest-1104-13, auvfest-triangle): the scenario defaults to the "
                   "mission's, the duration to the mission's; writes DIR/track.png")
    p.add_argument("--no-shortest-turn", action="store_true",
                   help="with --mission: the sea-trial bug, heading commands not turned the "
                   "shortest way (the mission file's shortest_turn = false; Table D.1's "
                   "timeout at (100, -85))")
    p.add_argument("--no-plot", action="store_true", help="skip run.png")
    add_cpu_hold_argument(p, "the run")
    p.add_argument("--quiet", action="store_true",
                   help="no live progress line (sim time, percent, speed-up, ETA on stderr: "
                   "a bar on a terminal, a line every 10 %% on a pipe)")
    add_override_arguments(p)
    add_json_argument(p)
    p.set_defaults(handler=run)
