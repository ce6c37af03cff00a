"""Benchmark: the executive's own cost (issue 5).

* bus: write / read of one scalar field, snapshot of every field of a 9-field (demo) and a
  33-field bus, and the raw copy of the whole data region (the logger's path);
* lockstep: wall time of one ``Executive.step()`` (tick request -> every stage released,
  run, done -> tick done for every writer; a logger's snapshot overlaps) with no-op tasks,
  for several wirings. Goal < 200 us per tick (the executive adds < 2 % to a
  10x-real-time HIL budget of 12.5 ms per 8 Hz tick, 16 % to the 1.25 ms of 100x).
  Lockstep runs every process SCHED_OTHER (see task.effective_priority). Beside it the
  CPU (user + system, from /proc) per tick of the stepping process and per run of one
  task process: with no-op tasks that is the task framework's own cost.

Run: python3 bench/bench_executive.py [--ticks N]. Prints measured values side by side.
Machine load matters a lot (a wake-up behind other runnable processes costs ms): the load
average is printed with the results.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from profile_hil import cpu_s  # bench/ is the script's directory

from firmware_sim import rt
from firmware_sim.bus import Bus
from firmware_sim.demo import DEMO_FIELDS, demo_config, noop_config
from firmware_sim.schema import Field, Schema
from firmware_sim.supervisor import Executive


def _per_call(fn, n: int) -> float:
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1e6


def _bench_bus_one(label: str, fields: tuple[Field, ...], n: int) -> None:
    with Bus.create(Schema(fields, roles=("w",))) as bus:
        name = fields[0].name
        names = bus.schema.names
        wall = {f.name: (np.zeros(f.shape) if f.shape else 0.0) for f in fields
                if f.dtype == "f8"}
        w1 = _per_call(lambda: bus.write({name: 1.0}, 1, 0.1), n)
        r1 = _per_call(lambda: bus.read((name,)), n)
        snap = _per_call(lambda: bus.read(names), n // 4)
        raw = _per_call(bus.raw_data, n)
        wa = _per_call(lambda: bus.write(wall, 1, 0.1), n // 4)
    print(f"  {label:14s} write 1 field {w1:6.2f}  read 1 field {r1:6.2f}  "
          f"snapshot all {snap:6.2f} ({snap / len(fields):.2f}/field)  "
          f"write all f8 ({len(wall)}) {wa:6.2f}  raw copy {raw:6.2f}")


def bench_bus(n: int = 20000) -> None:
    print("bus (one process, hot cache), us per call")
    _bench_bus_one("demo 9 fields", DEMO_FIELDS, n)
    _bench_bus_one("33 scalars", tuple(Field(f"x{i}", writer="w") for i in range(33)), n)


def bench_lockstep(ticks: int) -> None:
    print(f"\nlockstep tick cost (Executive.step), {ticks} ticks, us")
    print(f"  {'wiring':44s} {'stages':>6s} {'mean':>7s} {'p50':>7s} {'p99':>7s} {'goal':>6s}"
          f" {'step CPU':>8s} {'CPU/run':>8s}")
    cases = [
        ("1 no-op task, SCHED_OTHER", noop_config(1)),
        ("4 independent no-op tasks, SCHED_OTHER", noop_config(4)),
        ("4 chained no-op tasks, SCHED_OTHER", noop_config(4, chain=True)),
        ("8 chained no-op tasks, SCHED_OTHER", noop_config(8, chain=True)),
        ("demo wiring (8 tasks doing bus I/O)", demo_config(mode="lockstep")),
    ]
    for label, cfg in cases:
        ex = Executive(cfg)
        ex.start()
        try:
            ex.step(50)  # warm up
            pids = [ex.bus.stats(t.name).get("pid") for t in ex.plan.tasks]
            runs = sum(ticks // t.divisor for t in ex.plan.tasks)
            c0, s0 = sum(cpu_s(p) for p in pids), sum(os.times()[:2])
            dt = np.empty(ticks)
            for i in range(ticks):
                t = rt.now_ns()
                ex.step()
                dt[i] = (rt.now_ns() - t) / 1e3
            step_cpu = (sum(os.times()[:2]) - s0) / ticks * 1e6
            run_cpu = (sum(cpu_s(p) for p in pids) - c0) / runs * 1e6
        finally:
            s = ex.stop("bench")
        assert s["exit_code"] == 0 and not s["leftover_names"], s["reason"]
        p50, p99 = np.percentile(dt, [50, 99])
        print(f"  {label:44s} {len(ex.plan.stages):6d} {dt.mean():7.1f} {p50:7.1f} "
              f"{p99:7.1f} {'ok' if dt.mean() < 200 else 'MISS':>6s} {step_cpu:8.1f} "
              f"{run_cpu:8.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=2000)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus")
    bench_bus()
    bench_lockstep(args.ticks)


if __name__ == "__main__":
    main()
