"""The depth autopilot of a mission (QNX side): planes at speed, vertical tunnel thrusters
at low speed, the sliding-mode law of firmware_sim.control.heading (Healey & Lienard 1993)
on each loop.

Inputs (bus): ``depth_m`` (depth cell, m positive down, 2 Hz), ``compass_pitch_deg``
(TCM2, bow up positive), ``depth_cmd_m`` (the mission manager), ``dvl_vel_body`` (the
forward speed over the ground picks the actuator, as the heading task does, with the same
0.05 m/s hysteresis around ``switch_speed_mps``), ``safety_use`` (a degraded depth cell:
no depth control, actuators 0). Rates from successive words (depth rate w over the depth
words' time apart, pitch rate q over the pitch words'), low-passed with ``rate_tau_s``.

At speed u (>= the switch): an outer loop commands the pitch
theta_c = clip(k_z e + k_i integral(e), +/- pitch_limit_deg) (rad, k_z rad/m, k_i
rad/(m s)) with e = z - z_c (too shallow, e < 0: bow down, theta_c < 0), integral action
because a buoyant hull needs a standing bow-down trim, frozen while the command is clipped
(anti-windup); the inner loop is the sliding-mode law on the pitch design model
I_y q' + d_q q + k_BG theta = b_p u^2 delta (delta: bow and stern planes together,
positive = bow up; the restoring term k_BG theta = W z_G theta is fed forward), saturated
at the planes' travel. Below the switch: the sliding-mode law on the heave design model
m w' + d_w w = Z + Z_0 (Z_0 = the net buoyancy, positive = buoyant, fed forward), the
force shared by the two vertical thrusters (positive = down), V = sign(F) ref_v
sqrt(|F| / force_ref) each, saturated at the voltage limit.

Design data (``design``; vehicle data from the HIL side, the firmware never imports
plant/): heave_mass_kg, heave_damping_n_s_m, net_buoyancy_n, pitch_inertia_kg_m2,
pitch_damping_n_m_s, restoring_n_m_rad, plane_n_m_rad_per_mps2, plane_limit_rad;
``thrusters``: force_ref_n, ref_v, limit_v. Bus: ``plane_cmd_rad`` (safe 0),
``vthruster_cmd_v`` [bow, stern] V, ``depth_error_m``, ``pitch_cmd_deg``,
``depth_on_planes``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from firmware_sim.bus import Sample
from firmware_sim.control.heading import SlidingGains, sliding_law
from firmware_sim.task import Task, Tick

DEPTH_USE_INDEX = 3
"""Index of the depth cell in ``safety_use`` [dvl, adv, compass, depth]."""
DESIGN_KEYS = ("heave_mass_kg", "heave_damping_n_s_m", "net_buoyancy_n", "pitch_inertia_kg_m2",
               "pitch_damping_n_m_s", "restoring_n_m_rad", "plane_n_m_rad_per_mps2",
               "plane_limit_rad")


class _Rate:
    """d(value)/dt from successive stamped words, low-passed (time constant tau s)."""

    def __init__(self, tau_s: float) -> None:
        self.tau, self.last, self.rate = tau_s, None, 0.0

    def update(self, stamp: float, value: float) -> None:
        if self.last is not None and stamp > self.last[0]:
            dt = stamp - self.last[0]
            self.rate += dt / (self.tau + dt) * ((value - self.last[1]) / dt - self.rate)
        if self.last is None or stamp > self.last[0]:
            self.last = (stamp, value)


class DepthTask(Task):
    """Depth on planes at speed, vertical thrusters below (module docstring)."""

    consumes = ("depth_m", "compass_pitch_deg", "depth_cmd_m", "dvl_vel_body", "safety_use")
    produces = ("plane_cmd_rad", "vthruster_cmd_v", "depth_error_m", "pitch_cmd_deg",
                "depth_on_planes")
    HYSTERESIS_MPS = 0.05

    def __init__(self, design: Mapping[str, float], thrusters: Mapping[str, float] | None = None,
                 heave: Mapping[str, float] | None = None,
                 pitch: Mapping[str, float] | None = None, k_z: float = 0.15,
                 k_i: float = 0.01, pitch_limit_deg: float = 20.0,
                 switch_speed_mps: float = 0.3, rate_tau_s: float = 0.5) -> None:
        missing = [k for k in DESIGN_KEYS if k not in design]
        if missing:
            raise ValueError(f"design: missing {missing}")
        d = {k: float(design[k]) for k in DESIGN_KEYS}
        th = {"force_ref_n": 22.25, "ref_v": 24.0, "limit_v": 24.0, **dict(thrusters or {})}
        self.th = {k: float(v) for k, v in th.items()}
        f_max = 2 * self.th["force_ref_n"] * (self.th["limit_v"] / self.th["ref_v"]) ** 2
        hv = {"lam": 0.3, "eta": 0.05, "phi": 0.1, **dict(heave or {})}
        pt = {"lam": 0.5, "eta": 0.1, "phi": 0.1, **dict(pitch or {})}
        self.heave = SlidingGains(hv["lam"], hv["eta"], hv["phi"], d["heave_mass_kg"],
                                  d["heave_damping_n_s_m"], f_max)
        self.pitch = SlidingGains(pt["lam"], pt["eta"], pt["phi"], d["pitch_inertia_kg_m2"],
                                  d["pitch_damping_n_m_s"], d["plane_limit_rad"])
        self.d = d
        for name, v in (("k_z", k_z), ("k_i", k_i), ("pitch_limit_deg", pitch_limit_deg),
                        ("switch_speed_mps", switch_speed_mps), ("rate_tau_s", rate_tau_s)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be finite and >= 0, got {v!r}")
        self.k_z, self.k_i = float(k_z), float(k_i)
        self.theta_max = math.radians(pitch_limit_deg)
        self.switch = float(switch_speed_mps)
        self.w, self.q = _Rate(rate_tau_s), _Rate(rate_tau_s)
        self.z: float | None = None
        self.theta = 0.0
        self.speed = 0.0
        self.integral = 0.0
        self.on_planes = False

    def _idle(self, e: float = math.nan) -> dict[str, Any]:
        return {"plane_cmd_rad": 0.0, "vthruster_cmd_v": [0.0, 0.0], "depth_error_m": e,
                "pitch_cmd_deg": math.nan, "depth_on_planes": self.on_planes}

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        z, pitch, cmd = inputs["depth_m"], inputs["compass_pitch_deg"], inputs["depth_cmd_m"]
        use, dv = inputs["safety_use"], inputs["dvl_vel_body"]
        if z.valid and math.isfinite(z.value):
            self.z = float(z.value)
            self.w.update(float(z.stamp), self.z)
        if pitch.valid and math.isfinite(pitch.value):
            self.theta = math.radians(float(pitch.value))
            self.q.update(float(pitch.stamp), self.theta)
        if dv.valid and dv.tick == tick.number and math.isfinite(float(dv.value[0])):
            self.speed = float(dv.value[0])
        usable = not (use.valid and not bool(use.value[DEPTH_USE_INDEX]))
        if self.z is None or not cmd.valid or not math.isfinite(cmd.value) or not usable:
            return self._idle()
        e = self.z - float(cmd.value)
        h = self.HYSTERESIS_MPS
        self.on_planes = self.speed >= (self.switch - h if self.on_planes else self.switch + h)
        if self.on_planes:
            u = max(self.speed, self.switch - h)
            raw = self.k_z * e + self.k_i * (self.integral + tick.period * e)
            theta_c = max(-self.theta_max, min(self.theta_max, raw))
            if raw == theta_c:  # anti-windup: integrate only while the command is free
                self.integral += tick.period * e
            b = self.d["plane_n_m_rad_per_mps2"] * u * u
            g = self.pitch
            delta, _, _ = sliding_law(self.theta - theta_c, self.q.rate, g, b)
            ff = self.d["restoring_n_m_rad"] * math.sin(self.theta) / b
            delta = max(-g.limit, min(g.limit, delta + ff))
            return {"plane_cmd_rad": delta, "vthruster_cmd_v": [0.0, 0.0],
                    "depth_error_m": e, "pitch_cmd_deg": math.degrees(theta_c),
                    "depth_on_planes": True}
        force, _, _ = sliding_law(e, self.w.rate, self.heave, 1.0)
        force = max(-self.heave.limit, min(self.heave.limit, force + self.d["net_buoyancy_n"]))
        f = force / 2.0
        v = math.copysign(self.th["ref_v"] * math.sqrt(abs(f) / self.th["force_ref_n"]), f)
        v = max(-self.th["limit_v"], min(self.th["limit_v"], v))
        return {"plane_cmd_rad": 0.0, "vthruster_cmd_v": [v, v], "depth_error_m": e,
                "pitch_cmd_deg": math.nan, "depth_on_planes": False}
