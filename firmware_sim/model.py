"""The firmware's own design model of the Phoenix surge dynamics (dissertation eq. 2.94).

This is the model the controllers and the estimator are *designed on*; it is deliberately a
separate object from the plant's truth model (``plant/``), which the firmware never imports.

States (body surge axis, positive ahead; X is the along-track position in the local NED
frame projected on the commanded heading):

* ``X``   position, m
* ``u_r`` velocity relative to the water, m/s
* ``F``   generalised thrust, m/s^2 ("units of an acceleration")

Input ``n``: propeller speed, rev/s (one equivalent shaft). Disturbance ``u_f``: water-particle
velocity along the hull, m/s.

    dX/dt   = u_r + u_f
    du_r/dt = alpha * u_r*|u_r| + F
    dF/dt   = (-F + beta * n*|n| + gamma * |n| * u_r) / tau

Default parameters are the identified values of Table 4.1 (Monterey Harbor, 5 Mar 1999),
sample period T = 0.125 s (the 8 Hz control loop). Every function accepts scalars or arrays
with leading batch dimensions; a state ``x`` has its three components on the LAST axis.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

__all__ = [
    "SurgeModelParams",
    "SurgeModel",
    "LinearSurgeModel",
    "solve_thrust_equation",
    "check_finite",
    "finite",
    "thrust_root",
    "SCALAR",
]


def finite(v: object) -> bool:
    """True if every entry of ``v`` (a number or an array) is finite."""
    if type(v) is float or type(v) is int or type(v) is bool:  # the per-tick scalars:
        return math.isfinite(v)  # no array round trip
    return bool(np.all(np.isfinite(np.asarray(v, float))))


def check_finite(**values: object) -> None:
    """Raise ValueError naming every argument that holds a NaN or infinite entry."""
    bad = [name for name, v in values.items() if not finite(v)]
    if bad:
        raise ValueError(f"non-finite value in {', '.join(bad)}")


@dataclass(frozen=True)
class SurgeModelParams:
    """Surge-model parameters (Table 4.1) and the firmware sample period.

    alpha: quadratic drag, 1/m (< 0). beta: thrust coefficient of one equivalent shaft,
    m/rev^2 (> 0). gamma: thrust-reduction coefficient, 1/rev. tau: thrust lag, s (> 0).
    T: control/estimation sample period, s (> 0).
    """

    alpha: float = -2.5412
    beta: float = 0.0359
    gamma: float = -0.1796
    tau: float = 3.0997
    T: float = 0.125

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise ValueError(f"SurgeModelParams.{f.name} must be a finite number, got {v!r}")
        if self.alpha >= 0:
            raise ValueError(f"SurgeModelParams.alpha must be < 0 (drag), got {self.alpha}")
        for name in ("beta", "tau", "T"):
            if getattr(self, name) <= 0:
                raise ValueError(f"SurgeModelParams.{name} must be > 0, got {getattr(self, name)}")


def solve_thrust_equation(y: ArrayLike, u_r: ArrayLike, beta: float, gamma: float
                          ) -> np.ndarray:
    """Solve ``beta*n*|n| + gamma*|n|*u_r = y`` for n (rev/s), taking sign(n) = sign(y).

    With s = sign(y) and m = |n| >= 0 this is the quadratic beta*m^2 + s*gamma*u_r*m - |y| = 0,
    whose non-negative root is returned with sign s. With gamma = 0 it is the signed square
    root n = sign(y) * sqrt(|y| / beta). Broadcasts over arrays.
    """
    if type(y) is float and type(u_r) is float:
        return thrust_root(y, u_r, beta, gamma, SCALAR)
    return thrust_root(np.asarray(y, float), np.asarray(u_r, float), beta, gamma, np)


def thrust_root(y, u_r, beta: float, gamma: float, ops):
    """:func:`solve_thrust_equation` on arrays (``ops`` = numpy) or Python floats (``ops`` =
    :data:`SCALAR`): one formula, the same IEEE operations in the same order either way."""
    s = ops.sign(y)
    b = s * gamma * u_r
    m = (-b + ops.sqrt(b * b + 4.0 * beta * ops.abs(y))) / (2.0 * beta)
    return s * m


def _sign(x: float) -> float:
    """numpy.sign of a float: 1.0, -1.0, 0.0 for both zeros, NaN for NaN."""
    return 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0 if x == 0.0 else x


def _clip(x: float, lo: float, hi: float) -> float:
    """numpy.clip of a float (NaN stays NaN; -0.0 stays -0.0)."""
    return min(max(x, lo), hi)


class _ScalarOps:
    """The numpy element functions the per-tick laws use, for Python floats: a 0-d array's
    round trip costs more than the arithmetic, and IEEE doubles give the same bits."""

    abs = staticmethod(abs)
    sqrt = staticmethod(math.sqrt)
    sign = staticmethod(_sign)
    clip = staticmethod(_clip)


SCALAR = _ScalarOps()
"""Element functions for one run's scalars (``ops`` of :func:`thrust_root` and the surge
model's rate terms); numpy itself is the array version."""


