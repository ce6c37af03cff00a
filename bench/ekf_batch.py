"""Benchmark: BatchSurgeEKF (numpy over runs) against a loop of filterpy SurgeEKFs.

Both filters process the same inputs (B runs, random channel availability at the DCC's
8/6/2 Hz pattern) for N ticks; prints the wall times, runs*ticks per second, the ratio and
the largest state difference. Usage: python3 bench/ekf_batch.py [B] [N]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from firmware_sim.control.ar import ARModel, fit_ar, simulate_ar
from firmware_sim.control.ekf import CHANNELS, BatchSurgeEKF, EKFDesign, SurgeEKF
from firmware_sim.model import SurgeModel


def main(B: int = 100, N: int = 400) -> None:
    rng = np.random.default_rng(0)
    T = 0.125
    r, w = 0.99, 2 * np.pi * 0.12 * T
    d = simulate_ar(ARModel(np.array([2 * r * np.cos(w), -r * r]), 1e-4), 4000, rng)
    design = EKFDesign(SurgeModel(), fit_ar(d - 0.1, 4))
    n = rng.normal(1.0, 2.0, (N, B))
    z = {c: rng.normal(0.0, 0.05, (N, B)) for c in CHANNELS}
    k = np.arange(N)
    on = {"x": np.ones(N, bool), "u_r": (k % 4) != 0, "u_g": (k % 4) == 3}

    batch = BatchSurgeEKF(design, B)
    t0 = time.perf_counter()
    for i in range(N):
        batch.step(n[i], {c: z[c][i] for c in CHANNELS if on[c][i]})
    t_batch = time.perf_counter() - t0

    singles = [SurgeEKF(design) for _ in range(B)]
    t0 = time.perf_counter()
    for i in range(N):
        for b, f in enumerate(singles):
            f.step(float(n[i, b]), {c: float(z[c][i, b]) for c in CHANNELS if on[c][i]})
    t_loop = time.perf_counter() - t0

    diff = max(np.max(np.abs(batch.x[b] - f.x)) for b, f in enumerate(singles))
    steps = B * N
    print(f"runs={B} ticks={N}")
    print(f"filterpy loop : {t_loop:8.3f} s  {steps / t_loop:10.0f} run-ticks/s")
    print(f"batched numpy : {t_batch:8.3f} s  {steps / t_batch:10.0f} run-ticks/s")
    print(f"speed-up      : {t_loop / t_batch:8.1f} x   max |x_batch - x_filterpy| = {diff:.2e}")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
