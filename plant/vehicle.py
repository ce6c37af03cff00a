"""The full longitudinal vehicle: surge model (:mod:`plant.surge`) + two shafts
(:mod:`plant.propulsion`), driven by the two motor voltages.

State (..., 5): [X (m), u_r (m/s), F (m/s^2), n_port (rev/s), n_stbd (rev/s)].
Input (..., 2): motor voltages [port, starboard] (V), held over the step (zero-order hold,
as the 8 Hz controller's output is). The shaft speeds are integrated together with the
surge states by one RK4 scheme, so thrust follows the shaft lag inside the control period.
Pure functions, no global state: the in-process study and the plant process share them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from plant import propulsion, surge
from plant.checks import finite, finite_float
from plant.integrate import stage_times
from plant.propulsion import PORT, STARBOARD, Failures, ShaftFailure, ShaftParams
from plant.surge import Disturbance, SurgeParams

STATE_SIZE = 5
X, U_R, F, N_PORT, N_STBD = range(STATE_SIZE)
"""Indices into the vehicle state."""

NO_FAILURES = (ShaftFailure.NONE, ShaftFailure.NONE)


@dataclass(frozen=True)
class VehicleParams:
    """Surge parameters and the two shafts [port, starboard]."""

    surge: SurgeParams = field(default_factory=SurgeParams)
    port: ShaftParams = PORT
    starboard: ShaftParams = STARBOARD

    @property
    def shafts(self) -> tuple[ShaftParams, ShaftParams]:
        return self.port, self.starboard


def initial_state(x: float = 0.0, u_r: float = 0.0, thrust: float = 0.0,
                  shaft_speeds: ArrayLike = (0.0, 0.0)) -> np.ndarray:
    """A state vector [X, u_r, F, n_port, n_stbd] (defaults: at rest in still water)."""
    n = finite("shaft_speeds", shaft_speeds, last_dim=2)
    return np.array([finite_float("x", x), finite_float("u_r", u_r),
                     finite_float("thrust", thrust), n[0], n[1]])


def holding_state(u_c: float, params: VehicleParams | None = None,
                  x: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(state, voltages) holding station at ``x`` in a steady current ``u_c`` (m/s):
    both shafts at :func:`plant.surge.holding_speed`, each fed the voltage that holds it."""
    params = VehicleParams() if params is None else params
    hp = surge.holding_point(u_c, params.surge)
    volts = np.array([float(propulsion.voltage_for_speed(hp.n_rps, s)) for s in params.shafts])
    return initial_state(x, hp.u_r, hp.thrust, (hp.n_rps, hp.n_rps)), volts


def shaft_targets(voltages: ArrayLike, params: VehicleParams,
                  failures: Failures = NO_FAILURES) -> np.ndarray:
    """Steady shaft speeds n_ss (..., 2) rev/s the held ``voltages`` (..., 2) drive toward."""
    v = np.asarray(voltages, dtype=float)
    per_shaft = v.tolist() if v.shape == (2,) else [v[..., i] for i in range(2)]  # one
    return np.stack([propulsion.steady_shaft_speed(x, s, f)  # vehicle: plain floats
                     for x, s, f in zip(per_shaft, params.shafts, failures, strict=True)],
                    axis=-1)


def _prm(params: VehicleParams) -> tuple[float, ...]:
    """The kernel's parameter tuple (plant.vehicle_kernel._rates5)."""
    sp = params.surge
    return (sp.alpha, sp.beta, sp.gamma, sp.astern_efficiency, sp.tau, sp.mismatch_gain,
            params.port.time_constant_s, params.starboard.time_constant_s)


def _rows(batch: tuple[int, ...], a: np.ndarray, width: int) -> np.ndarray:
    """``a`` (..., width) broadcast to ``batch`` + (width,), as contiguous rows."""
    if a.shape != batch + (width,):
        a = np.broadcast_to(a, batch + (width,))
    return np.ascontiguousarray(a).reshape(-1, width)


