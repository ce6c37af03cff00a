"""``phoenix-hil bus``: the executive's shared-memory bus.

* ``bus dump``   live, top-like view of every bus field and the per-task timing of a
  running executive (``--once`` prints one frame);
* ``bus list``   running buses (their name prefixes);
* ``bus demo``   run the executive with the demonstration wiring (trivial tasks, both
  computers, optional MCAP log) in realtime or lockstep and print the run summary.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from hil.cli import (
    UsageError,
    add_json_argument,
    nonneg_float,
    nonneg_int,
    positive_float,
    positive_int,
    write_json,
)

_MODES = {0: "realtime", 1: "lockstep"}


def _running() -> list[str]:
    from firmware_sim.bus import leftovers, pid_alive

    out = []
    for e in leftovers():
        m = re.match(r"^(phx\.(\d+)\.[0-9a-f]+)\.bus$", e)
        if m and pid_alive(int(m.group(2))):
            out.append("/" + m.group(1))
    return out


def _fmt_value(v: Any) -> str:
    if isinstance(v, np.ndarray):
        return "[" + " ".join(_fmt_value(x.item()) for x in v.reshape(-1)[:6]) + \
            (" ...]" if v.size > 6 else "]")
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _ms(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def timing_table(timing: dict[str, dict]) -> list[str]:
    """Per-role timing lines (lateness and execution time p50/p99/max in ms)."""
    head = (f"{'role':14s} {'state':8s} {'runs':>6s} {'overrun':>7s} {'missed':>6s} "
            f"{'late p50':>8s} {'p99':>7s} {'max':>7s} {'exec p50':>8s} {'p99':>7s} "
            f"{'max':>7s}  note")
    lines = [head]
    for role, s in timing.items():
        lines.append(
            f"{role:14s} {str(s['state']):8s} {s['runs']:6d} {s['overruns']:7d} "
            f"{s['missed']:6d} {_ms(s['late_p50_ms']):>8s} {_ms(s['late_p99_ms']):>7s} "
            f"{_ms(s['late_max_ms']):>7s} {_ms(s['exec_p50_ms']):>8s} "
            f"{_ms(s['exec_p99_ms']):>7s} {_ms(s['exec_max_ms']):>7s}  {s['msg']}")
    return lines


def dump_frame(bus) -> str:
    """One frame of ``bus dump`` (header, fields, timing) as text."""
    from firmware_sim.bus import STATE_NAMES
    from firmware_sim.task import TASK_STATE_NAMES

    h = bus.header()
    snap = bus.snapshot()
    tick = h["tick"]
    lines = [f"bus {bus.prefix}  state {STATE_NAMES.get(h['state'], h['state'])}  mode "
             f"{_MODES.get(h['mode'], h['mode'])}  tick {tick}  time {h['time']:.3f} s  "
             f"done {h['ticks_done']}  lock recoveries {h['recoveries']}",
             "",
             f"{'field':16s} {'value':>28s} {'unit':8s} {'writer':14s} {'seq':>7s} "
             f"{'age':>5s}"]
    for f in bus.schema.fields:
        s = snap[f.name]
        val = _fmt_value(s.value) if s.valid else "(invalid)"
        age = str(tick - s.tick) if s.valid else "-"
        lines.append(f"{f.name:16s} {val:>28s} {f.unit:8s} {f.writer:14s} {s.seq:7d} "
                     f"{age:>5s}")
    lines.append("")
    timing = {}
    for role in bus.schema.roles:
        t = bus.stats(role).summary()
        t["state"] = TASK_STATE_NAMES.get(t["state"], t["state"])
        timing[role] = t
    lines += timing_table(timing)
    return "\n".join(lines)


def run_dump(args: argparse.Namespace) -> int:
    from firmware_sim.bus import Bus, BusError

    prefix = args.bus
    if prefix is None:
        found = _running()
        if not found:
            print("no running bus", file=sys.stderr)
            return 1
        if len(found) > 1:
            raise UsageError(f"--bus: several buses running, name one of {', '.join(found)}")
        prefix = found[0]
    if not prefix.startswith("/"):
        prefix = "/" + prefix
    try:
        bus = Bus.attach(prefix)
    except BusError as exc:
        raise UsageError(f"--bus: {exc}") from None
    tty = sys.stdout.isatty() and not args.once
    try:
        n = 0
        while True:
            frame = dump_frame(bus)
            print(("\x1b[H\x1b[2J" if tty else "") + frame, flush=True)
            n += 1
            if args.once or (args.count and n >= args.count):
                return 0
            time.sleep(args.interval)
    except KeyboardInterrupt:
        return 0
    finally:
        bus.close()


def run_list(args: argparse.Namespace) -> int:
    for p in _running():
        print(p)
    return 0


def _parse_kill(text: str | None) -> tuple[str, float] | None:
    if text is None:
        return None
    role, sep, at = text.partition("@")
    try:
        t = float(at) if sep else 1.0
    except ValueError:
        raise UsageError(f"--kill: expected ROLE@SECONDS, got {text!r}") from None
    if not role or t < 0:
        raise UsageError(f"--kill: expected ROLE@SECONDS, got {text!r}")
    return role, t


def run_demo(args: argparse.Namespace) -> int:
    from firmware_sim.computers import ConfigError
    from firmware_sim.demo import demo_config
    from firmware_sim.supervisor import Executive, ExecutiveFault

    kill = _parse_kill(args.kill)
    try:
        cfg = demo_config(mode=args.mode, period=args.period,
                          log=str(args.log) if args.log else None,
                          sink=str(args.sink) if args.sink else None,
                          priority=None if args.no_fifo else 80, spin_us=args.spin_us,
                          task_priority=None if args.no_fifo else 60)
        ex = Executive(cfg)
    except ConfigError as exc:
        print(f"configuration refused: {exc}", file=sys.stderr)
        return 2
    roles = ["clock", *(t.name for t in ex.plan.tasks)]
    if kill and kill[0] not in roles:
        raise UsageError(f"--kill: unknown role {kill[0]!r}; roles: {', '.join(roles)}")
    try:
        ex.start()
    except ExecutiveFault as exc:
        print(f"start-up failed: {exc}", file=sys.stderr)
        return 1
    print(f"executive running: bus {ex.prefix}  stages {ex.plan.stages}", flush=True)
    t_start = time.monotonic()
    state = {"killed": False}

    def poll(e: Executive) -> None:
        if kill and not state["killed"] and time.monotonic() - t_start >= kill[1]:
            pid = e.pid_of(kill[0])
            os.kill(pid, signal.SIGKILL)
            state["killed"] = True

    if args.mode == "realtime":
        summary = ex.run(duration=args.duration, on_poll=poll)
    else:
        summary = ex.run(ticks=args.ticks, on_poll=poll)
    print(f"reason: {summary['reason']}   ticks: {summary['ticks_done']}   "
          f"exit code: {summary['exit_code']}")
    for n, s in summary["safe_state"].items():
        print(f"safe state: {n} = {s['value']} (commanded by {s['by']})")
    print("\n".join(timing_table(summary["timing"])))
    if summary["leftover_names"]:
        print(f"LEFTOVER shared-memory names: {summary['leftover_names']}")
    write_json(summary, args.json)
    return int(summary["exit_code"])


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bus", help="the executive's shared-memory bus: dump, list, demo",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    bsub = p.add_subparsers(dest="bus_command", metavar="ACTION")
    bsub.required = True

    d = bsub.add_parser("dump", help="live view of the bus fields and task timing")
    d.add_argument("--bus", metavar="PREFIX", help="bus name prefix (default: the only one)")
    d.add_argument("--interval", type=positive_float("--interval"), default=0.5, metavar="S",
                   help="refresh interval, s (default 0.5)")
    d.add_argument("--once", action="store_true", help="print one frame and exit")
    d.add_argument("--count", type=nonneg_int("--count"), default=0, metavar="N",
                   help="stop after N frames (default 0: no limit)")
    d.set_defaults(handler=run_dump)

    ls = bsub.add_parser("list", help="running buses")
    ls.set_defaults(handler=run_list)

    r = bsub.add_parser("demo", help="run the executive with the demo wiring",
                        description="Run the executive (both computers, trivial tasks) and "
                        "print the run summary with per-task timing. Exit 1 on a fault.")
    r.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime")
    r.add_argument("--duration", type=positive_float("--duration"), default=5.0, metavar="S",
                   help="realtime: seconds to run (default 5)")
    r.add_argument("--ticks", type=positive_int("--ticks"), default=80, metavar="N",
                   help="lockstep: ticks to run as fast as possible (default 80)")
    r.add_argument("--period", type=positive_float("--period"), default=0.125, metavar="S",
                   help="tick period, s (default 0.125 = 8 Hz)")
    r.add_argument("--log", type=Path, metavar="FILE", help="MCAP log of every field")
    r.add_argument("--sink", type=Path, metavar="FILE", help="motor command sink (text)")
    r.add_argument("--no-fifo", action="store_true", help="do not ask for SCHED_FIFO")
    r.add_argument("--spin-us", type=nonneg_float("--spin-us"), default=0.0, metavar="US",
                   help="clock: spin this long before each deadline (default 0)")
    r.add_argument("--kill", metavar="ROLE@S",
                   help="fault drill: SIGKILL the process of ROLE (a task or the clock; in "
                   "lockstep a task's computer's shared process) after S s")
    add_json_argument(r)
    r.set_defaults(handler=run_demo)
