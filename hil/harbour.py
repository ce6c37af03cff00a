"""The Monterey harbour sea of the 1999 trials, inferred from the trial's own numbers.

The dissertation gives no wave record of the harbour. What it does give (Table 8.1 and
the text of chapter VIII.A, 22 Apr 1999 run 3, 10 min, high gain eta = 100, starboard
shaft not turning from about 50 s): DRR 0.5508, position std 9.6 cm, ground-velocity std
1.5 cm/s, sigma_n/n_max 0.108. Two statistics of the water follow without any model
(:data:`TARGETS`): the water-velocity std 1.5 / 0.5508 = 2.7 cm/s and the ratio
position std / ground-velocity std = 6.4 s, i.e. the vehicle moved near 1/6.4 = 0.16 rad/s
(a period near 40 s) - far slower than the 8-9 s swell of the open bay.

The family (:data:`FAMILY`): one JONSWAP band (gamma 3.3) of long-period water motion,
with two free parameters, its significant height Hs [m] and peak period Tp [s]. Physical
basis: a small harbour behind a breakwater shelters the vehicle from the wind sea and
most of the short swell; what gets through the entrance and is amplified there is the
long-period (infragravity, 25 s - minutes) band that forces harbour oscillations (Okihiro,
Guza & Seymour 1993, "Excitation of seiche observed in a small harbor", J. Geophys. Res.
98(C10); Rabinovich 2009, "Seiches and harbor oscillations", Handbook of Coastal and Ocean
Engineering, ch. 9). In 10 m of water such waves are shallow-water waves: their particle
velocity is nearly uniform over depth, so the vehicle at 3 m sees the whole band. The two
parameters are fitted to the two targets; the third published number of run 3 that could
be fitted, sigma_n/n_max, is left out so that it stays a check: a third parameter (e.g.
the height of an 8.5 s swell band) would only be identified by it, and no such band can
supply it, since the swell that gives run 3's sigma_n/n_max 0.108 in this loop (Hs ~0.25 m)
makes DRR ~1.3 and position / ground-velocity ~1.3 s, contradicting both targets (the
numbers are recomputed in the sigma_n notes of ``validate --only trial``). The peak
enhancement 3.3 is the JONSWAP default, not fitted.

The fit (:func:`fit`) simulates the in-process study loop (:mod:`hil.study`: the DCC's EKF
on the simulated asynchronous sensors + SMC, the flown motor chain) for :data:`FIT_SEEDS`
seeds with the starboard shaft stopped from 50 s (:class:`PlantFaultHooks`), every
candidate sea and its finite-difference neighbours in one numpy batch, and solves the two
equations by ``scipy.optimize.least_squares`` on relative residuals. The seeds are fixed
(common random numbers), so the objective is smooth and the fit is deterministic.
The scenario ``harbor`` (hil/scenarios/harbor.toml) carries the result;
``phoenix-hil fit-harbour --write-scenario`` rewrites its fitted values.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil import study, world
from hil.faults import plan
from hil.scenario import SCENARIO_DIR, Scenario, load
from hil.table81 import RUN_3, RUN_3_GROUND_VELOCITY_STD_MPS, RUN_3_POSITION_STD_M

SCENARIO = "harbor"
SCENARIO_FILE = SCENARIO_DIR / f"{SCENARIO}.toml"
FAILED_SHAFT_FAULT = "shaft_stopped:target=shaft_stbd,start_s=50"
"""Run 3's casualty: the starboard shaft stops about 50 s in (chapter VIII.A, Fig 8.4)."""
SOURCE = "dissertation Table 8.1 (4/22/99 run 3) and chapter VIII.A text"

PUBLISHED = {
    "drr": RUN_3.drr,
    "position_std_m": RUN_3_POSITION_STD_M,
    "ground_velocity_std_mps": RUN_3_GROUND_VELOCITY_STD_MPS,
    "rpm_std_norm": RUN_3.rpm_std_norm,
}
"""Run 3 of 22 Apr 1999 as published (the only inputs of the fit, through :data:`TARGETS`)."""

TARGETS = {
    "fluid_velocity_std_mps": PUBLISHED["ground_velocity_std_mps"] / PUBLISHED["drr"],
    "position_over_ground_velocity_s": PUBLISHED["position_std_m"]
    / PUBLISHED["ground_velocity_std_mps"],
}
"""The statistics the fit matches: water-velocity std = ground-velocity std / DRR (m/s) and
position std / ground-velocity std (s)."""


@dataclass(frozen=True)
class Param:
    """One free parameter: its scenario key, bounds and starting value."""

    name: str
    key: str
    lo: float
    hi: float
    start: float
    unit: str


