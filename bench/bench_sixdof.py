"""Benchmark: the 6-DOF plant (plant.sixdof) against the surge plant, side by side.

1. The model alone, one vehicle: the compiled kernel's cost per internal RK4 step
   (h = T/substeps) and the same code interpreted (``_integrate.py_func``: what numba
   buys), and one control period through the Python wrapper (``sixdof.step``: input checks,
   shaft targets, thruster forces, 21 water samples) against ``plant.vehicle.step``, the
   surge model's period. Real-time factor = T / (cost of one period).
2. The plant process's physics per tick (PlantCore.advance + truth, the scenario's sea):
   surge vs 6-DOF.
3. The full stack, lockstep (``phoenix-hil run``'s HilRun), the same scenario with
   vehicle.model = surge and 6dof, alternating ``--repeat`` times: wall ms per tick and
   the ratio (goal: the 6-DOF at most 10 % dearer).

Run: python3 bench/bench_sixdof.py [--duration S] [--repeat N] [--scenario NAME]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

T = 0.125


def _per_call(fn, n: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def model_alone(n: int) -> dict[str, float]:
    from plant import sixdof as s6
    from plant import vehicle

    p = s6.DEFAULT_PARAMS
    y = s6.initial_state(down=10.0)
    act = s6.actuators(12.0, 12.0, rudders_rad=(0.1, 0.1))
    sub = 10
    args = (y[None].copy(), np.full((1, 2), 5.0), np.ones((1, 2)), np.zeros((1, 4)),
            np.full((1, 4), 0.1), np.zeros((1, 2 * sub + 1, 6)), p.packed, p.added_mass,
            p.inverse_mass, T / sub, sub)
    kernel = _per_call(lambda: s6._integrate(*args), n) / sub
    interp = _per_call(lambda: s6._integrate.py_func(*args), max(n // 50, 5)) / sub

    def water(t):
        return np.array([0.1 * np.sin(t), 0.0, 0.0]), np.array([0.1 * np.cos(t), 0.0, 0.0])

    six = _per_call(lambda: s6.step(y, act, water, p, T, 0.0, sub), n)
    y5 = vehicle.initial_state()

    def wave1(t):
        return 0.1 * np.sin(t), 0.1 * np.cos(t)

    surge = _per_call(lambda: vehicle.step(y5, [12.0, 12.0], 0.0, T, wave1), n)
    return {"kernel_rk4_step_us": kernel * 1e6, "interpreted_rk4_step_us": interp * 1e6,
            "sixdof_period_ms": six * 1e3, "surge_period_ms": surge * 1e3}


def plant_core(scenario: str, n: int) -> dict[str, float]:
    from hil.plant_world import world_from_scenario
    from hil.scenario import load
    from plant.server import PlantCore

    out = {}
    for model in ("surge", "6dof"):
        s = load(scenario, {"vehicle.model": model, "heading.yaw": True})
        core = PlantCore(world_from_scenario(s), T, s.run.plant_substeps)

        def tick(core=core):
            core.advance([6.0, 6.0], [1.0, -1.0])
            core.truth()

        out[model] = _per_call(tick, n) * 1e3
    return out


def full_stack(scenario: str, duration: float, repeat: int) -> dict[str, list[float]]:
    from hil.runner import HilRun, RunConfig

    out: dict[str, list[float]] = {"surge": [], "6dof": []}
    with tempfile.TemporaryDirectory(prefix="bench-sixdof-") as tmp:
        for i in range(repeat):
            for model in ("surge", "6dof"):
                over = {"run.duration_s": duration, "run.settle_s": min(10.0, duration / 2),
                        "vehicle.model": model, "vehicle.hull": "eq2.94", "heading.yaw": True}
                run = HilRun(RunConfig(scenario=scenario, overrides=over, plot=False,
                                       out_dir=Path(tmp) / f"{model}-{i}"))
                summary = run.run()
                out[model].append(summary["wall_s"] / summary["ticks"] * 1e3)
                out.setdefault(f"{model}_std_cm", []).append(100 * summary["position_std_m"])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="station-keep")
    ap.add_argument("--duration", type=float, default=120.0, help="vehicle s per run (120)")
    ap.add_argument("--repeat", type=int, default=2, help="surge/6dof run pairs (2)")
    ap.add_argument("--steps", type=int, default=2000, help="calls per model timing (2000)")
    ap.add_argument("--no-stack", action="store_true", help="skip the full-stack runs")
    a = ap.parse_args()

    m = model_alone(a.steps)
    print("model alone, one vehicle")
    print(f"  6-DOF kernel, one RK4 step (h = {T / 10 * 1e3:.1f} ms): "
          f"{m['kernel_rk4_step_us']:8.2f} us  (goal < 100 us)")
    print(f"  same code interpreted (py_func):           {m['interpreted_rk4_step_us']:8.1f} us"
          f"  ({m['interpreted_rk4_step_us'] / m['kernel_rk4_step_us']:.0f}x)")
    print(f"  one control period, 6-DOF sixdof.step:     {m['sixdof_period_ms']:8.3f} ms"
          f"  real-time factor {T / (m['sixdof_period_ms'] / 1e3):8.0f}")
    print(f"  one control period, surge vehicle.step:    {m['surge_period_ms']:8.3f} ms"
          f"  real-time factor {T / (m['surge_period_ms'] / 1e3):8.0f}")
    print(f"  ratio 6-DOF / surge: {m['sixdof_period_ms'] / m['surge_period_ms']:.2f}")
    c = plant_core(a.scenario, max(a.steps // 4, 50))
    print(f"plant process physics per tick ({a.scenario}): surge {c['surge']:.3f} ms, "
          f"6-DOF {c['6dof']:.3f} ms, ratio {c['6dof'] / c['surge']:.2f}")
    if not a.no_stack:
        st = full_stack(a.scenario, a.duration, a.repeat)
        su, sx = np.median(st["surge"]), np.median(st["6dof"])
        runs = {k: ", ".join(f"{v:.2f}" for v in st[k]) for k in st}
        print(f"full stack lockstep, wall ms per tick (median of {a.repeat}, "
              f"{a.duration:g} s runs): surge {su:.2f} ({runs['surge']}), "
              f"6-DOF {sx:.2f} ({runs['6dof']})")
        print(f"  ratio 6-DOF / surge: {sx / su:.3f}  (goal <= 1.10); position std cm: surge "
              f"{runs['surge_std_cm']}, 6-DOF {runs['6dof_std_cm']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
