"""A mission flown in-process (fast, deterministic): the firmware's mission tasks called
tick by tick on sensor samples made from a horizontal-plane plant, no processes.

What it composes (nothing new is modelled here):

* plant: the surge model (plant.surge, eq. 2.94, both shafts at the commanded speed) for
  the speed through the water u, the yaw equation of plant.yaw with the rudder moment
  b0 u^2 delta (b0 = plant.yaw.phoenix(1 m/s).rudder_n_m_rad) plus the lateral tunnel
  thrusters' moment (plant.yaw.thruster_moment) and the speed-dependent damping of
  plant.yaw's hovering form, and the planar kinematics x' = u cos(psi) + c_N,
  y' = u sin(psi) + c_E (no sway: the Phoenix set has N_uv = 0, plant.yaw). This is the
  horizontal reduction of the 6-DOF vehicle; the full stack flies the plant process;
* sensors: the DVL's bottom-track velocity (body, 2 Hz, white noise 3 mm/s: RDI
  short-term figure) and the heading word (8 Hz, 0.1 deg resolution as the TCM2's, plus a
  directional-gyro bias ``gyro_bias_deg``: the gyro reads true + bias);
* firmware: MissionNavigationTask, MissionTask and HeadingTask (law "smc") exactly as the
  executive runs them (their ``iterate`` with :class:`firmware_sim.bus.Sample` s); the
  mission's shaft speed goes to the shafts directly (the transit legs; station legs need
  the DCC, i.e. the full stack).

Positions: m in the mission's reference frame (x along ``reference_deg``, y to
starboard); true north/east for the plot: (x, y) rotated by the reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hil.heading_hold import autopilot_design
from hil.mission import Mission

PERIOD_S = 0.125


@dataclass(frozen=True)
class Flight:
    """A flown mission: t (s), truth x, y (m, reference frame), heading (deg true,
    unwrapped), nav x, y (m, the firmware's dead reckoning), rudder (rad), mission leg
    index per tick, and the manager's events (dicts)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading_deg: np.ndarray
    nav_x: np.ndarray
    nav_y: np.ndarray
    rudder: np.ndarray
    leg: np.ndarray
    events: list[dict[str, Any]]


def fly(mission: Mission, *, reference_deg: float | None = None, shortest: bool | None = None,
        duration_s: float | None = None, seed: int = 1, current_mps: float = 0.0,
        current_to_deg: float = 0.0, gyro_bias_deg: float = 0.0) -> Flight:
    """Fly ``mission`` (``shortest``/``duration_s`` override the file's); module docstring."""
    from firmware_sim.bus import Sample
    from firmware_sim.task import Tick
    from firmware_sim.tasks.heading import HeadingTask
    from firmware_sim.tasks.mission import MissionNavigationTask, MissionTask
    from plant import surge, yaw
    from plant.integrate import rk4_step

    ref = float(mission.reference_deg if reference_deg is None else reference_deg)
    short = mission.shortest_turn if shortest is None else shortest
    dur = mission.run_duration_s() if duration_s is None else duration_s
    rng = np.random.default_rng(seed)
    ap = autopilot_design()
    nav = MissionNavigationTask(reference_deg=ref, offset_deg=mission.offset_deg,
                                offset_sign=mission.offset_sign)
    man = MissionTask(**mission.firmware_params(ref))
    hdg = HeadingTask(ap["design"], ap["thrusters"], law="smc", rudder=ap["rudder"],
                      shortest_turn=short, reference_deg=ref, offset_deg=mission.offset_deg,
                      offset_sign=mission.offset_sign)
    sp, tp = surge.SurgeParams(), yaw.thrusters()
    b0 = ap["rudder"]["moment_n_m_rad_per_mps2"]
    cur = current_mps * np.array([math.cos(math.radians(current_to_deg)),
                                  math.sin(math.radians(current_to_deg))])
    s_surge = np.zeros(3)
    y_yaw = np.array([math.radians(ref), 0.0])
    north = east = 0.0
    bus: dict[str, Sample] = {}

    def put(k: int, out: dict[str, Any]) -> None:
        for name, v in out.items():
            old = bus.get(name)
            bus[name] = Sample(v, (old.seq if old else 0) + 2, k, k * PERIOD_S, True)

    def get(name: str) -> Sample:
        return bus.get(name, Sample(None, 0, -1, 0.0, False))

    n_ticks = int(round(dur / PERIOD_S))
    rows = np.empty((n_ticks, 8))
    done_at = None
    for k in range(n_ticks):
        t = k * PERIOD_S
        tick = Tick(k, t, PERIOD_S, 0)
        psi = float(y_yaw[0])
        u = float(s_surge[1])
        if k % 4 == 0:  # DVL 2 Hz: body velocity over the ground
            ce = (cur[0] * math.cos(psi) + cur[1] * math.sin(psi),
                  -cur[0] * math.sin(psi) + cur[1] * math.cos(psi))
            put(k, {"dvl_vel_body": np.array([u + ce[0], ce[1], 0.0])
                    + rng.normal(0, 0.003, 3) * [1, 1, 0], "dvl_valid": True})
        heading_word = round((math.degrees(psi) + gyro_bias_deg) % 360.0, 1) % 360.0
        put(k, {"compass_heading_deg": heading_word})
        put(k, nav.iterate(tick, {n: get(n) for n in nav.consumes}))
        put(k, man.iterate(tick, {n: get(n) for n in man.consumes}))
        if man.manager.state in ("done", "aborted") and done_at is None:
            done_at = t
        if done_at is not None and t > done_at + 5.0:
            rows = rows[:k]
            break
        cons = HeadingTask.consumes + HeadingTask.MISSION_CONSUMES
        put(k, hdg.iterate(tick, {n: get(n) for n in cons}))
        n = float(get("mission_n_cmd").value)
        n = 0.0 if not math.isfinite(n) else n
        delta = float(get("rudder_cmd_rad").value)
        m_th = float(yaw.thruster_moment(np.asarray(get("thruster_cmd_v").value, float), tp))
        xy = get("nav_xy").value
        rows[k] = (t, north, east, math.degrees(psi), xy[0], xy[1], delta,
                   get("mission_leg").value)
        # plant step [t, t + T]
        s_surge = surge.step(s_surge, [n, n], t, PERIOD_S, None, sp, substeps=2)
        moment = b0 * u * u * delta + m_th
        y_yaw = rk4_step(lambda _t, s, m=moment, uu=u: yaw.thruster_derivative(s, m, uu, tp),
                         t, y_yaw, PERIOD_S)
        north += PERIOD_S * (u * math.cos(psi) + cur[0])
        east += PERIOD_S * (u * math.sin(psi) + cur[1])
    a = math.radians(ref)  # true north/east -> reference frame
    x = rows[:, 1] * math.cos(a) + rows[:, 2] * math.sin(a)
    y = -rows[:, 1] * math.sin(a) + rows[:, 2] * math.cos(a)
    return Flight(rows[:, 0], x, y, rows[:, 3], rows[:, 4], rows[:, 5], rows[:, 6],
                  rows[:, 7].astype(int), [e.as_dict() for e in man.manager.events])
