"""Benchmark: seaway synthesis along a moving track, 1 h at 8 Hz, 256 frequencies x 36 directions.

Goal (issue 2): < 1 s on one core. Compared side by side in one run with
  (a) a naive per-sample Python loop over components (math.cos per component) - timed on a
      subset of samples and extrapolated linearly to the full record (it is linear in the
      number of samples; the script says so in its output);
  (b) a per-sample numpy loop (vectorised over components, one call per sample), the way a
      step-by-step plant would query it - also timed on a subset and extrapolated.
The track is a 1.5 m/s circle of 300 m radius at 3 m depth (a general moving track: the
kernel does not exploit straight lines); Seaway.straight_track (constant-velocity tracks) is
timed too. BLAS is pinned to one thread before numpy loads. Wall and CPU time are both
printed: on a shared machine wall time includes waiting for the CPU.

Run: python3 bench/bench_synthesis.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from plant.seaway.synthesis import Seaway, depth_factors  # noqa: E402

FS, HOURS, N_FREQ, N_DIR = 8.0, 1.0, 256, 36
DEPTH, WATER_DEPTH, SPEED, RADIUS = 3.0, 20.0, 1.5, 300.0


def track(n: int):
    t = np.arange(n) / FS
    ang = SPEED * t / RADIUS
    return t, RADIUS * np.sin(ang), RADIUS * (1.0 - np.cos(ang))


def naive_python(sea: Seaway, t, north, east, depth):
    """Per-sample, per-component pure-Python sum (the reference being beaten)."""
    fc, fs = depth_factors(sea.k, sea.water_depth, depth)
    comps = list(zip(sea.amplitude.tolist(), sea.omega.tolist(), sea.k.tolist(),
                     (sea.direction_from + math.pi).tolist(), sea.phase.tolist(),
                     fc.tolist(), fs.tolist(), strict=True))
    out = np.empty((len(t), 3))
    for i, (ti, ni, ei) in enumerate(zip(t.tolist(), north.tolist(), east.tolist(), strict=True)):
        uN = uE = uD = 0.0
        for a, w, k, b, ph, c, s in comps:
            cb, sb = math.cos(b), math.sin(b)
            chi = k * (ni * cb + ei * sb) - w * ti + ph
            uh = a * w * c * math.cos(chi)
            uN += uh * cb
            uE += uh * sb
            uD -= a * w * s * math.sin(chi)
        out[i] = uN, uE, uD
    return out


def numpy_per_sample(sea: Seaway, t, north, east, depth):
    """One vectorised-over-components numpy evaluation per sample (float64)."""
    fc, fs = depth_factors(sea.k, sea.water_depth, depth)
    beta = sea.direction_from + math.pi
    cb, sb = np.cos(beta), np.sin(beta)
    aw = sea.amplitude * sea.omega
    out = np.empty((len(t), 3))
    for i in range(len(t)):
        chi = sea.k * (north[i] * cb + east[i] * sb) - sea.omega * t[i] + sea.phase
        c = aw * fc * np.cos(chi)
        out[i] = c @ cb, c @ sb, -(aw * fs) @ np.sin(chi)
    return out


def best_of(fn, repeat=3):
    wall, cpu = math.inf, math.inf
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        res = fn()
        wall = min(wall, time.perf_counter() - w0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu, res


def main() -> None:
    sea = Seaway.from_spectrum("jonswap", WATER_DEPTH, np.random.default_rng(2026),
                               n_freq=N_FREQ, n_dir=N_DIR, direction_from_deg=219.0,
                               spreading_s=9.5, hs=1.5, tp=8.0)
    n = int(HOURS * 3600 * FS)
    t, north, east = track(n)
    print(f"seaway: {sea.n_components} components ({N_FREQ} freq x {N_DIR} dir), "
          f"track: {n} samples ({HOURS:g} h at {FS:g} Hz), circle r={RADIUS:g} m at "
          f"{SPEED} m/s, depth {DEPTH} m in {WATER_DEPTH} m")

    w_vel, c_vel, fast = best_of(lambda: sea.velocity(t, north, east, DEPTH))
    w_eta, c_eta, _ = best_of(lambda: sea.elevation(t, north, east))
    w_kin, c_kin, _ = best_of(lambda: sea.kinematics(t, north, east, DEPTH))
    w_dep, c_dep, _ = best_of(lambda: sea.velocity(t, north, east, DEPTH + np.sin(t / 30.0)), 1)
    w_str, c_str, _ = best_of(lambda: sea.straight_track(0.0, 1 / FS, n, 0.0, 0.0, SPEED, 0.0,
                                                         DEPTH))

    n_py = 12
    w_py, c_py, ref_py = best_of(lambda: naive_python(sea, t[:n_py], north[:n_py],
                                                      east[:n_py], DEPTH), 1)
    n_np = 400
    w_np, c_np, ref_np = best_of(lambda: numpy_per_sample(sea, t[:n_np], north[:n_np],
                                                          east[:n_np], DEPTH), 1)
    err_py = np.max(np.abs(fast[:n_py] - ref_py))
    err_np = np.max(np.abs(fast[:n_np] - ref_np))
    full_py = w_py * n / n_py
    full_np = w_np * n / n_np

    print(f"Seaway.velocity (u,v,w NED), 1 h track : {w_vel:7.3f} s wall, {c_vel:7.3f} s CPU")
    print(f"Seaway.elevation only                  : {w_eta:7.3f} s wall, {c_eta:7.3f} s CPU")
    print(f"Seaway.kinematics (eta, vel, acc)      : {w_kin:7.3f} s wall, {c_kin:7.3f} s CPU")
    print(f"Seaway.velocity, depth varying en route: {w_dep:7.3f} s wall, {c_dep:7.3f} s CPU")
    print(f"Seaway.straight_track (eta,vel,acc), 1.5 m/s due north, float64: {w_str:7.3f} s wall, "
          f"{c_str:7.3f} s CPU")
    print(f"naive Python loop: {w_py:.2f} s for {n_py} samples -> extrapolated x{n / n_py:.0f} "
          f"to {full_py:,.0f} s for the full record (max |diff| vs fast {err_py:.1e} m/s)")
    print(f"per-sample numpy : {w_np:.2f} s for {n_np} samples -> extrapolated x{n / n_np:.0f} "
          f"to {full_np:,.1f} s (max |diff| {err_np:.1e} m/s)")
    print(f"ratio naive-Python / Seaway.velocity : {full_py / w_vel:,.0f}x wall, "
          f"{c_py * n / n_py / c_vel:,.0f}x CPU")
    print(f"ratio per-sample-numpy / Seaway.velocity: {full_np / w_vel:,.1f}x wall, "
          f"{c_np * n / n_np / c_vel:,.1f}x CPU")
    print(f"load average at the end: {os.getloadavg()[0]:.2f} (on {os.cpu_count()} CPUs)")
    print(f"goal < 1 s on one core (CPU time of the single-threaded run): "
          f"{'MET' if c_vel < 1.0 else 'MISSED'} ({c_vel:.3f} s CPU, {w_vel:.3f} s wall)")

if __name__ == "__main__":
    main()
