"""Surge-model identification (dissertation chapter IV): KF/RLS on the Euler-discretised
second-order model, then an output-error refinement of the continuous model.

Model (eq. 2.94 without the kinematics; one equivalent shaft, chapter IV.D.2):

    du_r/dt = alpha * u_r*|u_r| + F
    dF/dt   = (-F + beta * n2 + gamma * n1 * u_r) / tau

with n2 = mean_i n_i*|n_i| (rev^2/s^2) and n1 = mean_i |n_i| (rev/s) over the shafts (for
equal shafts n*|n| and |n|; the plant gives each shaft beta/2, gamma/2, so the averages are
exact for unequal shafts too). Units: u_r m/s, F m/s^2, alpha 1/m, beta m/rev^2,
gamma 1/rev, tau s, T s.

Stage 1 - chapter IV as published (eqs. 4.4-4.9). Euler at period T and elimination of F
give, with u_j = u_r(k+j) and q = u*|u|,

    u_2 - u_1 = C1 q_1 + C2 (u_1 - u_0) + C3 q_0 + C4 n1(k) u_0 + C5 n2(k)

C1 = T alpha, C2 = 1 - T/tau, C3 = -C2 C1 (the nuisance term, left free), C4 = T^2 gamma/tau,
C5 = T^2 beta/tau; so alpha = C1/T, tau = T/(1 - C2), gamma = C4 tau/T^2, beta = C5 tau/T^2
("determined from the four coefficients C1, C5, C4 and C2"). The parameter vector is the
state of a Kalman filter with random-walk dynamics (process noise Q = q*I per step,
measurement noise R) and a forgetting factor lambda (P <- P/lambda + Q); lambda = 1, q = 0 is
recursive least squares. The covariance of C is the filter's P rescaled by the residual
variance over R (for lambda = 1, q = 0 exactly the least-squares covariance
s^2 (Phi^T Phi)^-1); the parameters' covariance follows by the delta method
(Jacobian of the map C -> (alpha, beta, gamma, tau)).

Euler at T = 0.125 s is a poor discretisation of the fast drag pole (2 |alpha| |u| T is
about 0.5 at 0.9 m/s), and noisy velocity differences enter both sides of the regression
(errors in variables): stage 1 is biased even on noise-free data and strongly so with
sensor noise; both are measured and reported, not hidden.

Stage 2 - output error: alpha, beta, gamma, tau minimise the weighted squared difference
between the measured velocity samples (each channel at its own instants and rates) and the
continuous model simulated from the input alone (RK4, ``substeps`` per tick, zero-order
hold), by scipy.optimize.least_squares started from stage 1 (the published values where
stage 1 is not physical). Each channel is weighted by 1/sigma_c, sigma_c its RMS residual
after a first pass. Covariance s^2 (J^T W J)^-1 (Gauss-Newton, white-noise assumption).

Bounds are estimate +/- z * sigma with z = 1.96 (95 %) unless another ``z`` is given.
No import of the plant: the firmware side of the project never imports ``plant/``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["PARAMS", "Estimate", "KFResult", "regression", "kf_rls", "euler_map",
           "simulate", "output_error", "ljung_box", "autocorrelation", "nrmse"]

PARAMS = ("alpha", "beta", "gamma", "tau")
Z95 = 1.959964


@dataclass(frozen=True)
class Estimate:
    """Parameter estimates with covariance: ``values`` (alpha, beta, gamma, tau), ``cov``
    (4, 4) in their units, bounds at +/- ``z`` sigma."""

    values: np.ndarray
    cov: np.ndarray
    z: float = Z95
    method: str = ""

    @property
    def sigma(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(self.cov), 0.0))

    @property
    def lower(self) -> np.ndarray:
        return self.values - self.z * self.sigma

    @property
    def upper(self) -> np.ndarray:
        return self.values + self.z * self.sigma

    def as_dict(self) -> dict[str, dict[str, float]]:
        out = {}
        for i, name in enumerate(PARAMS):
            v = float(self.values[i])
            out[name] = {"estimate": v, "lower": float(self.lower[i]),
                         "upper": float(self.upper[i]), "sigma": float(self.sigma[i]),
                         "uncertainty": float(self.z * self.sigma[i] / abs(v)) if v else math.inf}
        return out


@dataclass(frozen=True)
class KFResult:
    """Stage-1 filter run: coefficient history ``theta`` (M, 5), diag(P) history (M, 5),
    final P (5, 5), a-priori innovations (M,), a-posteriori residual variance ``s2``."""

    theta: np.ndarray
    p_diag: np.ndarray
    P: np.ndarray
    innovations: np.ndarray
    s2: float
    r: float

    @property
    def coeffs(self) -> np.ndarray:
        return self.theta[-1]

    @property
    def cov(self) -> np.ndarray:
        """Covariance of the final C1..C5: P * s2 / R."""
        return self.P * (self.s2 / self.r)


def regression(u: ArrayLike, n2: ArrayLike, n1: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(y (M,), Phi (M, 5)) of eq. 4.9 from velocity ``u`` on the tick grid and the shaft
    terms ``n2``, ``n1`` held over each tick (all (N,), M = N - 2)."""
    u = np.asarray(u, float)
    n2 = np.asarray(n2, float)
    n1 = np.asarray(n1, float)
    u0, u1, u2 = u[:-2], u[1:-1], u[2:]
    phi = np.column_stack([u1 * np.abs(u1), u1 - u0, u0 * np.abs(u0), n1[:-2] * u0, n2[:-2]])
    return u2 - u1, phi


