"""Linear-wave relations the firmware's seaway estimator needs: dispersion and depth transfer.

Written for the firmware (it never imports plant/); g = 9.81 m/s^2. Units: omega [rad/s],
k [rad/m], depths [m] (``depth`` = sensor depth below still water, positive down,
``water_depth`` = h).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

G = 9.81


def wavenumber(omega: ArrayLike, water_depth: float) -> NDArray[np.float64]:
    """k solving omega^2 = g k tanh(k h), any omega > 0, h > 0 (``np.inf``: deep water).

    Explicit start of Guo (2002), kh = x^2 (1 - exp(-x^2.4908))^(-1/2.4908) with
    x = omega sqrt(h/g) (0.75 % error), then Newton on f(k) = g k tanh(kh) - omega^2 to a
    relative step below 1e-13 (tanh and sech^2 guarded for kh > 350).
    """
    w = np.asarray(omega, dtype=float)
    if np.any(~np.isfinite(w)) or np.any(w <= 0):
        raise ValueError("omega: must be finite and > 0")
    h = float(water_depth)
    if not h > 0:
        raise ValueError(f"water_depth: must be > 0, got {water_depth!r}")
    if np.isinf(h):
        return w**2 / G
    x = w * np.sqrt(h / G)
    k = x**2 * (-np.expm1(-(x**2.4908))) ** (-1.0 / 2.4908) / h
    for _ in range(40):
        kh = np.minimum(k * h, 350.0)
        t = np.tanh(kh)
        f = G * k * t - w**2
        df = G * t + G * kh / np.cosh(kh) ** 2
        step = f / df
        k = k - step
        if np.all(np.abs(step) <= 1e-13 * k):
            break
    return k


def group_speed(omega: ArrayLike, water_depth: float) -> NDArray[np.float64]:
    """Group speed c_g = d omega / dk [m/s] (finite depth)."""
    w = np.asarray(omega, dtype=float)
    k = wavenumber(w, water_depth)
    kh = np.minimum(k * water_depth, 350.0)
    n = 0.5 * (1.0 + 2.0 * kh / np.sinh(2.0 * kh)) if np.isfinite(water_depth) else 0.5
    return n * w / k


def velocity_gain2(omega: ArrayLike, water_depth: float, depth: float) -> NDArray[np.float64]:
    """|u_h|^2 + |w|^2 per unit elevation variance: omega^2 (Fc^2 + Fs^2) [1/s^2].

    Fc = cosh(k(h-d))/sinh(kh), Fs = sinh(k(h-d))/sinh(kh), so Fc^2 + Fs^2 =
    cosh(2k(h-d))/sinh^2(kh) = 2 (e^{-2kd} + e^{-2k(2h-d)}) / (1 - e^{-2kh})^2 (no overflow).
    The speed variance of the three velocity components is this times the elevation variance.
    """
    w = np.asarray(omega, dtype=float)
    k = wavenumber(w, water_depth)
    d, h = float(depth), float(water_depth)
    if not 0.0 <= d <= h:
        raise ValueError(f"depth: {depth!r} m must lie in [0, water_depth = {h!r} m]")
    num = np.exp(-2.0 * k * d) + (np.exp(-2.0 * k * (2.0 * h - d)) if np.isfinite(h) else 0.0)
    den = (-np.expm1(-2.0 * k * h)) ** 2 if np.isfinite(h) else 1.0
    return w**2 * 2.0 * num / den


def depth_attenuation(omega: ArrayLike, water_depth: float, depth: float) -> NDArray[np.float64]:
    """Amplitude of the velocity gain at ``depth`` relative to the surface's (0..1]."""
    return np.sqrt(velocity_gain2(omega, water_depth, depth)
                   / velocity_gain2(omega, water_depth, 0.0))
