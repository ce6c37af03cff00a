"""The in-process closed loop: plant + simulated sensors + controller, batched over runs.

One call of :func:`simulate` advances a batch of B runs (seeds and/or controller gains)
together with numpy: every array carries the batch on its first axis. Per control tick
(8 Hz, T = 0.125 s):

1. the truth at the tick (X, u_r, F from the plant state, u_f from the seaway) is recorded;
2. the simulated sensors deliver the channels that updated (``dcc`` only);
3. the controller computes the propeller command n (rev/s, one equivalent shaft);
4. the plant (:mod:`hil.study.plant`: :func:`plant.surge.step` or, with motors,
   :func:`plant.vehicle.step`; RK4 with ``run.plant_substeps`` internal steps)
   advances one tick with both shafts held at n (zero-order hold).

The disturbance (along-hull water velocity u_f and its time derivative) is synthesised by
:mod:`plant.seaway` once per seed at the ticks and refined by cubic Hermite interpolation
to a grid of half the internal step - exactly the RK4 stage times - where the plant looks
it up (see :func:`hil.world.hermite_fill` for the error bound). Each run's randomness comes from
``numpy.random.SeedSequence(seed)``: child 0 draws the sea (random phases, or the start
offset in a recorded sea), child 1 the sensor noise, so a run gives the same numbers in
any batch and for a given seed, bit for bit.

Controllers (``controller.name``): ``none`` (free drift, n = 0), ``lqr`` (Case I),
``lqr-ar`` (Case II), ``smc`` (Case III: true states + the measured u_f) and ``dcc`` (EKF on
the noisy asynchronous sensors + SMC, chapter VI).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hil.scenario import Scenario
from hil.seeds import noise_rng
from hil.study import metrics
from hil.study.sensors import SimulatedSensors
from hil.world import GridDisturbance, current_along_hull, disturbance_for_seeds

# ---------------------------------------------------------------- noise


def sensor_rngs(seeds: Sequence[int]) -> list[np.random.Generator]:
    """The sensor-noise generator of each seed (:func:`hil.seeds.noise_rng`)."""
    return [noise_rng(sd) for sd in seeds]


# ---------------------------------------------------------------- controllers


class _Controller:
    """Adapter: ``step(truth, meas) -> n`` (rev/s, (B,)) for one controller family;
    ``demand`` (B,) is the law's command of that step before its n_max clip (rev/s)."""

    estimates: dict[str, np.ndarray] | None = None
    demand: np.ndarray

    def step(self, truth: dict[str, np.ndarray], meas: dict[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError


class _NoControl(_Controller):
    def __init__(self, batch: int):
        self.zero = np.zeros(batch)
        self.demand = self.zero

    def step(self, truth, meas):
        return self.zero


def _per_run(value, batch: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (batch,))


def make_controller(s: Scenario, batch: int, gains: dict[str, np.ndarray] | None = None,
                    ekf: str = "filterpy") -> _Controller:
    """The controller adapter of ``s.controller.name`` for ``batch`` runs.

    ``gains`` may hold per-run arrays for ``eta`` (SMC), ``r`` (LQR weight) and ``r_adv``.
    ``ekf``: ``filterpy`` (the firmware's SurgeEKF, one per run) or ``batch``
    (BatchSurgeEKF, numpy over the batch; equal to filterpy to 1e-9 per its tests).
    """
    from hil.study import controllers as sc

    gains = gains or {}
    name = s.controller.name
    if name == "none":
        return _NoControl(batch)
    if name == "smc":
        return sc.SMCTrue(s, batch, gains)
    if name == "dcc":
        return sc.DCC(s, batch, gains, ekf=ekf)
    if name == "lqr":
        return sc.LQRTrue(s, batch, gains, ar=False)
    if name == "lqr-ar":
        return sc.LQRTrue(s, batch, gains, ar=True)
    if name == "open-loop":
        from hil.excite import OpenLoopStudy

        return OpenLoopStudy(s, batch)
    raise ValueError(f"controller.name: unknown {name!r}")


# ---------------------------------------------------------------- the loop

DIVERGED_M = 1000.0
"""A run whose |X| exceeds this (m) has left station for good: marked diverged."""


@dataclass
class StudyResult:
    """Time series of a batch (first axis B runs, last axis ticks) and per-run labels.

    t (N,) s; x, u_r, thrust (F), u_f, u_g (B, N) truth at the ticks; n_cmd (B, N) rev/s
    command applied after tick k; n_demand (B, N) rev/s the control law's command before
    its n_max clip (None where not recorded); est: EKF estimates x/u_r/thrust/u_f (dcc only).
    diverged (B,) bool: the closed loop blew up (state non-finite or |X| > 1 km); such a
    run's series are NaN from then on and its statistics NaN - reported, never hidden.
    meas_noise: per channel the noise of the sample held at each tick (dcc only; the ADV
    -> propeller transfer of :mod:`hil.study.freqresp` is estimated against it). shafts
    (B, N, 2): actual [port, starboard] shaft speeds (rev/s; = n_cmd for ``ideal``).
    """

    scenario: Scenario
    seeds: np.ndarray
    gains: dict[str, np.ndarray]
    t: np.ndarray
    x: np.ndarray
    u_r: np.ndarray
    thrust: np.ndarray
    u_f: np.ndarray
    u_g: np.ndarray
    n_cmd: np.ndarray
    est: dict[str, np.ndarray] = field(default_factory=dict)
    diverged: np.ndarray | None = None
    meas_noise: dict[str, np.ndarray] = field(default_factory=dict)
    shafts: np.ndarray | None = None
    n_demand: np.ndarray | None = None

    def stats(self) -> dict[str, np.ndarray]:
        """Per-run statistics after the settling time (arrays of shape (B,))."""
        r = self.scenario.run
        with np.errstate(invalid="ignore"):
            out = metrics.summary(self.t, self.x, self.u_g, self.u_f, self.n_cmd, r.settle_s,
                                  r.setpoint_m, self.scenario.controller.smc.n_max_rpm,
                                  n_demand_rev_s=self.n_demand)
        out = {k: np.atleast_1d(v).astype(float) for k, v in out.items()}
        if self.diverged is not None and self.diverged.any():
            for v in out.values():
                v[self.diverged] = np.nan
        return out


class LoopHooks:
    """Per-tick hooks into :func:`simulate`'s loop; every default leaves the study as it is.

    Subclass and override what a variant of the loop changes (e.g. the fault drills of
    :mod:`hil.drills`: faulted disturbance, sensor faults + safety monitor, thrust cut on
    an abort, faulted plant step). Call order per tick k (t = k * dt s): truth ->
    simulated sensors -> :meth:`measurements` -> controller -> :meth:`command` ->
    record -> :meth:`plant_step`.
    """

    def begin(self, seeds: np.ndarray, n_ticks: int, plant: Any, ctrl: _Controller,
              sensors: SimulatedSensors | None) -> None:
        """Once, before the first tick (after the sensors drew their noise)."""

    def disturbance(self, grid: GridDisturbance) -> Callable[[float], tuple]:
        """The disturbance the loop uses, ``t -> (u_f (B,), du_f/dt (B,))`` in m/s, m/s^2
        along the hull, given the synthesised one."""
        return grid

    def measurements(self, k: int, t: float, meas: dict[str, np.ndarray]
                     ) -> dict[str, np.ndarray]:
        """The samples the controller gets at tick k ({channel: (B,)}) from the simulated
        sensors' ``meas``."""
        return meas

    def command(self, k: int, t: float, n: np.ndarray) -> np.ndarray:
        """The propeller command (rev/s, (B,)) applied over tick k, given the controller's."""
        return n

    def plant_step(self, plant: Any, state: np.ndarray, n: np.ndarray, t: float, dt: float,
                   dist: Callable[[float], tuple]) -> np.ndarray:
        """The plant state after the tick from ``state`` with ``n`` held over ``dt`` s."""
        return plant.step(state, n, t, dt, dist)


def simulate(s: Scenario, seeds: Sequence[int] | None = None,
             gains: dict[str, Sequence[float]] | None = None, ekf: str = "filterpy",
             progress: Callable[[int], object] | None = None,
             hooks: LoopHooks | None = None) -> StudyResult:
    """Run scenario ``s`` for a batch of runs.

    ``seeds``: one per run (default ``[s.run.seed]``); ``gains``: optional per-run arrays
    (``eta``, ``r``, ``r_adv``, ``adv_noise_scale``, ``free``) of the same length (runs
    with equal seeds share one sea and one noise draw). ``progress(n)`` is called with the number
    of ticks done since its last call (every 500 ticks and at the end) if given.
    ``hooks``: a :class:`LoopHooks` changing steps of the loop (default: none changed).
    """
    from hil.study.plant import make_plant

    seeds = np.asarray([s.run.seed] if seeds is None else list(seeds), dtype=np.int64)
    batch = len(seeds)
    g = {k: _per_run(v, batch).copy() for k, v in (gains or {}).items()}
    if "free" in g and s.controller.name not in ("smc", "dcc"):
        raise ValueError("gains: 'free' rows are supported by the smc and dcc adapters only")
    r = s.run
    dt = 1.0 / r.control_rate_hz
    n_ticks = int(round(r.duration_s / dt))
    if n_ticks < 2:
        raise ValueError(f"run.duration_s: {r.duration_s} s is shorter than two control ticks")
    per_tick = 2 * r.plant_substeps  # the RK4 stage times
    uniq, inv = np.unique(seeds, return_inverse=True)  # runs sharing a seed share its sea
    grid = disturbance_for_seeds(s, uniq, dt, n_ticks, per_tick).rows(np.ravel(inv))
    hooks = LoopHooks() if hooks is None else hooks
    dist = hooks.disturbance(grid)
    plant = make_plant(s)
    ctrl = make_controller(s, batch, g, ekf=ekf)
    scale = {"u_r": g["adv_noise_scale"]} if "adv_noise_scale" in g else None
    sensors = SimulatedSensors(s.sensors, dt, n_ticks, sensor_rngs(seeds), scale) \
        if s.controller.name == "dcc" else None

    hooks.begin(seeds, n_ticks, plant, ctrl, sensors)

    u_c = float(grid.u[0, 0]) if s.sea.kind == "none" else (
        current_along_hull(s) if s.current.speed_mps > 0 else 0.0)
    # controlled runs start holding station in the mean current, free drift at rest
    held = ~np.asarray(g.get("free", np.zeros(batch)), bool) & (s.controller.name != "none")
    state = plant.initial(batch, r.initial_position_m, u_c, held)
    rec = {k: np.empty((batch, n_ticks))
           for k in ("x", "u_r", "thrust", "u_f", "u_g", "n", "n_demand")}
    shaft_rec = np.empty((batch, n_ticks, 2))
    est: dict[str, np.ndarray] = {}
    truth_prev = None
    diverged = np.zeros(batch, bool)
    any_diverged = False
    for k in range(n_ticks):
        t = k * dt
        u_f = np.asarray(dist(t)[0], float)  # a grid point: the synthesised sample itself
        truth = {"x": state[:, 0], "u_r": state[:, 1], "thrust": state[:, 2], "u_f": u_f,
                 "u_g": state[:, 1] + u_f}
        meas = sensors.measure(k, truth_prev or truth, truth) if sensors is not None else {}
        n = hooks.command(k, t, ctrl.step(truth, hooks.measurements(k, t, meas)))
        live = slice(None) if not any_diverged else ~diverged
        for key in ("x", "u_r", "thrust", "u_f", "u_g"):
            rec[key][live, k] = truth[key][live]
        rec["n"][live, k] = n[live]
        rec["n_demand"][live, k] = ctrl.demand[live]
        shaft_rec[:, k] = plant.shaft_speeds(state, n)
        if ctrl.estimates is not None:
            for key, val in ctrl.estimates.items():
                est.setdefault(key, np.empty((batch, n_ticks)))[:, k] = val
        if sensors is not None:
            truth_prev = {c: truth[c].copy() for c in ("x", "u_r", "u_g")}
        with np.errstate(over="ignore", invalid="ignore"):
            state = hooks.plant_step(plant, state, n, t, dt, dist)
        bad = ~np.isfinite(state).all(axis=1) | (np.abs(state[:, 0]) > DIVERGED_M)
        if bad.any():  # park the blown-up runs at rest; their records become NaN below
            new = bad & ~diverged
            diverged |= bad
            any_diverged = True
            state[bad] = 0.0
            for key in rec:
                rec[key][new, k + 1:] = np.nan
            shaft_rec[new, k + 1:] = np.nan
        if progress is not None and ((k + 1) % 500 == 0 or k + 1 == n_ticks):
            progress(500 if (k + 1) % 500 == 0 else (k + 1) % 500)
    t_arr = np.arange(n_ticks) * dt
    noise = {}
    if sensors is not None:
        noise = {c: sensors.noise[c][:, sensors.sched.index[c]] for c in sensors.noise}
    return StudyResult(s, seeds, g, t_arr, rec["x"], rec["u_r"], rec["thrust"], rec["u_f"],
                       rec["u_g"], rec["n"], est, diverged, noise, shaft_rec, rec["n_demand"])


def run_summary(s: Scenario, result: StudyResult, index: int = 0) -> dict[str, Any]:
    """The JSON summary of run ``index`` of ``result`` (plain floats/ints/strings)."""
    st = {k: float(v[index]) for k, v in result.stats().items()}
    st.update({
        "diverged": bool(result.diverged[index]) if result.diverged is not None else False,
        "scenario": s.name,
        "controller": s.controller.name,
        "duration_s": float(s.run.duration_s),
        "settle_s": float(s.run.settle_s),
        "seed": int(result.seeds[index]),
        "control_rate_hz": float(s.run.control_rate_hz),
        "plant_substeps": int(s.run.plant_substeps),
    })
    for k, v in result.gains.items():
        st[f"gain_{k}"] = float(v[index])
    return st


def with_controller(s: Scenario, name: str, **overrides: Any) -> Scenario:
    """A copy of ``s`` with another controller (and dotted-key overrides)."""
    s2 = replace(s, controller=replace(s.controller, name=name))
    return s2.with_overrides(overrides) if overrides else s2


def drr_sweep(s: Scenario, etas: Sequence[float], seeds: Sequence[int],
              progress: Callable[[int], object] | None = None,
              ekf: str = "batch", hooks: LoopHooks | None = None) -> list[dict[str, Any]]:
    """Figure 8.9: for each SMC gain eta, the seed-mean DRR and sigma_n/n_max (with their
    seed standard deviations) of ``s``'s controller (smc or dcc), plus the free-drift point
    (zero input) on the same seas. All gains x seeds and the free-drift runs form one batch
    (one loop, one sea per seed); ``hooks`` changes the loop for all of them (e.g. a
    stopped shaft, :class:`hil.harbour.PlantFaultHooks`)."""
    etas = [float(e) for e in etas]
    seeds = [int(x) for x in seeds]
    ns, ng = len(seeds), len(etas)
    run_seeds = np.tile(seeds, ng + 1)  # last block: the free-drift references
    eta = np.concatenate([np.repeat(etas, ns), np.full(ns, etas[0])])
    free = np.concatenate([np.zeros(ng * ns, bool), np.ones(ns, bool)])
    st = simulate(s, seeds=run_seeds, gains={"eta": eta, "free": free}, ekf=ekf,
                  progress=progress, hooks=hooks).stats()
    points = [_point("free drift", float("nan"), st, slice(ng * ns, None))]
    for i, e in enumerate(etas):
        points.append(_point(f"eta={e:g}", e, st, slice(i * ns, (i + 1) * ns)))
    return points


def _point(label: str, eta: float, st: dict[str, np.ndarray], sel) -> dict[str, Any]:
    d = {k: v[sel] for k, v in st.items()}
    return {
        "label": label, "eta": eta, "runs": int(len(d["drr"])),
        "drr": float(np.mean(d["drr"])), "drr_sd": float(np.std(d["drr"])),
        "input": float(np.mean(d["rpm_std_norm"])),
        "input_sd": float(np.std(d["rpm_std_norm"])),
        "position_std_m": float(np.mean(d["position_std_m"])),
        "ground_velocity_std_mps": float(np.mean(d["ground_velocity_std_mps"])),
        "fluid_velocity_std_mps": float(np.mean(d["fluid_velocity_std_mps"])),
        "rpm_max_abs": float(np.max(d["rpm_max_abs"])),
        "rpm_demand_max_abs": float(np.max(d["rpm_demand_max_abs"])),
        "pct_time_saturated": float(np.mean(d["pct_time_saturated"])),
    }
