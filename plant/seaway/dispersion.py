"""Linear (Airy) dispersion relation for finite depth, omega^2 = g k tanh(k h), and friends.

Units: omega [rad/s], period [s], depth (water depth h) [m], k [rad/m], lengths [m],
speeds [m/s]. ``g`` = 9.81 m/s^2 throughout the project. Every function broadcasts over
numpy arrays. ``depth = np.inf`` is accepted where noted (deep water, k = omega^2/g).

Regimes (dissertation ch. II.E, Table 2.2): shallow for h/L < 1/20 (kh < pi/10), deep for
h/L > 1/2 (kh > pi), intermediate in between.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from plant.checks import positive, scalar

G = 9.81
"""Gravitational acceleration [m/s^2] used by the whole seaway package."""

SHALLOW_H_OVER_L = 1.0 / 20.0
"""Shallow-water limit h/L (kh = pi/10)."""
DEEP_H_OVER_L = 1.0 / 2.0
"""Deep-water limit h/L (kh = pi)."""

_NEWTON_TOL = 1e-15
_NEWTON_MAX_ITER = 30

Wavelength = Literal["shallow", "finite"]


def _sech2(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """sech^2(x) for x >= 0 without cosh overflow (4 e^-2x / (1 + e^-2x)^2)."""
    e = np.exp(-2.0 * x)
    return 4.0 * e / (1.0 + e) ** 2


def wavenumber(omega: ArrayLike, depth: ArrayLike) -> float | NDArray[np.float64]:
    """Wavenumber k [rad/m] solving omega^2 = g k tanh(k h).

    Newton iteration on F(kh) = kh tanh(kh) - omega^2 h / g from the explicit Fenton & McKee
    (1990) start kh0 = y coth(y^(3/4))^(2/3), y = omega^2 h/g (max 1.6 % error), iterated to
    a relative step below 1e-15 (typically 3 steps). sech^2 is evaluated in exponential form
    so kh in the hundreds (deep water) cannot overflow; ``depth = inf`` gives omega^2/g.

    Raises ValueError (naming the argument) for omega <= 0, depth <= 0 or NaN.
    """
    w = positive("omega", omega)
    h = positive("depth", depth, allow_inf=True)
    w, h = np.broadcast_arrays(w, h)
    k_deep = w**2 / G
    deep = np.isinf(h)
    h_fin = np.where(deep, 1.0, h)
    y = k_deep * h_fin
    kh = y / np.tanh(y**0.75) ** (2.0 / 3.0)
    for _ in range(_NEWTON_MAX_ITER):
        t = np.tanh(kh)
        f = kh * t - y
        fp = t + kh * _sech2(kh)
        step = f / fp
        kh = kh - step
        if np.all(np.abs(step) <= _NEWTON_TOL * kh):
            break
    else:  # pragma: no cover - Newton from Fenton-McKee converges in a few steps
        raise RuntimeError("wavenumber: Newton iteration did not converge")
    k = np.where(deep, k_deep, kh / h_fin)
    return scalar(k)


def dispersion_residual(omega: ArrayLike, k: ArrayLike, depth: ArrayLike) -> NDArray[np.float64]:
    """Relative residual (g k tanh(kh) - omega^2) / omega^2 of a (omega, k, h) triple."""
    w = np.asarray(omega, dtype=float)
    k = np.asarray(k, dtype=float)
    h = np.asarray(depth, dtype=float)
    return (G * k * np.tanh(k * h) - w**2) / w**2


def wavelength(period: ArrayLike, depth: ArrayLike) -> float | NDArray[np.float64]:
    """Finite-depth wavelength L = 2 pi / k [m] of a wave of ``period`` [s] in ``depth`` [m]."""
    T = positive("period", period)
    return scalar(np.asarray(2.0 * np.pi / wavenumber(2.0 * np.pi / T, depth)))


def deep_water_wavelength(period: ArrayLike) -> float | NDArray[np.float64]:
    """Deep-water wavelength L0 = g T^2 / (2 pi) [m] (156 m for T = 10 s)."""
    T = positive("period", period)
    return scalar(G * T**2 / (2.0 * np.pi))


def shallow_water_wavelength(period: ArrayLike, depth: ArrayLike) -> float | NDArray[np.float64]:
    """Shallow-water (non-dispersive) wavelength sqrt(g h) T [m] (76.7 m for 10 s in 6 m)."""
    T = positive("period", period)
    h = positive("depth", depth)
    return scalar(np.sqrt(G * h) * T)


def phase_speed(omega: ArrayLike, depth: ArrayLike) -> float | NDArray[np.float64]:
    """Phase speed c = omega / k [m/s]."""
    w = positive("omega", omega)
    return scalar(np.asarray(w / wavenumber(w, depth)))


def group_speed(omega: ArrayLike, depth: ArrayLike) -> float | NDArray[np.float64]:
    """Group speed cg = c (1 + 2kh / sinh 2kh) / 2 [m/s] (c/2 deep, sqrt(g h) shallow)."""
    w = positive("omega", omega)
    h = positive("depth", depth, allow_inf=True)
    k = np.asarray(wavenumber(w, h))
    x = np.minimum(2.0 * k * h, 700.0)  # 2kh; inf (deep) capped where 2kh/sinh(2kh) ~ 0
    ratio = np.where(x < 40.0, x / np.sinh(np.where(x < 40.0, x, 1.0)), 2.0 * x * np.exp(-x))
    return scalar(np.asarray(0.5 * (w / k) * (1.0 + ratio)))


def depth_regime(period: ArrayLike, depth: ArrayLike, wavelength_model: Wavelength = "finite"):
    """'shallow' (h/L < 1/20), 'deep' (h/L > 1/2) or 'intermediate'.

    ``wavelength_model`` picks L: "finite" (default, the true finite-depth wavelength) or
    "shallow" (sqrt(g h) T, the convention behind the dissertation's 2.45 m / 15.6 s limits).
    Returns a str for scalar input, an array of str otherwise.
    """
    L = _wavelength_by_model(period, depth, wavelength_model)
    ratio = np.asarray(positive("depth", depth)) / np.asarray(L)
    out = np.where(
        ratio < SHALLOW_H_OVER_L,
        "shallow",
        np.where(ratio > DEEP_H_OVER_L, "deep", "intermediate"),
    )
    return str(out) if out.ndim == 0 else out


def _wavelength_by_model(period: ArrayLike, depth: ArrayLike, model: str):
    if model == "finite":
        return wavelength(period, depth)
    if model == "shallow":
        return shallow_water_wavelength(period, depth)
    raise ValueError(f"wavelength_model: {model!r} is not one of 'finite', 'shallow'")


def shallow_limit_depth(
    period: ArrayLike, wavelength_model: Wavelength = "shallow"
) -> float | NDArray[np.float64]:
    """Largest depth [m] at which a wave of ``period`` counts as shallow-water (kh = pi/10).

    Default "shallow": h/L = 1/20 with L = sqrt(g h) T, i.e. h = g T^2 / 400 - the
    dissertation's number (2.45 m for T = 10 s, ch. II.E). "finite": kh = pi/10 with the
    finite-depth dispersion relation, h = (pi/10) tanh(pi/10) g T^2 / (4 pi^2) (2.37 m).
    """
    T = positive("period", period)
    if wavelength_model == "shallow":
        return scalar(G * T**2 * SHALLOW_H_OVER_L**2)
    if wavelength_model == "finite":
        kh = 2.0 * np.pi * SHALLOW_H_OVER_L
        k = (2.0 * np.pi / T) ** 2 / (G * np.tanh(kh))
        return scalar(kh / k)
    raise ValueError(f"wavelength_model: {wavelength_model!r} is not one of 'finite', 'shallow'")


def shallow_limit_period(
    depth: ArrayLike, wavelength_model: Wavelength = "shallow"
) -> float | NDArray[np.float64]:
    """Shortest period [s] that counts as shallow-water in ``depth`` [m] (kh = pi/10).

    Default "shallow": T = 20 h / sqrt(g h) (15.6 s at h = 6 m, the dissertation's number);
    "finite": omega^2 = g k tanh(pi/10) with k = pi/(10 h) (15.9 s at 6 m).
    """
    h = positive("depth", depth)
    if wavelength_model == "shallow":
        return scalar(h / SHALLOW_H_OVER_L / np.sqrt(G * h))
    if wavelength_model == "finite":
        kh = 2.0 * np.pi * SHALLOW_H_OVER_L
        omega = np.sqrt(G * (kh / h) * np.tanh(kh))
        return scalar(2.0 * np.pi / omega)
    raise ValueError(f"wavelength_model: {wavelength_model!r} is not one of 'finite', 'shallow'")


def deep_limit_depth(period: ArrayLike) -> float | NDArray[np.float64]:
    """Smallest depth [m] at which a wave of ``period`` counts as deep-water (h = L0/2)."""
    return scalar(np.asarray(deep_water_wavelength(period)) * DEEP_H_OVER_L)
