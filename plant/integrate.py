"""Fixed-step explicit integration (classical 4th-order Runge-Kutta).

Why fixed-step RK4 at about 80 Hz inside the 8 Hz (T = 0.125 s) control period:

* The plant is advanced between control ticks with the actuator input held (zero-order
  hold), so each call integrates a smooth ODE over one known interval; a fixed step keeps
  the cost per tick constant and bit-for-bit deterministic (no adaptive step rejection),
  which the real-time plant process and the batch studies both need.
* The fastest dynamics of the longitudinal model are the shaft lag (0.2 s default) and the
  drag pole 1/(2 |alpha| |u_r|) (0.13 s at 1.5 m/s, the vehicle's top speed); the thrust
  lag tau is 3.1 s and sea waves have periods of seconds. With h = 0.0125 s, h*lambda
  <= 0.1, far inside RK4's stability region (|h*lambda| < 2.78 on the real axis), and the
  local error scales as (h*lambda)^5 - tests/plant/test_surge.py checks against
  scipy's solve_ivp at rtol 1e-10 and checks the 4th-order convergence rate.
* The drag term alpha*u_r*|u_r| is only C1 at u_r = 0, which locally lowers the order at
  a zero crossing, but the effect is bounded by the same small h (measured in the tests).

Functions accept state arrays with an optional leading batch dimension, shape (..., n);
``f(t, y)`` must return an array broadcastable to ``y``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

Derivative = Callable[[float, np.ndarray], np.ndarray]


def _check_dt(dt: float, name: str = "dt") -> float:
    dt = float(dt)
    if not math.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"{name} must be a finite positive time step in s, got {dt!r}")
    return dt


def rk4_step(f: Derivative, t: float, y: np.ndarray, dt: float) -> np.ndarray:
    """One classical RK4 step of ``dy/dt = f(t, y)`` from ``t`` (s) over ``dt`` (s)."""
    dt = _check_dt(dt)
    y = np.asarray(y, dtype=float)
    h2 = 0.5 * dt
    k1 = f(t, y)
    k2 = f(t + h2, y + h2 * k1)
    k3 = f(t + h2, y + h2 * k2)
    k4 = f(t + dt, y + dt * k3)
    return y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _steps(t0: float, dt: float, substeps: int) -> tuple[float, float]:
    """(t0, h) of ``substeps`` equal steps over ``dt`` s from ``t0``, checked."""
    dt = _check_dt(dt)
    if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer) or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    t0 = float(t0)
    if not math.isfinite(t0):
        raise ValueError(f"t0 must be finite, got {t0!r}")
    return t0, dt / int(substeps)


def integrate_fixed(f: Derivative, t0: float, y0: np.ndarray, dt: float,
                    substeps: int = 10) -> np.ndarray:
    """Advance ``y0`` from ``t0`` to ``t0 + dt`` with ``substeps`` equal RK4 steps.

    ``dt`` is the outer (control) interval in s; the internal step is ``dt / substeps``.
    """
    t0, h = _steps(t0, dt, substeps)
    y = np.asarray(y0, dtype=float)
    for i in range(int(substeps)):
        y = rk4_step(f, t0 + i * h, y, h)
    return y


def stage_times(t0: float, dt: float, substeps: int = 10) -> tuple[float, list[float]]:
    """(h, times): the internal step h = dt / substeps and the times (s) at which
    :func:`integrate_fixed` asks ``f`` for the derivative, each once, in order: for every
    step i from t_i = t0 + i*h, t_i, t_i + h/2 (its second and third stage) and t_i + h,
    computed as :func:`rk4_step` computes them (a compiled integrator that samples its
    input at these times takes the same arithmetic path)."""
    t0, h = _steps(t0, dt, substeps)
    h2 = 0.5 * h
    times = []
    for i in range(int(substeps)):
        t = t0 + i * h
        times += [t, t + h2, t + h]
    return h, times
