"""A scenario turned into the firmware's task parameters: the DCC's AR model, EKF and SMC
settings (:func:`dcc_params`), the motor task's bench data (:func:`motor_maps`), the sensor
tasks' rates (:func:`sensor_params`) and the emulated units' properties
(:func:`device_settings`). The firmware gets plain numbers; it never reads a scenario."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from hil.children import HilError
from hil.scenario import Scenario, firmware_model_params

DCC_TASK = "firmware_sim.tasks.dcc:DccTask"
OPEN_LOOP_TASK = "firmware_sim.tasks.open_loop:OpenLoopTask"


def motor_maps(s: Scenario, step_v: float = 0.5) -> dict[str, dict[str, list[float]]]:
    """(voltage, steady shaft speed) pairs per shaft of the scenario's plant
    (:func:`hil.world.shaft_bench`, the same bench data as the study's motor plant): what
    the firmware fits its cubic maps to."""
    from hil.world import shaft_bench, vehicle_params

    bench = shaft_bench(vehicle_params(s).shafts, step_v)
    return {name: {"voltages": v.tolist(), "speeds": n.tolist()}
            for name, (v, n) in zip(("port", "stbd"), bench, strict=True)}


def dcc_params(s: Scenario) -> dict[str, Any]:
    """DccTask parameters of the scenario: the AR model fitted to the design record (as the
    study does), the EKF noise settings and the SMC gains."""
    from hil.study.controllers import fit_disturbance_ar, smc_params

    if s.controller.name == "open-loop":  # the identification input (hil.excite)
        from hil.excite import firmware_params

        return firmware_params(s)
    if s.controller.name != "dcc":
        raise HilError(f"controller.name: the HIL firmware flies the DCC; scenario "
                       f"{s.name!r} asks for {s.controller.name!r}")
    e = s.controller.ekf
    ar = fit_disturbance_ar(s, e.ar_order)
    return {"ar": {"coeffs": np.asarray(ar.coeffs).tolist(),
                   "innovation_var": float(ar.innovation_var), "mean": float(ar.mean)},
            "smc": asdict(smc_params(s)), "model": asdict(firmware_model_params(s)),
            "r_nav": e.r_nav, "r_adv": e.r_adv,
            "r_dvl": e.r_dvl, "x0_m": s.run.initial_position_m, "setpoint_m": s.run.setpoint_m}


def sensor_params(s: Scenario) -> dict[str, dict[str, Any]]:
    """Sensor task parameters (rates, ADV range) from the scenario's sensor spec."""
    sp = s.sensors
    return {"dvl": {"rate_hz": sp.dvl_rate_hz},
            "adv": {"rate_hz": sp.adv_rate_hz, "velocity_range_cm_s": int(sp.adv_range_cm_s)},
            "compass": {"rate_hz": s.run.control_rate_hz}, "aux": {}}


def sonar_params(s: Scenario) -> dict[str, Any] | None:
    """SonarTask parameters of ``[devices.sonar]`` (None when it is off): the head's
    settings, the cluster limits and the station axis its pose is referred to."""
    so, v = s.devices.sonar, s.vehicle
    if not so.enabled:
        return None
    return {"range_m": so.range_m, "step_deg": so.step_deg, "threshold": so.threshold,
            "min_cells": so.min_cells, "max_cells": so.max_cells,
            "origin_ne": [v.north_m, v.east_m], "axis_heading_deg": v.heading_deg}


def device_settings(s: Scenario) -> dict[str, dict[str, Any]]:
    """Emulator settings that are properties of the units (not commands): the ADV's excess
    noise, the DVL's single-ping noise (the scenario's figure where given); with
    ``[devices.sonar]`` the sonar's, and the world's reflectors it echoes from."""
    sp = s.sensors
    out: dict[str, dict[str, Any]] = {"adv": {"excess_noise": float(sp.excess_noise)}}
    if sp.dvl_noise_mps >= 0:
        out["dvl"] = {"noise_std_m_s": float(sp.dvl_noise_mps)}
    so = s.devices.sonar
    if so.enabled:  # the world's reflectors, from the path that builds the plant's world
        from hil.world import world_targets

        out["sonar"] = {"range_m": so.range_m, "step_deg": so.step_deg,
                        "speck_rate": so.speck_rate,
                        "targets": [r.as_list() for r in world_targets(s)]}
    if sp.adv_noise_mps >= 0:
        raise HilError("sensors.adv_noise_mps: the ADV emulator derives its noise from range "
                       "and rate (vendor formula x excess_noise); an explicit figure is not "
                       "supported in HIL runs")
    return out
