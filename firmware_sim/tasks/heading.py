"""Heading hold at hover on the mission computer: the commanded heading schedule and the
heading autopilot (phoenix-facts sec. 8: always the shortest turn; the gyro-offset sign).

:class:`HeadingMissionTask` writes ``heading_cmd_deg`` from a time schedule
``[(t_s, heading_deg), ...]`` (the mission's "time-based runs at a commanded heading"): the
heading of the last entry whose time has come (before the first: the first).

:class:`HeadingTask` (after the compass task, before the execution side's motor task, which
sends its thruster volts on CAN) each tick:

1. takes the newest TCM2 word ``compass_heading_deg`` and applies the calibrated
   directional-gyro offset, :func:`firmware_sim.control.heading.corrected_heading_deg`
   (``offset_deg``, ``offset_sign``: -1 subtracts it, the right sign; +1 is the sea-trial
   bug, kept selectable for the drill);
2. estimates the yaw rate from successive corrected headings (no rate gyro on the
   Phoenix's bus): the wrapped difference over the words' time apart
   (:func:`~firmware_sim.control.heading.heading_rate_deg_s`), low-passed with time
   constant ``rate_tau_s`` (the TCM2's 0.1 deg words differenced at 8 Hz are 0.8 deg/s
   steps);
3. PD on the WRAPPED error (command - heading in (-180, 180]) -> yaw moment N m
   (:func:`~firmware_sim.control.heading.moment_step`, gains from the design model
   I r' + d r = N at natural frequency ``wn_rad_s`` and damping ``zeta``), saturated at
   what the thrusters give;
4. allocates it to the lateral tunnel thrusters (:func:`thruster_volts`): ``thruster_cmd_v``
   [bow, stern] V, positive = thrust to starboard.

Missions (``law="smc"``, wired by ``phoenix_config(mission=...)``): step 3 is the
sliding-mode law after Healey & Lienard 1993
(:func:`~firmware_sim.control.heading.sliding_step`, gains ``smc`` = {lam, eta, phi}) on
the same design model, and the actuator follows the speed over the ground (the DVL's
forward velocity, held between pings): at or above ``switch_speed_mps`` the bow and stern
RUDDERS (``rudder_cmd_rad``, both deflected together, positive = bow to starboard; the law's
b = ``rudder["moment_n_m_rad_per_mps2"]`` u^2 and damping d + ``rudder["damping_ur"]`` u, at
most ``rudder["limit_rad"]``) with the tunnel thrusters at 0 V; below it the tunnel
thrusters as above with the rudders at 0. A hysteresis of 0.05 m/s keeps it from
chattering at the switch speed. ``shortest_turn`` False is the sea-trial bug (the error
unwrapped relative to ``reference_deg``, firmware_sim.control.heading.unwrapped_error_deg),
for the drill that reproduces Table D.1's timeout.

No compass word yet, or the safety monitor degraded the compass (``safety_use[compass]``
False): zero moment (the vehicle drifts rather than steer on a bad heading). The design
constants (``design``: inertia_kg_m2, damping_n_m_s; ``thrusters``: arms_m, force_ref_n,
ref_v, limit_v) are vehicle data handed in by the configuration; the firmware never
imports plant/.

Bus (units): ``heading_cmd_deg`` deg; ``heading_deg_corrected`` deg [0, 360);
``heading_error_deg`` deg (wrapped); ``heading_rate_deg_s`` deg/s; ``yaw_moment_cmd_nm``
N m; ``thruster_cmd_v`` [bow, stern] V; ``heading_saturated``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from firmware_sim.bus import Sample
from firmware_sim.control import heading as ap
from firmware_sim.task import Task, Tick

COMPASS_USE_INDEX = 2
"""Index of the compass in ``safety_use`` [dvl, adv, compass, depth]."""


def _schedule(schedule: Sequence[Sequence[float]]) -> tuple[tuple[float, float], ...]:
    out = []
    for i, row in enumerate(schedule):
        if len(row) != 2 or not all(math.isfinite(float(v)) for v in row):
            raise ValueError(f"schedule[{i}]: need (t_s, heading_deg), finite, got {row!r}")
        out.append((float(row[0]), float(row[1])))
    if not out:
        raise ValueError("schedule: need at least one (t_s, heading_deg)")
    if any(b[0] <= a[0] for a, b in zip(out, out[1:], strict=False)):
        raise ValueError(f"schedule: times must increase, got {[r[0] for r in out]}")
    return tuple(out)


def commanded_heading_deg(schedule: Sequence[tuple[float, float]], t_s: float) -> float:
    """The schedule's heading (deg, as given) at time ``t_s``."""
    h = schedule[0][1]
    for t_i, h_i in schedule:
        if t_s + 1e-9 >= t_i:
            h = h_i
    return h


