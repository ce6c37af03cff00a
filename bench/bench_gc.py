"""Benchmark: what the cyclic garbage collector costs a realtime run (issue 13, item 4).

A full (generation-2) collection of a process that imported numpy, scipy, filterpy,
matplotlib and zenoh walks ~10^5 container objects and takes 100-270 ms on this kind of
machine: one such collection in a realtime task is a missed deadline. It comes once the
loop's survivors grow by a quarter of the old generation; every long-running process now
freezes its heap once start-up is over (firmware_sim.rt.freeze_heap), so a full collection
walks only what the loop keeps.

Part 1 (always): in this process, with the project's imports, the time of one full
collection before and after ``gc.freeze()``.
Part 2 (``--duration S`` > 0, default 60): the full HIL stack in realtime twice, side by
side, with and without the freeze (RunConfig.gc_freeze), printing each role's collections
and longest pause (firmware_sim.rt.GcWatch), the runner's, and the missed deadlines and
clock lateness.

Run: python3 bench/bench_gc.py [--duration S] [--scenario NAME]
"""

from __future__ import annotations

import argparse
import gc
import tempfile
import time
from pathlib import Path


def full_collection_ms() -> tuple[int, float, float]:
    """(tracked objects, full collection ms unfrozen, ms frozen) in this process."""
    import filterpy.kalman  # noqa: F401
    import matplotlib  # noqa: F401
    import scipy.linalg  # noqa: F401
    import scipy.signal  # noqa: F401
    import zenoh  # noqa: F401

    import hil.runner  # noqa: F401

    gc.collect()
    n = len(gc.get_objects())
    t = time.perf_counter()
    gc.collect()
    unfrozen = (time.perf_counter() - t) * 1e3
    gc.freeze()
    t = time.perf_counter()
    gc.collect()
    frozen = (time.perf_counter() - t) * 1e3
    gc.unfreeze()
    return n, unfrozen, frozen


def hil_run(duration: float, scenario: str | None, freeze: bool) -> dict:
    from hil.runner import RunConfig, run

    with tempfile.TemporaryDirectory() as d:
        return run(RunConfig(scenario=scenario, mode="realtime", out_dir=Path(d), plot=False,
                             overrides={"run.duration_s": duration, "run.settle_s": 3.0},
                             gc_freeze=freeze))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=60.0,
                    help="seconds of each realtime HIL run (0: part 1 only)")
    ap.add_argument("--scenario", default=None)
    a = ap.parse_args()
    n, unfrozen, frozen = full_collection_ms()
    print(f"full collection with the project's imports ({n} tracked objects): "
          f"{unfrozen:.1f} ms unfrozen, {frozen:.3f} ms frozen "
          f"(x{unfrozen / max(frozen, 1e-6):.0f})")
    if a.duration <= 0:
        return 0
    runs = {label: hil_run(a.duration, a.scenario, freeze)
            for label, freeze in (("frozen", True), ("unfrozen", False))}
    print(f"\nrealtime HIL, {a.duration:g} s each: collections / longest pause (ms) per role")
    roles = sorted(runs["frozen"]["task_timing"])
    print(f"  {'role':14s}" + "".join(f"{label:>22s}" for label in runs))
    for role in roles:
        print(f"  {role:14s}" + "".join(
            f"{r['task_timing'][role]['gc_collections']:>12d} "
            f"{r['task_timing'][role]['gc_max_ms']:9.2f}" for r in runs.values()))
    print(f"  {'runner':14s}" + "".join(
        f"{sum(r['runner_gc']['collections']):>12d} {r['runner_gc']['max_ms']:9.2f}"
        for r in runs.values()))
    for label, r in runs.items():
        print(f"{label}: missed {r['deadline_misses']} (host's {r['deadline_misses_host']}), "
              f"clock lateness p99 {r['lateness_p99_ms']:.3f} ms max "
              f"{r['lateness_max_ms']:.3f} ms, host steal {r['host_steal_ms']} ms, "
              f"{r['realtime_notes']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