def kf_rls(y: ArrayLike, phi: ArrayLike, r: float = 0.01, q: float = 0.0,
           forgetting: float = 1.0, p0: float = 1e4) -> KFResult:
    """Kalman filter on constant-plus-random-walk coefficients (eq. 4.1-4.3); module doc."""
    y = np.asarray(y, float)
    phi = np.asarray(phi, float)
    if not (r > 0 and math.isfinite(r)):
        raise ValueError(f"R must be > 0, got {r}")
    if not (q >= 0 and math.isfinite(q)):
        raise ValueError(f"Q (q_ii) must be >= 0, got {q}")
    if not (0.0 < forgetting <= 1.0):
        raise ValueError(f"forgetting factor must be in (0, 1], got {forgetting}")
    m, p = phi.shape
    theta = np.zeros(p)
    P = np.eye(p) * p0
    Q = np.eye(p) * q
    th_hist = np.empty((m, p))
    p_hist = np.empty((m, p))
    innov = np.empty(m)
    for k in range(m):
        P = P / forgetting + Q
        f = phi[k]
        Pf = P @ f
        gain = Pf / (f @ Pf + r)
        innov[k] = y[k] - f @ theta
        theta = theta + gain * innov[k]
        P = P - np.outer(gain, Pf)
        P = 0.5 * (P + P.T)
        th_hist[k] = theta
        p_hist[k] = np.diag(P)
    resid = y - phi @ theta
    s2 = float(np.mean(resid**2))
    return KFResult(th_hist, p_hist, P, innov, s2, float(r))


def euler_map(coeffs: ArrayLike, cov: ArrayLike, T: float, z: float = Z95) -> Estimate:
    """alpha, beta, gamma, tau from C1..C5 (module doc) with delta-method covariance."""
    c1, c2, _c3, c4, c5 = np.asarray(coeffs, float)
    tau = T / (1.0 - c2)
    vals = np.array([c1 / T, c5 * tau / T**2, c4 * tau / T**2, tau])
    dtau = T / (1.0 - c2) ** 2
    J = np.zeros((4, 5))
    J[0, 0] = 1.0 / T
    J[1, 4], J[1, 1] = tau / T**2, c5 / T**2 * dtau
    J[2, 3], J[2, 1] = tau / T**2, c4 / T**2 * dtau
    J[3, 1] = dtau
    return Estimate(vals, J @ np.asarray(cov, float) @ J.T, z, "chapter IV Euler KF/RLS")


def simulate(theta: ArrayLike, n2: ArrayLike, n1: ArrayLike, T: float, u0: float = 0.0,
             f0: float | None = None, substeps: int = 2) -> np.ndarray:
    """u_r (m/s) at the ticks 0..N-1 of the continuous model with parameters ``theta``
    (alpha, beta, gamma, tau), inputs held over each tick; F(0) = ``f0`` (default: steady
    for u0, -alpha*u0*|u0|). Plain-float RK4 (fast for one long series)."""
    a, b, g, tau = (float(x) for x in theta)
    F = -a * u0 * abs(u0) if f0 is None else float(f0)
    u = float(u0)
    h = T / substeps
    n2l = np.asarray(n2, float).tolist()
    n1l = np.asarray(n1, float).tolist()
    out = [0.0] * len(n2l)
    ti = 1.0 / tau
    for k in range(len(n2l)):
        out[k] = u
        drive = b * n2l[k]
        gn = g * n1l[k]
        for _ in range(substeps):
            k1u = a * u * abs(u) + F
            k1f = (drive + gn * u - F) * ti
            uu, ff = u + 0.5 * h * k1u, F + 0.5 * h * k1f
            k2u = a * uu * abs(uu) + ff
            k2f = (drive + gn * uu - ff) * ti
            uu, ff = u + 0.5 * h * k2u, F + 0.5 * h * k2f
            k3u = a * uu * abs(uu) + ff
            k3f = (drive + gn * uu - ff) * ti
            uu, ff = u + h * k3u, F + h * k3f
            k4u = a * uu * abs(uu) + ff
            k4f = (drive + gn * uu - ff) * ti
            u += h / 6.0 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u)
            F += h / 6.0 * (k1f + 2.0 * k2f + 2.0 * k3f + k4f)
        if not math.isfinite(u):
            out[k:] = [math.nan] * (len(n2l) - k)
            break
    return np.asarray(out)


