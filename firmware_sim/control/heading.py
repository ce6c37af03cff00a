"""Heading autopilot: PD on the heading error wrapped to (-180, 180] deg, rudder saturation,
directional-gyro offset correction.

Lessons of the sea trials (phoenix-facts sec. 8): a heading command must always turn the
shortest way (a vehicle timed out "turning the long way"), and a sign error in the
directional-gyro offset doubled the heading error. Hence:

* :func:`wrap_deg` maps every angle difference into (-180, 180]; :func:`heading_error_deg`
  = wrap(command - heading), so a 350 -> 10 deg command is +20 deg (to starboard), never
  -340;
* :func:`corrected_heading_deg`: the gyro reads ``true + offset``; the correction SUBTRACTS
  the calibrated offset (``sign=-1``, the only right one; ``sign=+1`` is the sea-trial bug,
  kept as a parameter so the drill can reproduce it);
* :func:`step`: rudder = kp * e - kd * r (a positive error, command to starboard, gives
  positive rudder, bow to starboard), saturated at +/- the rudder limit, the saturation
  reported.

Units: angles in deg at the interface (the compass/gyro words), rudder in rad, rates in
deg/s. Gains come from the first-order Nomoto design model T r' + r = K delta
(:func:`pd_gains`); the firmware never imports plant/.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

CONTROL_PERIOD_S = 0.125
"""The 8 Hz loop of the Phoenix firmware (phoenix-facts sec. 2)."""


def wrap_deg(angle_deg: ArrayLike) -> np.ndarray:
    """Angle (deg) mapped into (-180, 180]."""
    a = np.asarray(angle_deg, float)
    w = np.mod(a, 360.0)
    return np.where(w > 180.0, w - 360.0, w)


def heading_error_deg(command_deg: ArrayLike, heading_deg: ArrayLike) -> np.ndarray:
    """Signed shortest turn from ``heading_deg`` to ``command_deg`` (deg, (-180, 180]);
    positive = turn to starboard (heading increasing)."""
    return wrap_deg(np.asarray(command_deg, float) - np.asarray(heading_deg, float))


def corrected_heading_deg(measured_deg: ArrayLike, offset_deg: float, sign: int = -1
                          ) -> np.ndarray:
    """Gyro heading with its calibrated offset applied, in [0, 360) deg.

    The directional gyro reads ``true + offset_deg``; ``sign=-1`` subtracts it (correct).
    ``sign=+1`` adds it - the sea-trial sign error, which doubles the heading error."""
    if sign not in (-1, 1):
        raise ValueError(f"sign must be -1 (subtract the offset) or +1, got {sign!r}")
    return np.mod(np.asarray(measured_deg, float) + sign * float(offset_deg), 360.0)


@dataclass(frozen=True)
class HeadingGains:
    """kp: rudder rad per rad of heading error; kd: rudder rad per rad/s of yaw rate;
    rudder_limit_rad: saturation (Phoenix rudders: 0.4 rad)."""

    kp: float
    kd: float
    rudder_limit_rad: float = 0.4

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "rudder_limit_rad"):
            v = getattr(self, name)
            if not math.isfinite(v) or v < 0 or (name != "kd" and v == 0):
                raise ValueError(f"HeadingGains.{name} must be finite and positive, got {v!r}")


def pd_gains(k_per_s: float, t_s: float, wn_rad_s: float, zeta: float,
             rudder_limit_rad: float = 0.4) -> HeadingGains:
    """PD gains placing the closed loop of the Nomoto model T r' + r = K delta,
    delta = kp e - kd r, at T psi'' + (1 + K kd) psi' + K kp psi = K kp psi_c, i.e.
    natural frequency ``wn_rad_s`` and damping ``zeta``: kp = T wn^2 / K,
    kd = (2 zeta wn T - 1) / K. ValueError if that needs a negative kd."""
    for name, v in (("k_per_s", k_per_s), ("t_s", t_s), ("wn_rad_s", wn_rad_s),
                    ("zeta", zeta)):
        if not math.isfinite(v) or v <= 0:
            raise ValueError(f"pd_gains: {name} must be finite and positive, got {v!r}")
    kd = (2.0 * zeta * wn_rad_s * t_s - 1.0) / k_per_s
    if kd < 0:
        raise ValueError(f"pd_gains: wn_rad_s={wn_rad_s!r}, zeta={zeta!r} need kd < 0 with "
                         f"T={t_s!r} s (the open loop is already faster); raise wn or zeta")
    return HeadingGains(t_s * wn_rad_s ** 2 / k_per_s, kd, rudder_limit_rad)


@dataclass(frozen=True)
class RudderCommand:
    """One autopilot output: rudder (rad, within the limit), the heading error used (deg)
    and whether the law was saturated."""

    rudder_rad: float
    error_deg: float
    saturated: bool


def step(command_deg: float, heading_deg: float, rate_deg_s: float, gains: HeadingGains
         ) -> RudderCommand:
    """The rudder for one tick: PD on the wrapped heading error and the measured yaw rate
    (deg/s, positive to starboard), saturated at +/- ``gains.rudder_limit_rad``."""
    for name, v in (("command_deg", command_deg), ("heading_deg", heading_deg),
                    ("rate_deg_s", rate_deg_s)):
        if not math.isfinite(v):
            raise ValueError(f"heading autopilot: {name} must be finite, got {v!r}")
    e = float(heading_error_deg(command_deg, heading_deg))
    raw = gains.kp * math.radians(e) - gains.kd * math.radians(rate_deg_s)
    lim = gains.rudder_limit_rad
    return RudderCommand(min(lim, max(-lim, raw)), e, abs(raw) > lim)
