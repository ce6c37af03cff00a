"""Benchmark: the Figure 8.9 sweep batched over runs vs a straightforward per-run loop.

Batched: ``hil.study.drr_sweep`` - 4 gains x 25 seeds x 600 s of the DCC (EKF on noisy
asynchronous sensors + SMC, plant RK4 at 2 substeps) plus 25 free-drift references, all in
one numpy batch. Per-run loop: the same model one run at a time with the firmware's filterpy
EKF (``hil.study.simulate`` with one seed, ``ekf="filterpy"``), i.e. a plain Python loop
over ticks per run; timed on ``--loop-runs`` runs and scaled to the sweep's run count.
Prints the aggregate real-time factor (simulated run-seconds per wall second) of both and
their ratio, the goal (sweep < 10 s on one core) and the agreement of one run's statistics.

Run: python3 bench/bench_sweep.py [--scenario harbor-buoy] [--seeds 25] [--loop-runs 3]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from hil import study
from hil.scenario import load

GAINS = (10.0, 25.0, 50.0, 100.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="harbor-buoy")
    ap.add_argument("--seeds", type=int, default=25)
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--loop-runs", type=int, default=3)
    a = ap.parse_args()
    s = study.with_controller(load(a.scenario, {"run.duration_s": a.duration}), "dcc")
    seeds = list(range(1, a.seeds + 1))
    n_runs = len(GAINS) * len(seeds) + len(seeds)
    print(f"scenario {s.name}, dcc, {len(GAINS)} gains x {len(seeds)} seeds x "
          f"{a.duration:.0f} s + {len(seeds)} free-drift runs = {n_runs} runs; "
          f"pid {os.getpid()}, OMP/BLAS threads {os.environ.get('OMP_NUM_THREADS', 'default')}")

    t0, c0 = time.perf_counter(), time.process_time()
    points = study.drr_sweep(s, GAINS, seeds)
    wall_batch, cpu_batch = time.perf_counter() - t0, time.process_time() - c0

    t0, c0 = time.perf_counter(), time.process_time()
    loop_stats = []
    for i in range(a.loop_runs):
        sc = s.with_overrides({"controller.smc.eta": GAINS[i % len(GAINS)]})
        loop_stats.append(study.simulate(sc, seeds=[seeds[i]], ekf="filterpy").stats())
    wall_loop_each = (time.perf_counter() - t0) / a.loop_runs
    cpu_loop_each = (time.process_time() - c0) / a.loop_runs
    wall_loop = wall_loop_each * n_runs

    sim_seconds = n_runs * a.duration
    rtf_batch, rtf_loop = sim_seconds / wall_batch, sim_seconds / wall_loop
    print(f"batched sweep : {wall_batch:8.2f} s wall, aggregate real-time factor "
          f"{rtf_batch:10.0f}x  (goal < 10 s: {'met' if wall_batch < 10 else 'NOT met'})")
    print(f"per-run loop  : {wall_loop_each:8.2f} s per run -> {wall_loop:8.1f} s for "
          f"{n_runs} runs, real-time factor {rtf_loop:10.0f}x")
    print(f"ratio batched / loop: {rtf_batch / rtf_loop:.1f}x (wall); CPU time "
          f"{cpu_batch:.2f} s vs {cpu_loop_each * n_runs:.1f} s: "
          f"{cpu_loop_each * n_runs / cpu_batch:.1f}x (CPU; the machine is shared, so CPU "
          f"time is the one-core figure: goal < 10 s {'met' if cpu_batch < 10 else 'NOT met'})")

    # agreement: the first loop run is the sweep's run (gain GAINS[0], seed seeds[0])
    ref = study.simulate(s.with_overrides({"controller.smc.eta": GAINS[0]}), seeds=[seeds[0]],
                         ekf="batch").stats()
    d = max(abs(float(ref[k][0]) - float(loop_stats[0][k][0]))
            for k in ("position_std_m", "drr", "rpm_std_norm"))
    print(f"agreement filterpy loop vs batched EKF on one run: max |diff| of "
          f"sigma_x/DRR/sigma_n = {d:.2e}")
    for p in points:
        print(f"  {p['label']:>10s}: DRR {p['drr']:.3f} +/- {p['drr_sd']:.3f}, "
              f"sigma_n/n_max {p['input']:.3f}")
    np.testing.assert_allclose(d, 0.0, atol=1e-6)


if __name__ == "__main__":
    main()