@dataclass(frozen=True)
class Channel:
    """Velocity samples of one sensor: ``pos`` (sample instants in ticks, float), values m/s."""

    name: str
    pos: np.ndarray
    values: np.ndarray


@dataclass
class OEResult:
    estimate: Estimate
    sigma: dict[str, float] = field(default_factory=dict)
    residuals: dict[str, np.ndarray] = field(default_factory=dict)
    nfev: int = 0
    success: bool = True


def _sampled(sim: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return np.interp(pos, np.arange(sim.size), sim)


def output_error(channels: list[Channel], n2: ArrayLike, n1: ArrayLike, T: float,
                 theta0: ArrayLike, u0: float = 0.0, substeps: int = 2,
                 z: float = Z95) -> OEResult:
    """Stage 2 (module doc): weighted output-error fit of (alpha, beta, gamma, tau)."""
    from scipy.optimize import least_squares

    n2 = np.asarray(n2, float)
    n1 = np.asarray(n1, float)
    th0 = np.asarray(theta0, float)
    scale = np.abs(th0)
    sig = {c.name: 1.0 for c in channels}

    def res(x: np.ndarray) -> np.ndarray:
        th = x * scale
        if th[0] >= 0 or th[3] <= 0.05:
            return np.full(sum(c.pos.size for c in channels), 1e3)
        s = simulate(th, n2, n1, T, u0, substeps=substeps)
        if not np.all(np.isfinite(s)):
            return np.full(sum(c.pos.size for c in channels), 1e3)
        return np.concatenate([(_sampled(s, c.pos) - c.values) / sig[c.name] for c in channels])

    x = th0 / scale
    nfev = 0
    fit = None
    for _ in range(2):  # pass 1 unweighted, pass 2 weighted by each channel's RMS residual
        fit = least_squares(res, x, x_scale="jac", diff_step=1e-5, xtol=1e-10, ftol=1e-10)
        x, nfev = fit.x, nfev + fit.nfev
        s = simulate(x * scale, n2, n1, T, u0, substeps=substeps)
        for c in channels:
            sig[c.name] = float(np.sqrt(np.mean((_sampled(s, c.pos) - c.values) ** 2))) or 1e-9
        if len(channels) == 1:
            break
    J = fit.jac / scale[None, :]
    dof = max(fit.fun.size - 4, 1)
    s2 = float(np.sum(fit.fun**2) / dof)
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((4, 4), np.inf)
    s = simulate(x * scale, n2, n1, T, u0, substeps=substeps)
    resid = {c.name: c.values - _sampled(s, c.pos) for c in channels}
    return OEResult(Estimate(x * scale, cov, z, "output error (continuous model, RK4)"), sig,
                    resid, nfev, bool(fit.success))


def autocorrelation(x: ArrayLike, lags: int) -> np.ndarray:
    """Sample autocorrelation rho_0..rho_lags of the demeaned series (rho_0 = 1)."""
    x = np.asarray(x, float)
    d = x - x.mean()
    c0 = float(d @ d)
    if c0 == 0:
        return np.zeros(lags + 1)
    return np.array([float(d[: d.size - k] @ d[k:]) / c0 for k in range(lags + 1)])


def ljung_box(x: ArrayLike, lags: int = 20) -> tuple[float, float]:
    """Ljung-Box Q = N(N+2) sum_{k=1..h} rho_k^2/(N-k) and its chi^2(h) p-value
    (small p: not white)."""
    from scipy.stats import chi2

    x = np.asarray(x, float)
    n = x.size
    rho = autocorrelation(x, lags)[1:]
    q = float(n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1))))
    return q, float(chi2.sf(q, lags))


def nrmse(simulated: ArrayLike, measured: ArrayLike) -> float:
    """RMS(simulated - measured) / std(measured) (0 = perfect, 1 = no better than the mean)."""
    s = np.asarray(simulated, float)
    m = np.asarray(measured, float)
    return float(np.sqrt(np.mean((s - m) ** 2)) / np.std(m))