FAMILY = (
    Param("hs", "sea.hs_m", 0.01, 1.0, 0.1, "m"),
    Param("tp", "sea.tp_s", 15.0, 120.0, 50.0, "s"),
)
"""The free parameters of the long-period JONSWAP band (at most three, issue 11)."""
FIXED = {"sea.kind": "spectrum", "sea.spectrum": "jonswap"}
"""The family's fixed structure (gamma: the JONSWAP default 3.3)."""
FIT_SEEDS = tuple(range(1, 9))
"""Seeds of the fit (8 x 10 min: the run-to-run scatter of a 40 s motion over 9 min is
~25 % per run, ~9 % on the mean)."""
REL_STEP = 0.03
"""Relative finite-difference step of the Jacobian."""
TOLERANCE = 0.02
"""Relative tolerance within which a rerun must reproduce the shipped parameters."""


def statistics(stats: dict[str, np.ndarray]) -> dict[str, float]:
    """Seed-mean statistics of a batch (``StudyResult.stats()``-like dict, (B,) arrays) as
    the trial reports them, plus the target ratio."""
    m = {k: float(np.mean(stats[k])) for k in ("fluid_velocity_std_mps",
                                               "ground_velocity_std_mps", "position_std_m",
                                               "drr", "rpm_std_norm")}
    m["position_over_ground_velocity_s"] = m["position_std_m"] / m["ground_velocity_std_mps"]
    return m


class PlantFaultHooks(study.LoopHooks):
    """:func:`hil.study.simulate`'s loop with physical plant faults (plant.faults: a
    stopped shaft, ...) and, optionally, a disturbance grid of its own (one sea per run).
    Sensors are healthy, so the safety monitor of the drills' loop has nothing to act on
    and is left out (it is per run and would dominate a large batch)."""

    def __init__(self, faults: Any, grid: world.GridDisturbance | None = None) -> None:
        self.faults, self.grid = faults, grid

    def disturbance(self, grid: world.GridDisturbance) -> Callable[[float], tuple]:
        from plant import faults as pf

        return pf.disturbance(self.grid if self.grid is not None else grid, self.faults)

    def plant_step(self, plant, state, n, t, dt, dist) -> np.ndarray:
        from plant import faults as pf

        return plant.faulted_step(state, n, t, dt, dist, pf.at(t, self.faults))


def failed_shaft_plan():
    """The fault plan of run 3 (starboard shaft stopped from 50 s)."""
    return plan(cli=[FAILED_SHAFT_FAULT])


def simulate(base: Scenario, seas: Sequence[Scenario], seeds: Sequence[int],
             failed_shaft: bool = True, gains: dict[str, Sequence[float]] | None = None,
             ) -> study.StudyResult:
    """One batch: every sea of ``seas`` (scenarios differing from ``base`` in their
    ``[sea]`` only) for every seed, in that order (run i*len(seeds)+j = sea i, seed j),
    with the starboard shaft stopped from 50 s if ``failed_shaft``."""
    dt = 1.0 / base.run.control_rate_hz
    n_ticks = int(round(base.run.duration_s / dt))
    per_tick = 2 * base.run.plant_substeps
    grids = [world.disturbance_for_seeds(sea, seeds, dt, n_ticks, per_tick) for sea in seas]
    grid = world.GridDisturbance(grids[0].h, np.concatenate([g.u for g in grids]),
                                 np.concatenate([g.a for g in grids]))
    faults = failed_shaft_plan() if failed_shaft else plan(cli=[])
    run_seeds = list(seeds) * len(seas)
    return study.simulate(base, run_seeds, gains, ekf="batch",
                          hooks=PlantFaultHooks(faults, grid))


def predict(s: Scenario, etas: Sequence[float], seeds: Sequence[int],
             failed_shaft: bool = False, progress: Callable[[int], object] | None = None,
             ) -> list[dict[str, Any]]:
    """:func:`hil.study.drr_sweep` of ``s`` (the free-drift point first, then one point per
    eta), both shafts or the starboard shaft stopped from 50 s: the held-out predictions."""
    hooks = PlantFaultHooks(failed_shaft_plan()) if failed_shaft else None
    return study.drr_sweep(s, etas, seeds, progress=progress, hooks=hooks)


def sea_of(base: Scenario, theta: Sequence[float]) -> Scenario:
    """``base`` with the family's parameters ``theta`` (in :data:`FAMILY` order)."""
    ov: dict[str, Any] = dict(FIXED)
    ov.update({p.key: float(v) for p, v in zip(FAMILY, theta, strict=True)})
    return base.with_overrides(ov)


