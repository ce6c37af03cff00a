"""Autoregressive (AR) models of the wave disturbance (dissertation III.C, IV, V.J.2).

An AR(p) model of a zero-mean series d (here the water velocity u_f minus its mean, m/s,
sampled at the firmware period T)::

    d[k] = a_1 d[k-1] + ... + a_p d[k-p] + e[k],     e white, variance sigma_e^2

Fitting: least squares on the lagged regression (numpy.linalg.lstsq), Yule-Walker
(scipy.linalg.solve_toeplitz on the sample autocovariance), or recursive least squares
with a forgetting factor (the RLS estimator of chapter III, eq. 3.42 ff.).

State-space (companion) form used by the estimators: z[k] = [d[k], d[k-1], ..., d[k-p+1]],
z[k+1] = Phi z[k] + G e[k+1], d[k] = c z[k].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import ArrayLike

__all__ = ["ARModel", "fit_ar", "fit_ar_nested", "fit_ar_rls", "companion", "simulate_ar"]


@dataclass(frozen=True)
class ARModel:
    """AR coefficients a (a_1..a_p), innovation variance (units of the series squared), mean."""

    coeffs: np.ndarray
    innovation_var: float
    mean: float = 0.0

    def __post_init__(self) -> None:
        a = np.asarray(self.coeffs, float)
        if a.ndim != 1 or a.size < 1:
            raise ValueError(f"coeffs must be a non-empty 1-D array, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("coeffs contains NaN or inf")
        if not math.isfinite(self.innovation_var) or self.innovation_var < 0:
            raise ValueError(f"innovation_var must be finite and >= 0, got {self.innovation_var}")
        if not math.isfinite(self.mean):
            raise ValueError(f"mean must be finite, got {self.mean}")
        object.__setattr__(self, "coeffs", a)

    @property
    def order(self) -> int:
        return int(self.coeffs.size)

    def poles(self) -> np.ndarray:
        """Roots of z^p - a_1 z^(p-1) - ... - a_p (discrete-time poles)."""
        return np.roots(np.concatenate(([1.0], -self.coeffs)))

    def is_stable(self) -> bool:
        return bool(np.all(np.abs(self.poles()) < 1.0))

    def companion(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Phi (p,p), G (p,1), c (1,p)) of the companion form."""
        return companion(self.coeffs)


def companion(coeffs: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Companion form of AR coefficients a_1..a_p: (Phi, G, c); see the module docstring."""
    a = np.asarray(coeffs, float).reshape(-1)
    p = a.size
    Phi = np.zeros((p, p))
    Phi[0, :] = a
    Phi[1:, :-1] = np.eye(p - 1)
    G = np.zeros((p, 1))
    G[0, 0] = 1.0
    c = np.zeros((1, p))
    c[0, 0] = 1.0
    return Phi, G, c


def _check_series(series, order: int) -> np.ndarray:
    x = np.asarray(series, float).reshape(-1)
    if not isinstance(order, (int, np.integer)) or order < 1:
        raise ValueError(f"order must be a positive integer, got {order!r}")
    if not np.all(np.isfinite(x)):
        raise ValueError("series contains NaN or inf")
    if x.size < 4 * order + 1:
        raise ValueError(f"series too short ({x.size} samples) for an AR({order}) fit")
    return x


def fit_ar(series: ArrayLike, order: int, method: str = "ls", demean: bool = True) -> ARModel:
    """Fit an AR(order) model to a uniformly sampled series.

    method "ls": least squares on d[k] = sum a_i d[k-i]; "yule-walker": Toeplitz solve of the
    biased autocovariance. The mean is removed first (demean=True) and stored in the model.
    """
    x = _check_series(series, order)
    mu = float(np.mean(x)) if demean else 0.0
    d = x - mu
    p = int(order)
    if method == "ls":
        Phi = np.column_stack([d[p - i : d.size - i] for i in range(1, p + 1)])
        y = d[p:]
        a, *_ = np.linalg.lstsq(Phi, y, rcond=None)
        resid = y - Phi @ a
        var = float(np.mean(resid**2))
    elif method == "yule-walker":
        n = d.size
        r = np.array([np.dot(d[: n - k], d[k:]) / n for k in range(p + 1)])
        a = scipy.linalg.solve_toeplitz(r[:p], r[1 : p + 1])
        var = float(r[0] - np.dot(a, r[1 : p + 1]))
    else:
        raise ValueError(f"method must be 'ls' or 'yule-walker', got {method!r}")
    return ARModel(np.asarray(a, float), max(var, 0.0), mu)


def fit_ar_nested(series: ArrayLike, max_order: int, demean: bool = True) -> list[ARModel]:
    """Least-squares AR(1) .. AR(max_order) in one QR factorisation of the lag matrix.

    Every order is fitted on the same window (samples max_order .. N-1), so the innovation
    variances are comparable across orders; for order p the coefficients solve the leading
    p x p block of R (Phi = QR, columns d[k-1] .. d[k-max_order]) and the residual sum of
    squares is |y|^2 - sum_{i<=p} (Q^T y)_i^2. Equal to :func:`fit_ar` "ls" at max_order.
    """
    x = _check_series(series, max_order)
    mu = float(np.mean(x)) if demean else 0.0
    d = x - mu
    p = int(max_order)
    Phi = np.column_stack([d[p - i : d.size - i] for i in range(1, p + 1)])
    y = d[p:]
    q, r = np.linalg.qr(Phi)
    z = q.T @ y
    rss = float(y @ y) - np.cumsum(z**2)
    out = []
    for k in range(1, p + 1):
        a = scipy.linalg.solve_triangular(r[:k, :k], z[:k])
        out.append(ARModel(a, max(float(rss[k - 1]) / y.size, 0.0), mu))
    return out


def fit_ar_rls(
    series: ArrayLike, order: int, forgetting: float = 1.0, p0: float = 1e4, demean: bool = True
) -> ARModel:
    """Recursive least squares AR fit (chapter III's RLS; forgetting factor 0 < f <= 1).

    Returns the final coefficients and the mean squared a-priori residual of the last half.
    """
    x = _check_series(series, order)
    if not (0.0 < forgetting <= 1.0):
        raise ValueError(f"forgetting must be in (0, 1], got {forgetting}")
    if not (math.isfinite(p0) and p0 > 0):
        raise ValueError(f"p0 must be > 0, got {p0}")
    mu = float(np.mean(x)) if demean else 0.0
    d = x - mu
    p = int(order)
    theta = np.zeros(p)
    P = np.eye(p) * p0
    resid = []
    for k in range(p, d.size):
        phi = d[k - p : k][::-1]
        Pphi = P @ phi
        gain = Pphi / (forgetting + phi @ Pphi)
        err = d[k] - phi @ theta
        theta = theta + gain * err
        P = (P - np.outer(gain, Pphi)) / forgetting
        resid.append(err)
    r = np.asarray(resid)
    var = float(np.mean(r[r.size // 2 :] ** 2))
    return ARModel(theta, var, mu)


def simulate_ar(model: ARModel, n: int, rng: np.random.Generator, burn_in: int = 500) -> np.ndarray:
    """n samples of the AR process (plus model.mean), driven by rng's Gaussian innovations."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    e = rng.normal(0.0, math.sqrt(model.innovation_var), n + burn_in)
    d = scipy.signal.lfilter([1.0], np.concatenate(([1.0], -model.coeffs)), e)
    return d[burn_in:] + model.mean
