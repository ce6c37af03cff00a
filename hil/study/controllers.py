"""Controller adapters of the in-process study (:mod:`hil.study`): firmware algorithms from
:mod:`firmware_sim.control` wired to the study's truth and simulated measurements.

Each adapter steps a batch of B runs. Runs that share the same gains share one firmware
controller object applied to their slice of the batch (the firmware classes are
vectorised over runs but take scalar design parameters), so a sweep over 4 gains costs
4 controller calls per tick, not 4 x seeds.

Units: X m, u_r m/s, F m/s^2, u_f m/s, n rev/s (one equivalent shaft, both shafts get it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hil.scenario import Scenario

if TYPE_CHECKING:  # the firmware is imported where used (keeps `import hil` light)
    from firmware_sim.control.ar import ARModel
    from firmware_sim.control.ekf import BatchSurgeEKF, EKFDesign
    from firmware_sim.control.smc import SMCParams


def groups(gains: dict[str, np.ndarray], keys: tuple[str, ...], batch: int,
           ) -> list[tuple[dict[str, float], np.ndarray]]:
    """Split the batch by the distinct values of ``gains[keys]``: [(values, run indices)]."""
    present = [k for k in keys if k in gains]
    if not present:
        return [({}, np.arange(batch))]
    table = np.stack([np.asarray(gains[k], float) for k in present], axis=1)
    uniq, inv = np.unique(table, axis=0, return_inverse=True)
    inv = np.asarray(inv).reshape(-1)
    return [({k: float(v) for k, v in zip(present, row, strict=True)}, np.flatnonzero(inv == i))
            for i, row in enumerate(uniq)]


def smc_params(s: Scenario, eta: float | None = None) -> SMCParams:
    """The firmware SMCParams of the scenario (optionally another eta [rev^2/s^2]).

    Every field comes from the scenario's ``controller.smc`` table, including
    ``controller.smc.eta_acts_on`` (``n_abs_n``, the firmware reading, or ``sigma_dot``,
    the literal one), so both readings of the gain can be compared from the CLI with
    ``--set controller.smc.eta_acts_on=sigma_dot``."""
    from firmware_sim.control.smc import SMCParams

    c = s.controller.smc
    return SMCParams(eta=c.eta if eta is None else eta, phi=c.phi, lam=c.lam,
                     n_max_rpm=c.n_max_rpm, eta_acts_on=c.eta_acts_on)


def firmware_model(s: Scenario):
    """The firmware's surge model (``controller.model``: Table 4.1 unless re-identified)."""
    from firmware_sim.model import SurgeModel
    from hil.scenario import firmware_model_params

    return SurgeModel(firmware_model_params(s))


class _Grouped:
    """Base: one firmware object per gain group. ``out`` (B,) is the command of the last
    step (rev/s, clipped at n_max by the firmware law), ``demand`` (B,) the law's command
    before that clip (its ``last_n_unsat``; free-drift rows 0)."""

    estimates: dict[str, np.ndarray] | None = None

    def __init__(self, batch: int):
        self.batch = batch
        self.out = np.zeros(batch)
        self.demand = np.zeros(batch)


class SMCTrue(_Grouped):
    """Case III: SMC on the true states with the measured (true) u_f fed forward.
    Rows with ``gains["free"]`` true drift freely (n = 0)."""

    def __init__(self, s: Scenario, batch: int, gains: dict[str, np.ndarray]):
        from firmware_sim.control.smc import SlidingModeController

        super().__init__(batch)
        self.x_d = s.run.setpoint_m
        free = np.asarray(gains.get("free", np.zeros(batch)), bool)
        active = np.flatnonzero(~free)
        sub = {k: np.asarray(v)[active] for k, v in gains.items() if k != "free"}
        model = firmware_model(s)
        self.parts = [(SlidingModeController(smc_params(s, g.get("eta")), model),
                       active[idx])
                      for g, idx in groups(sub, ("eta",), len(active))]

    def step(self, truth: dict[str, np.ndarray], meas: dict[str, np.ndarray]) -> np.ndarray:
        for ctrl, idx in self.parts:
            self.out[idx] = ctrl.step(truth["x"][idx], truth["u_r"][idx], truth["thrust"][idx],
                                      truth["u_f"][idx], self.x_d)
            self.demand[idx] = ctrl.last_n_unsat
        return self.out


class DCC(_Grouped):
    """Chapter VI: EKF on the noisy asynchronous sensors, SMC on the estimates.

    Runs with equal ``r_adv`` share one (batched) EKF, runs with equal ``eta`` one SMC.
    Rows with ``gains["free"]`` true are free-drift references inside the same batch:
    n = 0 and no filter (the sweep's zero-input point costs no separate loop).
    """

    def __init__(self, s: Scenario, batch: int, gains: dict[str, np.ndarray],
                 ekf: str = "filterpy"):
        from firmware_sim.control.smc import SlidingModeController

        super().__init__(batch)
        self.x_d = s.run.setpoint_m
        free = np.asarray(gains.get("free", np.zeros(batch)), bool)
        active = np.flatnonzero(~free)
        sub = {k: np.asarray(v)[active] for k, v in gains.items() if k != "free"}
        self.filters = [(make_ekf(s, len(idx), g.get("r_adv"), kind=ekf), active[idx])
                        for g, idx in groups(sub, ("r_adv",), len(active))]
        model = firmware_model(s)
        self.laws = [(SlidingModeController(smc_params(s, g.get("eta")), model),
                       active[idx])
                     for g, idx in groups(sub, ("eta",), len(active))]
        self.estimates = {k: np.full(batch, np.nan) for k in ("x", "u_r", "thrust", "u_f")}

    def step(self, truth: dict[str, np.ndarray], meas: dict[str, np.ndarray]) -> np.ndarray:
        est = self.estimates
        for filt, idx in self.filters:
            z = {c: v[idx] for c, v in meas.items()}
            out = filt.step(self.out[idx], z)  # the command held over the past tick
            for key, val in zip(("x", "u_r", "thrust", "u_f"), out, strict=True):
                est[key][idx] = val
        for law, idx in self.laws:
            self.out[idx] = law.step(est["x"][idx], est["u_r"][idx], est["thrust"][idx],
                                     est["u_f"][idx], self.x_d)
            self.demand[idx] = law.last_n_unsat
        return self.out


