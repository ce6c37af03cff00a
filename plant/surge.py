"""Longitudinal surge model of the NPS Phoenix AUV (dissertation eq. 2.94, Table 4.1).

Frame and sign conventions: X is the position along the (fixed) heading, positive ahead
(m); u_r is the hull's velocity relative to the water along the hull, positive ahead
(m/s); F is the generalised thrust, an acceleration (m/s^2); u_f is the water-particle
velocity along the hull (waves + current), positive ahead; n are the shaft speeds
(rev/s, positive = ahead), ordered [port, starboard].

    du_r/dt = alpha*u_r*|u_r| + F + k_b * du_f/dt
    dX/dt   = u_r + u_f
    dF/dt   = (-F + sum_i eta(n_i) * c_i * (beta/2 * n_i*|n_i| + gamma/2 * |n_i|*u_r)) / tau

* Each real shaft contributes beta/2 (the identification averaged the two shafts and
  treated the vehicle as one equivalent shaft, chapter IV.D.2); c_i in [0, 1] is the
  shaft's thrust factor (0 for a failed shaft, see :mod:`plant.propulsion`).
* eta(n) = 1 ahead, ``astern_efficiency`` astern (n < 0). The text (IV.D.2, Fig. 4.3)
  says the vehicle "is less efficient when operating astern" - the astern velocity is
  "significantly less" for the same revolutions - but gives no number. The default 0.7
  is an ASSUMPTION (a typical astern/ahead bollard-thrust ratio of a fixed-pitch,
  ahead-optimised propeller); set 1.0 to recover the symmetric identified model.
* Buoyancy-mismatch excitation k_b * du_f/dt. In the surge direction (hull level) the
  fluid-acceleration forces are the Froude-Krylov force rho*Vol*a_f and the added-mass
  force A*(a_f - du/dt) with A = -X_udot > 0; with u = u_r + u_f,
  (m + A) du_r/dt = (rho*Vol - m) a_f + drag + thrust, so
  k_b = (rho*Vol - m)/(m - X_udot) = (B - W)/(g*(m + A)): it vanishes for a neutrally
  buoyant hull (eq. 2.87 and the text after it) and is positive for a buoyant one (a
  light body out-accelerates the water around it). Phoenix was kept "approximately
  two-pounds buoyant" (chapter VIII), i.e. B - W = 8.9 N: the default.
* Added mass A = -X_udot = 2.82e-3 * (rho/2) * L^3 with the Phoenix surge derivative
  X_udot' = -2.82e-3 and L = 2.225 m (NPSNET-IV SUBmodel.h, "NPS AUV Phoenix", quoted
  in reference/phoenix-6dof.md), i.e. 15.9 kg at rho = 1025 kg/m^3 - an ASSUMPTION
  insofar as the dissertation itself does not list X_udot in its text.

One vehicle model: this is the surge reduction of the 6-DOF model (plant.sixdof with only
surge free, hull level: the same alpha, beta, gamma, tau, X_udot and k_b, equal to 1e-9 in
tests/plant/test_sixdof.py); the hull's numbers live in plant.hull.

alpha, beta, gamma and tau are the Table 4.1 estimates (Monterey Harbor, 5 Mar 1999);
:data:`TABLE_4_1` carries their published bounds.

All functions accept arrays with an optional leading batch dimension: state (..., 3)
[X, u_r, F], shaft speeds (..., 2). Pure functions, no global state.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from functools import cached_property
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from plant.checks import finite, finite_float
from plant.hull import MASS_KG, X_UDOT, G
from plant.integrate import integrate_fixed

PHOENIX_LENGTH_M = 2.225
"""Hull length, m (Appendix A)."""

X_UDOT_PRIME = X_UDOT
"""Nondimensional surge added-mass derivative of the Phoenix (units of rho/2 * L^3;
plant.hull, the 6-DOF model's)."""

SEA_WATER_DENSITY = 1025.0
"""kg/m^3."""

N_SHAFTS = 2
"""Main propellers: [port, starboard]."""


@dataclass(frozen=True)
class Bound:
    """A Table 4.1 entry: estimate with its lower/upper bounds and stated uncertainty."""

    estimate: float
    lower: float
    upper: float
    uncertainty: float  # fraction, e.g. 0.12 for "12 %"
    unit: str


TABLE_4_1: dict[str, Bound] = {
    "alpha": Bound(-2.5412, -2.8606, -2.2218, 0.12, "1/m"),
    "beta": Bound(0.0359, 0.028, 0.0438, 0.22, "m/rev^2"),
    "gamma": Bound(-0.1796, -0.2891, -0.07, 0.61, "1/rev"),
    "tau": Bound(3.0997, 3.0854, 3.1197, 0.005, "s"),
}
"""Table 4.1 'Parameter Estimation Values and Residual Statistics' (beta per equivalent
single shaft)."""


def _default_added_mass(rho: float = SEA_WATER_DENSITY) -> float:
    return -X_UDOT_PRIME * 0.5 * rho * PHOENIX_LENGTH_M**3


@dataclass(frozen=True)
class SurgeParams:
    """Parameters of the surge model. Units: alpha 1/m, beta m/rev^2 (equivalent single
    shaft), gamma 1/rev, tau s, mass and added_mass kg (added_mass = -X_udot > 0),
    net_buoyancy_n N (buoyancy minus weight, positive = buoyant), rho kg/m^3,
    astern_efficiency dimensionless (thrust astern / thrust ahead at equal |n|)."""

    alpha: float = TABLE_4_1["alpha"].estimate
    beta: float = TABLE_4_1["beta"].estimate
    gamma: float = TABLE_4_1["gamma"].estimate
    tau: float = TABLE_4_1["tau"].estimate
    mass: float = MASS_KG
    added_mass: float = _default_added_mass()
    net_buoyancy_n: float = 8.9
    rho: float = SEA_WATER_DENSITY
    astern_efficiency: float = 0.7

    def __post_init__(self) -> None:
        for f in fields(self):
            finite_float(f"SurgeParams.{f.name}", getattr(self, f.name))
        if self.alpha >= 0:
            raise ValueError(f"SurgeParams.alpha must be < 0 (drag), got {self.alpha}")
        if self.beta <= 0:
            raise ValueError(f"SurgeParams.beta must be > 0, got {self.beta}")
        for name in ("tau", "mass", "rho", "astern_efficiency"):
            if getattr(self, name) <= 0:
                raise ValueError(f"SurgeParams.{name} must be > 0, got {getattr(self, name)}")
        if self.added_mass < 0:
            raise ValueError(f"SurgeParams.added_mass (= -X_udot) must be >= 0, "
                             f"got {self.added_mass}")

    @property
    def displaced_volume(self) -> float:
        """Displaced volume Vol (m^3) from mass and net buoyancy: rho*Vol*g = m*g + (B - W)."""
        return (self.mass + self.net_buoyancy_n / G) / self.rho

    @cached_property
    def mismatch_gain(self) -> float:
        """k_b = (rho*Vol - m) / (m - X_udot), the gain on du_f/dt in du_r/dt (-)."""
        return (self.rho * self.displaced_volume - self.mass) / (self.mass + self.added_mass)


Disturbance = Callable[[float], tuple]
"""``t (s) -> (u_f (m/s), du_f/dt (m/s^2))``, each broadcastable to the batch shape."""


def still_water(t: float) -> tuple[float, float]:
    """No waves, no current."""
    return 0.0, 0.0


def steady_current(u_c: float) -> Disturbance:
    """A uniform steady current ``u_c`` (m/s along the hull, positive ahead)."""
    u_c = finite_float("u_c", u_c)

    def disturbance(t: float) -> tuple[float, float]:
        return u_c, 0.0

    return disturbance


def thrust_drive(n, u_r, factor, beta: float, gamma: float, astern: float):
    """Thrust drive (m/s^2) of a shaft at speed ``n`` (rev/s) and surge speed ``u_r``
    (m/s): ``factor * eta(n) * (beta/2 * n*|n| + gamma/2 * |n| * u_r)``, eta = ``astern``
    going astern, else 1. Numbers or numpy arrays (broadcast); plant.vehicle compiles the
    same function for its integrator: the one formula of the thrust."""
    return (0.5 * factor) * np.where(n < 0.0, astern, 1.0) * abs(n) * (beta * n + gamma * u_r)


def drag_rate(u_r, big_f, du_f_dt, alpha: float, k_b: float):
    """du_r/dt (m/s^2), eq. 2.94: drag, thrust state and the buoyancy-mismatch term
    (numbers or arrays; compiled by plant.vehicle too)."""
    return alpha * u_r * abs(u_r) + big_f + k_b * du_f_dt


def lag_rate(thrust, big_f, tau: float):
    """dF/dt (m/s^3): the thrust state's first-order lag toward the thrust drive (numbers
    or arrays; compiled by plant.vehicle too)."""
    return (thrust - big_f) / tau


def shaft_thrust(shaft_speeds: ArrayLike, u_r: ArrayLike, p: SurgeParams,
                 thrust_factor: ArrayLike = 1.0) -> np.ndarray:
    """Per-shaft thrust drive (m/s^2), shape (..., 2):
    ``c_i * eta(n_i) * (beta/2 * n_i*|n_i| + gamma/2 * |n_i| * u_r)``.

    shaft_speeds (..., 2) rev/s; u_r (...) m/s; thrust_factor scalar or (..., 2) in [0, 1].
    Their sum is the steady-state value of F.
    """
    n = np.asarray(shaft_speeds, dtype=float)
    u = np.asarray(u_r, dtype=float)[..., None]
    return thrust_drive(n, u, thrust_factor, p.beta, p.gamma, p.astern_efficiency)


def derivative(state: ArrayLike, shaft_speeds: ArrayLike, u_f: ArrayLike, du_f_dt: ArrayLike,
               p: SurgeParams, thrust_factor: ArrayLike = 1.0,
               out: np.ndarray | None = None) -> np.ndarray:
    """d/dt [X, u_r, F] (m/s, m/s^2, m/s^3) for state (..., 3), shaft speeds (..., 2) rev/s,
    water velocity u_f (m/s) and acceleration du_f_dt (m/s^2) along the hull.

    ``out`` (optional, shape (..., 3) of the broadcast batch) receives the result."""
    y = np.asarray(state, dtype=float)
    u_r = y[..., 1]
    big_f = y[..., 2]
    thrust = shaft_thrust(shaft_speeds, u_r, p, thrust_factor).sum(axis=-1)
    if out is None:
        batch = np.broadcast_shapes(y.shape[:-1], np.shape(u_f), np.shape(du_f_dt),
                                    thrust.shape)
        out = np.empty(batch + (3,))
    out[..., 0] = u_r + u_f
    out[..., 1] = drag_rate(u_r, big_f, du_f_dt, p.alpha, p.mismatch_gain)
    out[..., 2] = lag_rate(thrust, big_f, p.tau)
    return out


def _sample(disturbance: Disturbance, t: float) -> tuple[np.ndarray, np.ndarray]:
    u_f, a_f = disturbance(t)
    if type(u_f) is float and type(a_f) is float:  # one vehicle (the plant process): no
        if math.isfinite(u_f) and math.isfinite(a_f):  # arrays for two numbers
            return u_f, a_f
    u_f = np.asarray(u_f, dtype=float)
    a_f = np.asarray(a_f, dtype=float)
    if not (np.all(np.isfinite(u_f)) and np.all(np.isfinite(a_f))):
        raise ValueError(f"disturbance returned non-finite water velocity/acceleration at "
                         f"t={t}: ({u_f!r}, {a_f!r})")
    return u_f, a_f


def step(state: ArrayLike, shaft_speeds: ArrayLike, t: float, dt: float,
         disturbance: Disturbance | None = None, p: SurgeParams | None = None, substeps: int = 10,
         thrust_factor: ArrayLike = 1.0) -> np.ndarray:
    """Advance [X, u_r, F] from ``t`` over ``dt`` (s) with the shaft speeds held (ZOH).

    ``disturbance`` is sampled at every RK4 stage time (``substeps`` internal steps of
    ``dt/substeps``), so the internal steps see the water at the right instants.
    """
    p = SurgeParams() if p is None else p
    disturbance = still_water if disturbance is None else disturbance
    y0 = finite("state", state, last_dim=3)
    n = finite("shaft_speeds", shaft_speeds, last_dim=N_SHAFTS)
    t = finite_float("t", t)
    finite_float("dt", dt, positive=True)
    factor = finite("thrust_factor", thrust_factor)
    if np.any((factor < 0.0) | (factor > 1.0)):
        raise ValueError(f"thrust_factor must lie in [0, 1], got {thrust_factor!r}")

    def f(tt: float, y: np.ndarray) -> np.ndarray:
        u_f, a_f = _sample(disturbance, tt)
        return derivative(y, n, u_f, a_f, p, factor)

    return integrate_fixed(f, t, y0, dt, substeps)


def steady_state_speed(shaft_speeds: ArrayLike, p: SurgeParams | None = None,
                       thrust_factor: ArrayLike = 1.0) -> np.ndarray:
    """Steady relative speed u_r (m/s) for constant shaft speeds (..., 2) rev/s.

    Solves alpha*u|u| + a + b*u = 0 with a = sum c_i eta_i beta/2 n_i|n_i| and
    b = sum c_i eta_i gamma/2 |n_i|. The left side is strictly decreasing in u (alpha < 0,
    b <= 0 for gamma <= 0), so the root is unique and has the sign of a; for a >= 0,
    u = (-b - sqrt(b^2 - 4 alpha a)) / (2 alpha), and u(-a) = -u(a).
    """
    p = SurgeParams() if p is None else p
    n = finite("shaft_speeds", shaft_speeds, last_dim=N_SHAFTS)
    eta = np.where(n < 0.0, p.astern_efficiency, 1.0) * (0.5 * np.asarray(thrust_factor))
    a = (eta * p.beta * n * np.abs(n)).sum(axis=-1)
    b = (eta * p.gamma * np.abs(n)).sum(axis=-1)
    mag = (-b - np.sqrt(b * b - 4.0 * p.alpha * np.abs(a))) / (2.0 * p.alpha)
    return np.sign(a) * mag


class HoldingPoint(NamedTuple):
    """Steady state holding station (zero ground speed) in a steady current."""

    u_r: float  # relative speed, m/s
    thrust: float  # generalised thrust F, m/s^2
    n_rps: float  # both shafts, rev/s
    n_rpm: float  # both shafts, rev/min


def holding_point(u_c: float, p: SurgeParams | None = None) -> HoldingPoint:
    """Propeller speed (both shafts equal) that holds station in a steady current ``u_c``.

    dX/dt = 0 gives u_r = -u_c (the hull swims against the water at the current's speed);
    du_r/dt = 0 gives F = -alpha*u_r*|u_r|, which has the sign of u_r (alpha < 0); dF/dt = 0
    gives eta(n)*(beta*n|n| + gamma*|n|*u_r) = F. The thrust must push the way the hull swims,
    so sign(n) = sign(u_r) (ahead in a current setting astern); with |n| = m this is
    beta*m^2 + gamma*|u_r|*m - |F|/eta = 0 whose positive root is
    m = (-gamma*|u_r| + sqrt(gamma^2 u_r^2 + 4 beta |F|/eta)) / (2 beta) (the other root is
    negative: product of roots -|F|/(eta beta) < 0). Since gamma < 0 the advance term costs
    thrust, so n exceeds the bollard value sqrt(|F|/beta).
    """
    p = SurgeParams() if p is None else p
    u_c = finite_float("u_c", u_c)
    u_r = -u_c
    big_f = -p.alpha * u_r * abs(u_r)
    eta = p.astern_efficiency if u_r < 0 else 1.0
    g_abs = p.gamma * abs(u_r)
    m = (-g_abs + math.sqrt(g_abs * g_abs + 4.0 * p.beta * abs(big_f) / eta)) / (2.0 * p.beta)
    n = math.copysign(m, u_r) if u_r != 0 else 0.0
    return HoldingPoint(u_r, big_f, n, 60.0 * n)


def holding_speed(u_c: float, p: SurgeParams | None = None) -> float:
    """Shaft speed (rev/s, both shafts) holding station in a steady current ``u_c`` (m/s)."""
    return holding_point(u_c, p).n_rps
