"""The DCC task: asynchronous EKF (firmware_sim.control.ekf) + sliding-mode surge law
(firmware_sim.control.smc), dissertation chapter VI, 8 Hz.

Per tick it fuses the channels that are fresh this tick (bus field written in this tick):
``x`` = ``nav_x`` (navigation task, every tick), ``u_r`` = minus the ADV's x component
(``adv_vel_body``: water relative to the probe, so the vehicle relative to the water is its
negative), ``u_g`` = the DVL's forward bottom-track velocity (``dvl_vel_body[0]``) while it
has bottom lock. A channel the safety monitor degraded (``safety_use`` False for ``adv`` or
``dvl``) is not fused. The EKF predicts with the command held over the past tick; the SMC then
computes the new command from the estimates (X, u_r, F) and the estimated water velocity
u_f fed forward, exactly as the in-process study's DCC adapter (hil.study.controllers.DCC).

Parameters (all from the configuration, nothing typed in): ``ar`` = {coeffs, innovation_var,
mean} (the AR disturbance model the HIL side fitted to the design record), ``r_nav`` (mm^2),
``r_adv``, ``r_dvl`` ((mm/s)^2; R_ADV = 100 as flown after the sheared pins), ``smc`` =
SMCParams fields, ``x0_m`` and ``setpoint_m``, ``model`` = SurgeModelParams fields (the
firmware's surge model; Table 4.1 if absent). Output ``n_cmd`` (rev/s, one equivalent
shaft, saturated at n_max), estimates ``est_x`` m, ``est_u_r`` m/s, ``est_F`` m/s^2,
``est_u_f`` m/s and ``dcc_fused`` (bit 0 nav, 1 ADV, 2 DVL fused this tick).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from firmware_sim.bus import Sample
from firmware_sim.task import Task, Tick
from firmware_sim.tasks.sensors import fresh, fresh_finite

_BITS = {"x": 1, "u_r": 2, "u_g": 4}
USE = ("dvl", "adv", "compass", "depth")  # order of the safety task's ``safety_use``


class DccTask(Task):
    """EKF + SMC (module docstring)."""

    consumes = ("nav_x", "adv_vel_body", "dvl_vel_body", "dvl_valid", "safety_use")
    produces = ("n_cmd", "est_x", "est_u_r", "est_F", "est_u_f", "dcc_fused")

    def __init__(self, ar: Mapping[str, Any], smc: Mapping[str, Any], r_nav: float = 100.0,
                 r_adv: float = 100.0, r_dvl: float = 9.0, x0_m: float = 0.0,
                 setpoint_m: float = 0.0, model: Mapping[str, float] | None = None) -> None:
        from firmware_sim.control.ar import ARModel
        from firmware_sim.control.ekf import EKFDesign, SurgeEKF
        from firmware_sim.control.smc import SlidingModeController, SMCParams
        from firmware_sim.model import SurgeModel, SurgeModelParams

        surge = SurgeModel(SurgeModelParams(**dict(model or {})))
        disturbance = ARModel(np.asarray(ar["coeffs"], float), float(ar["innovation_var"]),
                              float(ar.get("mean", 0.0)))
        design = EKFDesign(model=surge, ar=disturbance, r_x=r_nav, r_adv=r_adv, r_dvl=r_dvl)
        self.ekf = SurgeEKF(design, X0=float(x0_m))
        self.law = SlidingModeController(SMCParams(**dict(smc)), surge)
        self.x_d = float(setpoint_m)
        self.n_prev = 0.0

    def measurements(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, float]:
        """The EKF channels fresh this tick."""
        z: dict[str, float] = {}
        use = inputs.get("safety_use")
        ok = dict(zip(USE, np.asarray(use.value, bool).tolist(), strict=True)) \
            if use is not None and use.valid else {}
        if fresh_finite(inputs["nav_x"], tick):
            z["x"] = float(inputs["nav_x"].value)
        if ok.get("adv", True) and fresh_finite(inputs["adv_vel_body"], tick, (0,)):
            z["u_r"] = -float(inputs["adv_vel_body"].value[0])
        dv, lock = inputs["dvl_vel_body"], inputs["dvl_valid"]
        if ok.get("dvl", True) and fresh_finite(dv, tick, (0,)) and fresh(lock, tick) \
                and lock.value:
            z["u_g"] = float(dv.value[0])
        return z

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        z = self.measurements(tick, inputs)
        X, u_r, F, u_f = self.ekf.step(self.n_prev, z)
        n = float(self.law.step(X, u_r, F, u_f, self.x_d))
        self.n_prev = n
        return {"n_cmd": n, "est_x": X, "est_u_r": u_r, "est_F": F, "est_u_f": u_f,
                "dcc_fused": sum(_BITS[c] for c in z)}

    def on_stop(self) -> dict[str, Any]:
        return {"n_cmd": 0.0}
