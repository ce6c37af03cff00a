"""Encounter frequency of a wave component seen from a moving vehicle.

omega_e = omega - k U cos(beta): ``beta`` is the angle between the wave's direction of
PROPAGATION ("toward" = from + 180) and the vehicle's course over ground; beta = 0 is a
following sea (omega_e < omega), beta = pi a head sea (omega_e > omega). omega_e may come
out negative (the vehicle overtakes the waves); it is returned signed, not folded.
Units: rad/s, rad/m, m/s, rad.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from plant.checks import finite, nonnegative, positive, scalar


def encounter_frequency(
    omega: ArrayLike, k: ArrayLike, speed: ArrayLike, relative_angle_rad: ArrayLike
) -> float | NDArray[np.float64]:
    """omega_e = omega - k U cos(beta) [rad/s] (broadcasts)."""
    w = positive("omega", omega)
    kk = positive("k", k)
    U = nonnegative("speed", speed)
    b = finite("relative_angle_rad", relative_angle_rad)
    return scalar(np.asarray(w - kk * U * np.cos(b)))


def relative_wave_angle(
    course_deg: ArrayLike, wave_from_deg: ArrayLike
) -> float | NDArray[np.float64]:
    """beta [rad, wrapped to (-pi, pi]] for a course and a wave "from" direction (deg true)."""
    c = finite("course_deg", course_deg)
    f = finite("wave_from_deg", wave_from_deg)
    b = np.deg2rad(f + 180.0 - c)
    return scalar(np.pi - np.mod(np.pi - b, 2.0 * np.pi))
