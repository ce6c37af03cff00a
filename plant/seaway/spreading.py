"""Directional spreading: the Longuet-Higgins et al. (1963) cosine-2s distribution.

D(theta) = G(s) cos^(2s)((theta - theta0) / 2),  G(s) = 2^(2s-1) Gamma(s+1)^2 / (pi Gamma(2s+1)),
normalised over the full circle (-pi, pi] [1/rad]. D depends only on theta - theta0, so it
serves any angle convention as long as theta and theta0 share it; the seaway package passes
nautical "from" directions (clockwise from true north, where the waves come from). Angles
here are radians; the degree-valued helpers say so in their names.

Moments (wave-formulas.md section 7): m1 = s/(s+1), circular spread sigma1 = sqrt(2/(s+1))
[rad], so s = 2/sigma1^2 - 1.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import betainc, gammaln

from plant.checks import finite, nonnegative, positive, scalar


def _wrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angle wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def cos2s_norm(s: ArrayLike) -> float | NDArray[np.float64]:
    """G(s), the cos-2s normalisation over the full circle [1/rad] (log-gamma, any s >= 0)."""
    s_ = nonnegative("s", s)
    logg = (2 * s_ - 1) * np.log(2.0) + 2 * gammaln(s_ + 1) - np.log(np.pi) - gammaln(2 * s_ + 1)
    return scalar(np.exp(logg))


def cos2s(theta: ArrayLike, theta0: ArrayLike, s: ArrayLike) -> float | NDArray[np.float64]:
    """Cosine-2s spreading density D(theta) [1/rad] about mean direction ``theta0`` [rad].

    s >= 0 (s = 0 is isotropic, 1/(2 pi)); larger s is narrower. Integrates to 1 over any
    2 pi interval.
    """
    th = finite("theta", theta)
    th0 = finite("theta0", theta0)
    s_ = nonnegative("s", s)
    half = 0.5 * _wrap(th - th0)
    return scalar(np.asarray(cos2s_norm(s_)) * np.cos(half) ** (2 * s_))


def spread_from_s(s: ArrayLike) -> float | NDArray[np.float64]:
    """Circular (Kuik) directional spread sigma1 = sqrt(2 / (s + 1)) [rad]."""
    s_ = nonnegative("s", s)
    return scalar(np.sqrt(2.0 / (s_ + 1.0)))


def s_from_spread(sigma: ArrayLike) -> float | NDArray[np.float64]:
    """Spreading exponent s = 2 / sigma1^2 - 1 for a circular spread ``sigma`` [rad] < sqrt 2."""
    sig = positive("sigma", sigma)
    if np.any(sig > np.sqrt(2.0)):
        raise ValueError("sigma: circular spread must be <= sqrt(2) rad (81 deg)")
    return scalar(2.0 / sig**2 - 1.0)


def cos2s_cdf(theta: ArrayLike, theta0: ArrayLike, s: ArrayLike) -> float | NDArray[np.float64]:
    """Mass of D between theta0 - pi and theta (theta in [theta0 - pi, theta0 + pi]), exact.

    With t = sin^2(x/2), x = theta - theta0: the integral of cos^(2s)(x/2) is a regularised
    incomplete beta function, F = 1/2 + sign(x) I_t(1/2, s + 1/2) / 2 (scipy betainc).
    """
    th = finite("theta", theta)
    th0 = finite("theta0", theta0)
    s_ = nonnegative("s", s)
    x = th - th0
    if np.any(np.abs(x) > np.pi * (1 + 1e-12)):
        raise ValueError("theta: must lie within pi of theta0")
    return scalar(np.asarray(_cumulative(x, s_)))


def _cumulative(x: NDArray[np.float64], s: float | NDArray[np.float64]) -> NDArray[np.float64]:
    """Mass of D(. ; 0, s) from -pi to x for any real x (counting whole turns)."""
    turns = np.floor((x + np.pi) / (2.0 * np.pi))
    xr = x - 2.0 * np.pi * turns  # in [-pi, pi)
    half = 0.5 * np.sign(xr) * betainc(0.5, s + 0.5, np.sin(0.5 * xr) ** 2)
    return turns + 0.5 + half


def direction_bins(
    n_dir: int, mean_from_deg: float, s: float | None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Discretise cos-2s spreading into ``n_dir`` equal bins spanning the full circle.

    Returns (directions_from [rad, nautical "from", bin centres], weights); one bin is
    centred on the mean, each weight is the exact integral of D over its bin (incomplete
    beta function, :func:`cos2s_cdf`), so the weights sum to 1 to rounding - no
    renormalisation. ``n_dir = 1`` is a long-crested sea (``s`` must then be None).
    """
    if not isinstance(n_dir, int | np.integer) or n_dir < 1:
        raise ValueError(f"n_dir: need an integer >= 1 (got {n_dir!r})")
    mean = np.deg2rad(float(finite("direction_from_deg", mean_from_deg)))
    if n_dir == 1:
        if s is not None:
            raise ValueError("spreading_s: given for a long-crested sea; need n_dir >= 2")
        return np.array([np.mod(mean, 2 * np.pi)]), np.array([1.0])
    if s is None:
        raise ValueError(f"spreading_s: required for a short-crested sea (n_dir = {n_dir})")
    s_ = float(nonnegative("spreading_s", s))
    width = 2.0 * np.pi / n_dir
    # one bin centred on the mean, the rest symmetric about it (for even n_dir the bin
    # opposite the mean is shared by both sides): the discrete mean is exactly the mean
    offsets = (np.arange(n_dir) - n_dir // 2) * width
    lo, hi = offsets - 0.5 * width, offsets + 0.5 * width
    weights = _cumulative(hi, s_) - _cumulative(lo, s_)
    return np.mod(mean + offsets, 2 * np.pi), weights


def mean_direction_deg(directions_rad: ArrayLike, weights: ArrayLike) -> float:
    """Energy-weighted circular mean [deg in [0, 360)] of directions [rad] (same convention)."""
    th = finite("directions_rad", directions_rad)
    w = nonnegative("weights", weights)
    ang = np.arctan2(np.sum(w * np.sin(th)), np.sum(w * np.cos(th)))
    return float(np.mod(np.rad2deg(ang), 360.0))