@dataclass
class FitResult:
    """The fitted parameters, the statistics they give (seed means over :data:`FIT_SEEDS`),
    relative residuals (simulated / target - 1), evaluations and wall time."""

    params: dict[str, float]
    stats: dict[str, float]
    residuals: dict[str, float]
    evaluations: int
    seconds: float
    seeds: tuple[int, ...]
    history: list[dict[str, Any]]

    def as_dict(self) -> dict[str, Any]:
        return {
            "family": "JONSWAP (gamma 3.3) long-period band: " + ", ".join(
                f"{p.name} [{p.unit}] -> {p.key}" for p in FAMILY),
            "inputs_published": {**PUBLISHED, "failed_shaft": FAILED_SHAFT_FAULT,
                                 "source": SOURCE},
            "targets": TARGETS,
            "params": self.params, "simulated": self.stats, "residuals": self.residuals,
            "seeds": list(self.seeds), "evaluations": self.evaluations,
            "seconds": self.seconds, "history": self.history,
        }


def fit(base: Scenario | None = None, seeds: Sequence[int] = FIT_SEEDS,
        log: Callable[[str], object] | None = None) -> FitResult:
    """Fit :data:`FAMILY` to :data:`TARGETS` (see the module docstring). Each evaluation
    of the residuals runs the candidate and its finite-difference neighbours in one batch
    (the Jacobian comes from the same run)."""
    import time

    from scipy.optimize import least_squares

    base = load(SCENARIO) if base is None else base
    seeds = tuple(int(s) for s in seeds)
    keys = list(TARGETS)
    target = np.array([TARGETS[k] for k in keys])
    lo = np.array([p.lo for p in FAMILY])
    hi = np.array([p.hi for p in FAMILY])
    # fitted in log space: both parameters are scales
    cache: dict[bytes, tuple[np.ndarray, np.ndarray, dict]] = {}
    history: list[dict[str, Any]] = []
    t0 = time.perf_counter()

    def evaluate(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        key = z.tobytes()
        if key in cache:
            return cache[key]
        pts = [z] + [z + REL_STEP * np.eye(len(z))[i] for i in range(len(z))]
        seas = [sea_of(base, np.exp(p)) for p in pts]
        st = simulate(base, seas, seeds).stats()
        ns = len(seeds)
        res = []
        stats = []
        for i in range(len(pts)):
            sel = {k: v[i * ns:(i + 1) * ns] for k, v in st.items()}
            m = statistics(sel)
            stats.append(m)
            res.append(np.array([m[k] for k in keys]) / target - 1.0)
        f0 = res[0]
        jac = np.stack([(r - f0) / REL_STEP for r in res[1:]], axis=1)
        cache[key] = (f0, jac, stats[0])
        entry = {"params": dict(zip([p.name for p in FAMILY], np.exp(z).tolist(),
                                    strict=True)),
                 "residuals": dict(zip(keys, f0.tolist(), strict=True))}
        history.append(entry)
        if log is not None:
            log(" ".join(f"{k}={v:.4g}" for k, v in entry["params"].items()) + "  residuals "
                + " ".join(f"{k}={v:+.3f}" for k, v in entry["residuals"].items()))
        return cache[key]

    z0 = np.log([p.start for p in FAMILY])
    sol = least_squares(lambda z: evaluate(z)[0], z0, jac=lambda z: evaluate(z)[1],
                        bounds=(np.log(lo), np.log(hi)), xtol=1e-3, ftol=1e-4, max_nfev=25)
    f0, _, stats = evaluate(sol.x)
    params = dict(zip([p.name for p in FAMILY], np.exp(sol.x).tolist(), strict=True))
    return FitResult(params, stats, dict(zip(keys, f0.tolist(), strict=True)), len(history),
                     time.perf_counter() - t0, seeds, history)


def shipped_params(path: Path = SCENARIO_FILE) -> dict[str, float]:
    """The fitted values in the scenario file (by :data:`FAMILY` key)."""
    s = load(str(path))
    out = {}
    for p in FAMILY:
        table, name = p.key.split(".")
        out[p.name] = float(getattr(getattr(s, table), name))
    return out


def write_scenario(params: dict[str, float], path: Path = SCENARIO_FILE) -> None:
    """Rewrite the fitted values (``hs_m = ...``, ``tp_s = ...`` of ``[sea]``) in ``path``,
    rounded to 4 significant digits; the rest of the file is kept."""
    text = path.read_text()
    for p in FAMILY:
        name = p.key.split(".")[1]
        value = f"{params[p.name]:.4g}"
        text, n = re.subn(rf"^{name} = .*$", f"{name} = {value}", text, count=1,
                          flags=re.MULTILINE)
        if n != 1:
            raise ValueError(f"{path}: no line '{name} = ...' to rewrite")
    path.write_text(text)


def reproduces(fitted: dict[str, float], shipped: dict[str, float]) -> dict[str, float]:
    """|fitted / shipped - 1| of each parameter (NaN for a non-finite fit); a rerun
    reproduces the shipped scenario when every value is <= :data:`TOLERANCE`."""
    return {k: abs(fitted[k] / shipped[k] - 1.0) if math.isfinite(fitted[k]) else math.nan
            for k in shipped}
