"""Controller adapters of the in-process study (:mod:`hil.study`): firmware algorithms from
:mod:`firmware_sim.control` wired to the study's truth and simulated measurements.

Each adapter steps a batch of B runs. Runs that share the same gains share one firmware
controller object applied to their slice of the batch (the firmware classes are
vectorised over runs but take scalar design parameters), so a sweep over 4 gains costs
4 controller calls per tick, not 4 x seeds.

Units: X m, u_r m/s, F m/s^2, u_f m/s, n rev/s (one equivalent shaft, both shafts get it).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hil.scenario import Scenario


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


def smc_params(s: Scenario, eta: float | None = None):
    """The firmware SMCParams of the scenario (optionally another eta)."""
    from firmware_sim.control.smc import SMCParams

    c = s.controller.smc
    return SMCParams(eta=c.eta if eta is None else eta, phi=c.phi, lam=c.lam,
                     n_max_rpm=c.n_max_rpm)


class _Grouped:
    """Base: one firmware object per gain group."""

    estimates: dict[str, np.ndarray] | None = None

    def __init__(self, batch: int):
        self.batch = batch
        self.out = np.zeros(batch)


class SMCTrue(_Grouped):
    """Case III: SMC on the true states with the measured (true) u_f fed forward."""

    def __init__(self, s: Scenario, batch: int, gains: dict[str, np.ndarray]):
        from firmware_sim.control.smc import SlidingModeController

        super().__init__(batch)
        self.x_d = s.run.setpoint_m
        self.parts = [(SlidingModeController(smc_params(s, g.get("eta"))), idx)
                      for g, idx in groups(gains, ("eta",), batch)]

    def step(self, truth: dict[str, np.ndarray], meas: dict[str, np.ndarray]) -> np.ndarray:
        for ctrl, idx in self.parts:
            self.out[idx] = ctrl.step(truth["x"][idx], truth["u_r"][idx], truth["thrust"][idx],
                                      truth["u_f"][idx], self.x_d)
        return self.out


class DCC(_Grouped):
    """Chapter VI: EKF on the noisy asynchronous sensors, SMC on the estimates."""

    def __init__(self, s: Scenario, batch: int, gains: dict[str, np.ndarray],
                 ekf: str = "filterpy"):
        from firmware_sim.control.smc import SlidingModeController

        super().__init__(batch)
        self.x_d = s.run.setpoint_m
        self.n_prev = np.zeros(batch)
        self.parts: list[tuple[Any, Any, np.ndarray]] = []
        for g, idx in groups(gains, ("eta", "r_adv"), batch):
            ctrl = SlidingModeController(smc_params(s, g.get("eta")))
            filt = make_ekf(s, len(idx), g.get("r_adv"), kind=ekf)
            self.parts.append((ctrl, filt, idx))
        self.estimates = {k: np.zeros(batch) for k in ("x", "u_r", "thrust", "u_f")}

    def step(self, truth: dict[str, np.ndarray], meas: dict[str, np.ndarray]) -> np.ndarray:
        for ctrl, filt, idx in self.parts:
            z = {c: v[idx] for c, v in meas.items()}
            x, u_r, f, u_f = filt.step(self.n_prev[idx], z)
            self.out[idx] = ctrl.step(x, u_r, f, u_f, self.x_d)
            for key, val in zip(("x", "u_r", "thrust", "u_f"), (x, u_r, f, u_f), strict=True):
                self.estimates[key][idx] = val
        self.n_prev = self.out.copy()
        return self.out


def make_ekf(s: Scenario, batch: int, r_adv: float | None, kind: str = "filterpy"):
    """An EKF stepping ``batch`` runs: ``step(n_cmd (b,), z) -> (X, u_r, F, u_f)``."""
    raise NotImplementedError("firmware_sim.control EKF not yet available")


class LQRTrue(_Grouped):
    """Case I (``ar=False``) and Case II (``ar=True``) on the true states."""

    def __init__(self, s: Scenario, batch: int, gains: dict[str, np.ndarray], ar: bool):
        raise NotImplementedError("firmware_sim.control LQR not yet available")
