"""A scenario's ``[heading]`` table turned into the firmware's and the plant's heading-hold
parameters (the HIL side knows the vehicle; the firmware gets plain numbers).

:func:`heading_params` is the ``heading=`` argument of
:func:`firmware_sim.phoenix.phoenix_config` (None unless ``heading.yaw``): the schedule, the
PD design, the gyro-offset correction and the design model I r' + d r = N of the hovering
yaw - "measured" on plant.yaw as the motor maps are measured on plant.propulsion: the
inertia with added inertia and the linear damping at u = 0 (d_r only: the least damping the
hull has, so the PD's kd is not short of it), the tunnel thrusters' arms and force law.
:func:`hil.world.plant_yaw_params` is the plant's ``World.yaw``.
"""

from __future__ import annotations

from typing import Any

from hil.scenario import Scenario
from hil.world import plant_yaw_params


def heading_params(s: Scenario) -> dict[str, Any] | None:
    """phoenix_config(heading=...) of scenario ``s`` (None without ``heading.yaw``)."""
    p = plant_yaw_params(s)
    if p is None:
        return None
    h = s.heading
    return {"schedule": [list(r) for r in h.schedule(s.vehicle.heading_deg)],
            "design": {"inertia_kg_m2": p.inertia_kg_m2, "damping_n_m_s": p.damping_n_m_s},
            "thrusters": {"arms_m": [abs(x) for x in p.thruster_x_m],
                          "force_ref_n": p.thruster_force_n, "ref_v": p.thruster_ref_v,
                          "limit_v": p.thruster_limit_v},
            "wn_rad_s": h.wn_rad_s, "zeta": h.zeta, "offset_deg": h.offset_deg,
            "offset_sign": h.offset_sign, "rate_tau_s": h.rate_tau_s,
            "autopilot": h.autopilot, **_mission(s)}


MISSIONS = {"schedule": None, "seaway": "firmware_sim.tasks.seaway:SeawayHeadingTask"}
"""``heading.mission`` -> the heading_mission task class (None: the time schedule)."""


def _mission(s: Scenario) -> dict[str, Any]:
    """phoenix_config heading keys of ``heading.mission``: "schedule" (the time schedule)
    or "seaway" (the online estimator heads into the dominant waves, starting from the
    vehicle's heading)."""
    if s.heading.mission not in MISSIONS:
        raise ValueError(f"heading.mission: {s.heading.mission!r} is not one of "
                         f"{', '.join(MISSIONS)}")
    cls = MISSIONS[s.heading.mission]
    if cls is None:
        return {}
    return {"mission": cls, "mission_params": {"initial_heading_deg": s.vehicle.heading_deg}}
