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

    def __init__(self, design: Mapping[str, float], thrusters: Mapping[str, Any] | None = None,
                 wn_rad_s: float = 0.5, zeta: float = 0.9, offset_deg: float = 0.0,
                 offset_sign: int = -1, rate_tau_s: float = 0.5) -> None:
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
                    "heading_saturated": False}
        out = ap.moment_step(float(cmd.value), self.last[1], self.rate, self.gains)
        volts, sat = ap.thruster_volts(out.moment_nm, self.thrusters)
        return {"heading_deg_corrected": self.last[1], "heading_error_deg": out.error_deg,
                "heading_rate_deg_s": self.rate, "yaw_moment_cmd_nm": out.moment_nm,
                "thruster_cmd_v": list(volts), "heading_saturated": out.saturated or sat}