def derivative(state: ArrayLike, voltages: ArrayLike, u_f: ArrayLike, du_f_dt: ArrayLike,
               params: VehicleParams, failures: Failures = NO_FAILURES,
               factors: np.ndarray | None = None) -> np.ndarray:
    """d/dt of the vehicle state (..., 5) for held ``voltages`` (..., 2) V, water velocity
    ``u_f`` (m/s) and acceleration ``du_f_dt`` (m/s^2) along the hull. ``factors`` are the
    per-shaft thrust factors (default from ``failures``)."""
    if factors is None:
        factors = propulsion.thrust_factors(failures)
    y = np.asarray(state, dtype=float)
    n_ss = shaft_targets(voltages, params, failures)
    uf, af = np.asarray(u_f, dtype=float), np.asarray(du_f_dt, dtype=float)
    batch = np.broadcast_shapes(y.shape[:-1], n_ss.shape[:-1], np.shape(factors)[:-1],
                                uf.shape, af.shape)
    from plant.vehicle_kernel import rates_all  # numba's import on first use only

    out = np.empty((math.prod(batch), STATE_SIZE))
    rates_all(_rows(batch, y, STATE_SIZE), _rows(batch, n_ss, 2),
               _rows(batch, np.asarray(factors, dtype=float), 2),
               np.broadcast_to(uf, batch).reshape(-1), np.broadcast_to(af, batch).reshape(-1),
               _prm(params), out)
    return out.reshape(batch + (STATE_SIZE,))


def step(state: ArrayLike, voltages: ArrayLike, t: float, dt: float,
         disturbance: Disturbance | None = None, params: VehicleParams | None = None,
         failures: Failures = NO_FAILURES, thrust_loss: ArrayLike = (0.0, 0.0),
         substeps: int = 10) -> np.ndarray:
    """Advance the vehicle state (..., 5) from ``t`` over ``dt`` (s) with ``voltages``
    (..., 2) V [port, starboard] held. ``disturbance(t) -> (u_f, du_f_dt)`` is sampled at
    every RK4 stage (``substeps`` steps of dt/substeps: at each step's start, middle and
    end, :func:`plant.integrate.stage_times`); ``failures`` / ``thrust_loss`` are per shaft
    [port, starboard]. Voltages beyond the drive limit saturate (see
    :func:`plant.propulsion.is_saturated`); NaN/inf anywhere, a wrong shape or dt <= 0
    raise ValueError naming the argument. The arithmetic is
    :func:`plant.integrate.integrate_fixed`'s, compiled
    (:func:`plant.vehicle_kernel.rk4_all`)."""
    params = VehicleParams() if params is None else params
    disturbance = surge.still_water if disturbance is None else disturbance
    y0 = finite("state", state, last_dim=STATE_SIZE)
    v = finite("voltages", voltages, last_dim=2)
    t = finite_float("t", t)
    finite_float("dt", dt, positive=True)
    h, times = stage_times(t, dt, substeps)
    failures = tuple(propulsion.as_failure("failures", f) for f in failures)
    factors = propulsion.thrust_factors(failures, thrust_loss)
    n_ss = shaft_targets(v, params, failures)  # voltage held: constant over the step
    water = [surge._sample(disturbance, tt) for tt in times]
    batch = np.broadcast_shapes(y0.shape[:-1], n_ss.shape[:-1], factors.shape[:-1],
                                *(np.shape(x) for w in water for x in w if type(x) is not float))
    uf = np.empty((len(times),) + batch)
    af = np.empty((len(times),) + batch)
    for j, (u_j, a_j) in enumerate(water):
        uf[j], af[j] = u_j, a_j
    from plant.vehicle_kernel import rk4_all

    out = np.empty((math.prod(batch), STATE_SIZE))
    rk4_all(_rows(batch, y0, STATE_SIZE), _rows(batch, n_ss, 2), _rows(batch, factors, 2),
             uf.reshape(len(times), -1), af.reshape(len(times), -1), h, _prm(params), out)
    return out.reshape(batch + (STATE_SIZE,))


def ground_velocity(state: ArrayLike, u_f: ArrayLike) -> np.ndarray:
    """Velocity over the ground dX/dt = u_r + u_f (m/s), what the DVL measures."""
    y = np.asarray(state, dtype=float)
    return y[..., U_R] + np.asarray(u_f, dtype=float)