def design_record(s: Scenario, duration_s: float = 600.0) -> np.ndarray:
    """u_f along the hull (m/s, current included) of the design record sampled at the
    firmware period T: the scenario's sea drawn with ``controller.design_seed``."""
    from hil.world import disturbance_for_seeds

    dt = 1.0 / s.run.control_rate_hz
    n = int(round(duration_s / dt))
    if s.sea.kind == "record":  # the offset draw needs room for the design record too
        duration_s = min(duration_s, s.run.duration_s)
        n = int(round(duration_s / dt))
    return disturbance_for_seeds(s, [s.controller.design_seed], dt, n, 1).u[0]


def fit_disturbance_ar(s: Scenario, order: int) -> ARModel:
    """AR(order) model of the design record (least squares; mean = the steady current).
    Still water (no variation) raises ValueError naming sea.kind."""
    from firmware_sim.control.ar import fit_ar

    rec = design_record(s)
    if np.std(rec) == 0:
        raise ValueError(f"sea.kind: {s.sea.kind!r} has no wave motion to fit the AR "
                         f"disturbance model of {s.controller.name} to")
    return fit_ar(rec, order)


class _FilterpyBank:
    """One filterpy SurgeEKF per run, stepped in a loop (the firmware's own filter)."""

    def __init__(self, design: EKFDesign, batch: int, x0: float) -> None:
        from firmware_sim.control.ekf import SurgeEKF

        self.filters = [SurgeEKF(design, X0=x0) for _ in range(batch)]

    def step(self, n_cmd: np.ndarray, z: dict[str, np.ndarray]
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        out = np.array([f.step(float(n_cmd[b]), {c: float(v[b]) for c, v in z.items()})
                        for b, f in enumerate(self.filters)])
        return out[:, 0], out[:, 1], out[:, 2], out[:, 3]


def ekf_design(s: Scenario, r_adv: float | None = None) -> EKFDesign:
    """The firmware EKFDesign of the scenario (AR fitted to the design record)."""
    from firmware_sim.control.ekf import EKFDesign
    e = s.controller.ekf
    return EKFDesign(model=firmware_model(s), ar=fit_disturbance_ar(s, e.ar_order),
                     r_x=e.r_nav, r_adv=e.r_adv if r_adv is None else r_adv, r_dvl=e.r_dvl)


def make_ekf(s: Scenario, batch: int, r_adv: float | None, kind: str = "filterpy"
             ) -> BatchSurgeEKF | _FilterpyBank:
    """An EKF stepping ``batch`` runs: ``step(n_cmd (b,), z) -> (X, u_r, F, u_f)``.
    ``kind``: ``filterpy`` (SurgeEKF per run) or ``batch`` (BatchSurgeEKF)."""
    from firmware_sim.control.ekf import BatchSurgeEKF

    design = ekf_design(s, r_adv)
    if kind == "batch":
        return BatchSurgeEKF(design, batch, X0=s.run.initial_position_m)
    if kind == "filterpy":
        return _FilterpyBank(design, batch, s.run.initial_position_m)
    raise ValueError(f"ekf: unknown kind {kind!r}; use filterpy or batch")


class LQRTrue(_Grouped):
    """Case I (``ar=False``) and Case II (``ar=True``, AR model of u_f - u_c fitted to the
    design record, estimator fed by the true u_f) on the true states. Runs with equal
    control weight ``r`` share one design."""

    def __init__(self, s: Scenario, batch: int, gains: dict[str, np.ndarray], ar: bool):
        from firmware_sim.control.lqr import LQRARController, LQRController

        super().__init__(batch)
        c = s.controller.lqr
        self.x_d = s.run.setpoint_m
        self.ar = ar
        q = np.diag(c.q)
        n_max = s.controller.smc.n_max_rpm if c.saturate else None
        model = fit_disturbance_ar(s, c.ar_order) if ar else None
        self.parts = []
        for g, idx in groups(gains, ("r",), batch):
            r = np.array([[g.get("r", c.r)]])
            if ar:
                law = LQRARController.design(model, u_c=c.u_c, Q=q, R=r, n_max_rpm=n_max,
                                             model=firmware_model(s))
            else:
                law = LQRController.design(u_c=c.u_c, Q=q, R=r, n_max_rpm=n_max,
                                           model=firmware_model(s))
            self.parts.append((law, idx))

    def step(self, truth: dict[str, np.ndarray], meas: dict[str, np.ndarray]) -> np.ndarray:
        for law, idx in self.parts:
            args = (truth["x"][idx], truth["u_r"][idx], truth["thrust"][idx])
            if self.ar:
                self.out[idx] = law.step(*args, truth["u_f"][idx], self.x_d)
            else:
                self.out[idx] = law.step(*args, self.x_d)
            self.demand[idx] = law.last_n_unsat
        return self.out