@dataclass(frozen=True)
class LinearSurgeModel:
    """The surge model linearised about holding station in a steady current ``u_c`` (m/s).

    Deviation variables: dx = x - x0 (x0 = [X_d, u_r0, F0]), dn = n - n0 (rev/s),
    du_f = u_f - u_c (m/s). Continuous: d(dx)/dt = A dx + B dn + E du_f.
    Discrete (period T, ``method``): dx[k+1] = Ad dx[k] + Bd dn[k] + Ed du_f[k].
    B, E, Bd, Ed are column vectors shaped (3, 1).
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    Ed: np.ndarray
    x0: np.ndarray
    n0: float
    u_c: float
    T: float
    method: str


class SurgeModel:
    """Nonlinear surge model with Jacobians, holding point, linearisation and Euler step."""

    def __init__(self, params: SurgeModelParams | None = None) -> None:
        self.params = params if params is not None else SurgeModelParams()

    # ---- nonlinear dynamics -------------------------------------------------------------
    def deriv(self, x: ArrayLike, n: ArrayLike, u_f: ArrayLike) -> np.ndarray:
        """Time derivative of x = [X, u_r, F] (last axis) for propeller n, water velocity u_f."""
        x = np.asarray(x, float)
        rates = self.rates(x[..., 1], x[..., 2], np.asarray(n, float), np.asarray(u_f, float),
                           np)
        return np.stack(np.broadcast_arrays(*rates), axis=-1)

    def rates(self, u_r, F, n, u_f, ops=np) -> tuple:
        """(dX/dt, du_r/dt, dF/dt) of :meth:`deriv` from its components: arrays with ``ops``
        numpy, or Python floats with ``ops`` :data:`SCALAR` (one run's tick)."""
        p = self.params
        dX = u_r + u_f
        du = p.alpha * u_r * ops.abs(u_r) + F
        dF = (-F + p.beta * n * ops.abs(n) + p.gamma * ops.abs(n) * u_r) / p.tau
        return dX, du, dF

    def euler_step(self, x: ArrayLike, n: ArrayLike, u_f: ArrayLike,
                   dt: float | None = None) -> np.ndarray:
        """One forward-Euler step of length dt (default T), the discretisation of chapter V."""
        h = self.params.T if dt is None else dt
        return np.asarray(x, float) + h * self.deriv(x, n, u_f)

    def jacobians(self, x: ArrayLike, n: ArrayLike, u_f: ArrayLike = 0.0) -> tuple[np.ndarray,
                  np.ndarray, np.ndarray]:
        """Partial derivatives of deriv(): (d/dx (...,3,3), d/dn (...,3), d/du_f (...,3)).

        |.| is differentiated as sign(.) (d|v|/dv = sign v, 0 at v = 0).
        """
        p = self.params
        x = np.asarray(x, float)
        n = np.asarray(n, float)
        u_r = x[..., 1]
        shape = np.broadcast_shapes(u_r.shape, n.shape, np.shape(u_f))
        A = np.zeros(shape + (3, 3))
        A[..., 0, 1] = 1.0
        A[..., 1, 1], A[..., 2, 1] = self.jacobian_terms(u_r, n, np)
        A[..., 1, 2] = 1.0
        A[..., 2, 2] = -1.0 / p.tau
        B = np.zeros(shape + (3,))
        B[..., 2] = (2.0 * p.beta * np.abs(n) + p.gamma * np.sign(n) * u_r) / p.tau
        E = np.zeros(shape + (3,))
        E[..., 0] = 1.0
        return A, B, E

    def jacobian_terms(self, u_r, n, ops=np) -> tuple:
        """The state-dependent entries of :meth:`jacobians`' A: (d(du_r/dt)/du_r,
        d(dF/dt)/du_r), arrays (``ops`` numpy) or floats (``ops`` :data:`SCALAR`)."""
        p = self.params
        return 2.0 * p.alpha * ops.abs(u_r), p.gamma * ops.abs(n) / p.tau

    # ---- holding station -------------------------------------------------------------------
    def holding_point(self, u_c: float, X_d: float = 0.0) -> tuple[np.ndarray, float]:
        """Steady state holding X_d in a steady current u_c (m/s): (x0 = [X_d, u_r0, F0], n0).

        u_r0 = -u_c, F0 = -alpha*u_r0*|u_r0|, and n0 solves beta*n|n| + gamma*|n|*u_r0 = F0
        with the sign of u_r0 (dissertation eq. 5.14).
        """
        check_finite(u_c=u_c, X_d=X_d)
        p = self.params
        u_r0 = -float(u_c)
        F0 = -p.alpha * u_r0 * abs(u_r0)
        n0 = float(solve_thrust_equation(F0, u_r0, p.beta, p.gamma))
        return np.array([float(X_d), u_r0, F0]), n0

    def linearise(self, u_c: float = -0.1, method: str = "euler") -> LinearSurgeModel:
        """Linearise about holding station in current u_c and discretise at T.

        method "euler" (the dissertation's: Ad = I + T A, Bd = T B, Ed = T E) or "zoh"
        (exact zero-order hold via the matrix exponential).
        """
        if method not in ("euler", "zoh"):
            raise ValueError(f"method must be 'euler' or 'zoh', got {method!r}")
        x0, n0 = self.holding_point(u_c)
        A, b, e = self.jacobians(x0, n0, u_c)
        B, E = b.reshape(3, 1), e.reshape(3, 1)
        T = self.params.T
        if method == "euler":
            Ad, Bd, Ed = np.eye(3) + T * A, T * B, T * E
        else:
            M = np.zeros((5, 5))
            M[:3, :3], M[:3, 3:4], M[:3, 4:5] = A, B, E
            Md = scipy.linalg.expm(M * T)
            Ad, Bd, Ed = Md[:3, :3], Md[:3, 3:4], Md[:3, 4:5]
        return LinearSurgeModel(A, B, E, Ad, Bd, Ed, x0, n0, float(u_c), T, method)
