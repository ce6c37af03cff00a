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


def autopilot_design() -> dict[str, Any]:
    """The heading autopilot's vehicle data "measured" on plant.yaw (as
    :func:`heading_params` does): ``design`` (the hovering design model I r' + d r = N),
    ``thrusters`` (the lateral tunnel thrusters) and ``rudder`` (the rudders' yaw moment per
    rad per (m/s)^2, plant.yaw.phoenix at 1 m/s, their travel, and the surge-related yaw
    damping d_ur per m/s)."""
    from plant import yaw

    tp = yaw.thrusters()
    at1 = yaw.phoenix(1.0)
    return {"design": {"inertia_kg_m2": tp.inertia_kg_m2, "damping_n_m_s": tp.damping_n_m_s},
            "thrusters": {"arms_m": [abs(x) for x in tp.thruster_x_m],
                          "force_ref_n": tp.thruster_force_n, "ref_v": tp.thruster_ref_v,
                          "limit_v": tp.thruster_limit_v},
            "rudder": {"moment_n_m_rad_per_mps2": at1.rudder_n_m_rad,
                       "limit_rad": at1.rudder_limit_rad,
                       "damping_ur": tp.surge_damping_n_s2}}


def depth_design() -> dict[str, Any]:
    """The depth autopilot's vehicle data (firmware_sim.tasks.depth) "measured" on the
    6-DOF plant's parameters (plant.sixdof.DEFAULT_PARAMS, plant.hull): heave mass with
    added mass, no linear heave damping at rest (cross-flow only), the net buoyancy, the
    pitch inertia with added inertia and its linear damping M_q, the restoring stiffness
    W z_G (per rad), the planes' pitch moment per rad per (m/s)^2 (bow and stern together:
    |Z_uu_delta_p| 1/2 rho L^3 (0.283 + 0.377)), their travel; the vertical thrusters."""
    from plant import hull, sixdof

    p = sixdof.DEFAULT_PARAMS
    m = p.mass_matrix
    return {"design": {"heave_mass_kg": float(m[2, 2]), "heave_damping_n_s_m": 0.0,
                       "net_buoyancy_n": float(p.buoyancy_n - p.weight_n),
                       "pitch_inertia_kg_m2": float(m[4, 4]),
                       "pitch_damping_n_m_s": float(-p.scale(5) * hull.M_Q),
                       "restoring_n_m_rad": float(p.weight_n * p.r_g_m[2]
                                                  - p.buoyancy_n * p.r_b_m[2]),
                       "plane_n_m_rad_per_mps2": float(abs(hull.Z_UU_DELTA_P) * p.scale(3)
                                                       * sum(hull.RUDDER_ARMS_L)),
                       "plane_limit_rad": float(p.fin_limit_rad)},
            "thrusters": {"force_ref_n": p.thrusters.thruster_force_n,
                          "ref_v": p.thrusters.thruster_ref_v,
                          "limit_v": p.thrusters.thruster_limit_v}}


def mission_params(s: Scenario, mission: Any, events_path: str | None = None
                   ) -> tuple[dict[str, Any], dict[str, Any]]:
    """(heading, script) of :func:`firmware_sim.phoenix.phoenix_config` for flying the
    :class:`hil.mission.Mission` ``mission`` in scenario ``s``: the autopilot's design
    data (:func:`autopilot_design`), the mission's legs, reference (the mission's
    ``reference_deg``, else the vehicle's initial heading: the reference is initialised
    at launch), gyro offset, shortest-turn switch and the firmware's surge model."""
    from hil.scenario import firmware_model_params

    ap = autopilot_design()
    h = s.heading
    ref = s.vehicle.heading_deg if mission.reference_deg is None else mission.reference_deg
    heading = {"schedule": [[0.0, float(ref)]], "design": ap["design"],
               "thrusters": ap["thrusters"], "rate_tau_s": h.rate_tau_s}
    m = firmware_model_params(s)
    script = {**mission.firmware_params(ref), "rudder": ap["rudder"], "depth": depth_design(),
              "offset_deg": mission.offset_deg, "offset_sign": mission.offset_sign,
              "shortest_turn": mission.shortest_turn,
              "model": {"alpha": m.alpha, "beta": m.beta, "gamma": m.gamma, "tau": m.tau}}
    if events_path:
        script["events_path"] = events_path
    return heading, script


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