class HeadingMissionTask(Task):
    """``heading_cmd_deg`` from the time schedule (module docstring)."""

    produces = ("heading_cmd_deg",)

    def __init__(self, schedule: Sequence[Sequence[float]]) -> None:
        self.schedule = _schedule(schedule)

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        return {"heading_cmd_deg": commanded_heading_deg(self.schedule, tick.time)}


class HeadingTask(Task):
    """Compass -> offset correction -> rate estimate -> PD moment -> thruster volts."""

    consumes = ("compass_heading_deg", "heading_cmd_deg", "safety_use")
    produces = ("heading_deg_corrected", "heading_error_deg", "heading_rate_deg_s",
                "yaw_moment_cmd_nm", "thruster_cmd_v", "heading_saturated")

    MISSION_CONSUMES = ("dvl_vel_body",)
    """What a task with ``law="smc"`` reads besides :attr:`consumes` (the speed)."""
    MISSION_PRODUCES = ("rudder_cmd_rad", "heading_on_rudders")
    """What a task with ``law="smc"`` writes besides :attr:`produces`."""
    HYSTERESIS_MPS = 0.05

    def __init__(self, design: Mapping[str, float], thrusters: Mapping[str, Any] | None = None,
                 wn_rad_s: float = 0.5, zeta: float = 0.9, offset_deg: float = 0.0,
                 offset_sign: int = -1, rate_tau_s: float = 0.5, law: str = "pd",
                 smc: Mapping[str, float] | None = None,
                 rudder: Mapping[str, float] | None = None, switch_speed_mps: float = 0.3,
                 shortest_turn: bool = True, reference_deg: float = 0.0) -> None:
        if offset_sign not in (-1, 1):
            raise ValueError(f"offset_sign: -1 (subtract the offset) or +1, got {offset_sign!r}")
        if not math.isfinite(offset_deg):
            raise ValueError(f"offset_deg: must be finite, got {offset_deg!r}")
        if not (math.isfinite(rate_tau_s) and rate_tau_s >= 0):
            raise ValueError(f"rate_tau_s: must be finite and >= 0 (s), got {rate_tau_s!r}")
        th = dict(thrusters or {})
        if "arms_m" in th:
            th["arms_m"] = tuple(th["arms_m"])
        self.thrusters = ap.TunnelThrusters(**th)
        self.gains = ap.moment_pd_gains(float(design["inertia_kg_m2"]),
                                        float(design["damping_n_m_s"]), wn_rad_s, zeta,
                                        self.thrusters.max_moment_nm())
        self.offset_deg, self.offset_sign = float(offset_deg), int(offset_sign)
        self.rate_tau_s = float(rate_tau_s)
        self.last: tuple[float, float] | None = None  # (stamp s, corrected heading deg)
        self.rate = 0.0
        if law not in ("pd", "smc"):
            raise ValueError(f"law: 'pd' or 'smc', got {law!r}")
        self.law, self.shortest, self.ref = law, bool(shortest_turn), float(reference_deg)
        self.on_rudders = False
        if law == "smc":
            g = dict(smc or {"lam": 0.3, "eta": 0.05, "phi": 0.1})
            inertia, damping = float(design["inertia_kg_m2"]), float(design["damping_n_m_s"])
            self.hover = ap.SlidingGains(g["lam"], g["eta"], g["phi"], inertia, damping,
                                         self.thrusters.max_moment_nm())
            rd = dict(rudder or {})
            for key in ("moment_n_m_rad_per_mps2", "limit_rad"):
                if key not in rd:
                    raise ValueError(f"rudder: {key!r} is required with law='smc'")
            self.rudder = {"b0": float(rd["moment_n_m_rad_per_mps2"]),
                           "limit": float(rd["limit_rad"]),
                           "d_ur": float(rd.get("damping_ur", 0.0))}
            self.smc = g
            if not (math.isfinite(switch_speed_mps) and switch_speed_mps > 0):
                raise ValueError(f"switch_speed_mps: must be > 0, got {switch_speed_mps!r}")
            self.switch = float(switch_speed_mps)
            self.speed = 0.0

    def _update_rate(self, stamp: float, heading: float) -> None:
        if self.last is not None and stamp > self.last[0]:
            dt = stamp - self.last[0]
            raw = ap.heading_rate_deg_s(self.last[1], heading, dt)
            self.rate += dt / (self.rate_tau_s + dt) * (raw - self.rate)
        self.last = (stamp, heading)

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        hd, cmd, use = (inputs[k] for k in ("compass_heading_deg", "heading_cmd_deg",
                                            "safety_use"))
        usable = not (use.valid and not bool(use.value[COMPASS_USE_INDEX]))
        if hd.valid and math.isfinite(hd.value) and (self.last is None
                                                     or hd.stamp > self.last[0]):
            h = float(ap.corrected_heading_deg(hd.value, self.offset_deg, self.offset_sign))
            self._update_rate(float(hd.stamp), h)
        if self.last is None or not cmd.valid or not usable:
            nan = math.nan
            return {"heading_deg_corrected": nan if self.last is None else self.last[1],
                    "heading_error_deg": nan, "heading_rate_deg_s": self.rate,
                    "yaw_moment_cmd_nm": 0.0, "thruster_cmd_v": [0.0, 0.0],
                    "heading_saturated": False,
                    **({"rudder_cmd_rad": 0.0, "heading_on_rudders": self.on_rudders}
                       if self.law == "smc" else {})}
        if self.law == "smc":
            return self._sliding(tick, float(cmd.value), inputs)
        out = ap.moment_step(float(cmd.value), self.last[1], self.rate, self.gains)
        volts, sat = ap.thruster_volts(out.moment_nm, self.thrusters)
        return {"heading_deg_corrected": self.last[1], "heading_error_deg": out.error_deg,
                "heading_rate_deg_s": self.rate, "yaw_moment_cmd_nm": out.moment_nm,
                "thruster_cmd_v": list(volts), "heading_saturated": out.saturated or sat}

    def _sliding(self, tick: Tick, command: float, inputs: Mapping[str, Sample]
                 ) -> dict[str, Any]:
        """The mission law: rudders at speed, tunnel thrusters below (module docstring)."""
        dv = inputs["dvl_vel_body"]
        if dv.valid and dv.tick == tick.number and math.isfinite(float(dv.value[0])):
            self.speed = float(dv.value[0])
        h = self.HYSTERESIS_MPS
        self.on_rudders = self.speed >= (self.switch - h if self.on_rudders else self.switch + h)
        heading = self.last[1]
        if self.on_rudders:
            u = max(self.speed, self.switch - h)
            rd = self.rudder
            gains = ap.SlidingGains(self.smc["lam"], self.smc["eta"], self.smc["phi"],
                                    self.hover.inertia,
                                    self.hover.damping + rd["d_ur"] * u, rd["limit"])
            out = ap.sliding_step(command, heading, self.rate, gains, rd["b0"] * u * u,
                                  self.shortest, self.ref)
            rudder, volts, moment, sat = out.output, (0.0, 0.0), rd["b0"] * u * u * \
                out.output, out.saturated
        else:
            out = ap.sliding_step(command, heading, self.rate, self.hover, 1.0,
                                  self.shortest, self.ref)
            volts, tsat = ap.thruster_volts(out.output, self.thrusters)
            rudder, moment, sat = 0.0, out.output, out.saturated or tsat
        return {"heading_deg_corrected": heading, "heading_error_deg": out.error_deg,
                "heading_rate_deg_s": self.rate, "yaw_moment_cmd_nm": moment,
                "thruster_cmd_v": list(volts), "heading_saturated": sat,
                "rudder_cmd_rad": rudder, "heading_on_rudders": self.on_rudders}
