"""Benchmark: 8 Hz realtime deadlines under CPU load (issue 5 "must hold", long form).

Runs the executive (demo wiring, both computers, MCAP logger) in realtime for --duration
seconds (default 600 = 10 minutes) with --hogs busy-loop processes (default 2, one per core
of this machine), then prints per-role missed deadlines and lateness p50/p99/max.
Goals: 0 missed; clock lateness p99 <= 0.2 ms with SCHED_FIFO, <= 5 ms without.

Run: python3 bench/bench_deadline.py [--duration S] [--hogs N] [--no-fifo] [--spin-us US]
     [--both]   (--both: FIFO run, then a SCHED_OTHER run, printed side by side)
     [--watchdog PERIODS] (default 40: a stall is measured, not turned into a fault)
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from firmware_sim.demo import demo_config
from firmware_sim.supervisor import Executive

HOG = "while True: pass"


def one_run(duration: float, hogs: int, fifo: bool, spin_us: float,
            watchdog: float) -> dict:
    with tempfile.TemporaryDirectory() as d:
        cfg = demo_config(mode="realtime", log=str(Path(d) / "bench.mcap"),
                          priority=80 if fifo else None, task_priority=60 if fifo else None,
                          spin_us=spin_us)
        # measure lateness, do not stop at the first stall (the default watchdog would)
        cfg = dataclasses.replace(cfg, watchdog_periods=watchdog)
        procs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(hogs)]
        try:
            ex = Executive(cfg)
            ex.start()
            s = ex.run(duration=duration)
        finally:
            for p in procs:
                p.kill()
                p.wait()
    return s


def report(label: str, s: dict, fifo: bool) -> bool:
    c = s["timing"]["clock"]
    goal = 0.2 if fifo else 5.0
    missed = sum(t["missed"] + t["overruns"] for t in s["timing"].values())
    ok = missed == 0 and s["exit_code"] == 0 and c["late_p99_ms"] <= goal
    print(f"\n{label}: {c['runs']} ticks, reason {s['reason']!r}, policy: {c['msg']}")
    print(f"  {'role':14s} {'runs':>6s} {'missed':>6s} {'overrun':>7s} {'late p50':>9s} "
          f"{'p99':>8s} {'max':>8s} {'exec p99':>9s}  (ms)")
    for role, t in s["timing"].items():
        print(f"  {role:14s} {t['runs']:6d} {t['missed']:6d} {t['overruns']:7d} "
              f"{t['late_p50_ms']:9.3f} {t['late_p99_ms']:8.3f} {t['late_max_ms']:8.3f} "
              f"{t['exec_p99_ms']:9.3f}")
    steal = s.get("host_steal_ms")
    print(f"  clock lateness p99 {c['late_p99_ms']:.3f} ms vs goal <= {goal} ms; "
          f"missed+overruns {missed}: {'OK' if ok else 'MISS'}; host steal during the run "
          f"{'n/a' if steal is None else f'{steal:.0f} ms'}")
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--hogs", type=int, default=2)
    ap.add_argument("--no-fifo", action="store_true")
    ap.add_argument("--spin-us", type=float, default=0.0)
    ap.add_argument("--both", action="store_true")
    ap.add_argument("--watchdog", type=float, default=40.0,
                    help="watchdog_periods for the run (default 40: 5 s of stall)")
    a = ap.parse_args()
    print(f"load average before start {os.getloadavg()[0]:.2f}; {a.hogs} CPU hogs; "
          f"{a.duration:g} s at 8 Hz")
    runs = [True, False] if a.both else [not a.no_fifo]
    ok = True
    for fifo in runs:
        s = one_run(a.duration, a.hogs, fifo, a.spin_us, a.watchdog)
        ok &= report("SCHED_FIFO" if fifo else "SCHED_OTHER", s, fifo)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
