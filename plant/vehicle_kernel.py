"""The compiled integrator of :mod:`plant.vehicle` (numba, cached on disk): one vehicle
state at a time, element by element, for every row of a batch.

The surge terms are :mod:`plant.surge`'s own functions (the ones numpy runs for batches),
compiled here; the RK4 arithmetic is :func:`plant.integrate.rk4_step`'s, operation for
operation, on the water sampled at :func:`plant.integrate.stage_times`: the results are
the interpreted integration's bit for bit (tests/plant/test_vehicle_kernel.py). Imported
on first use, so that only the processes that step a vehicle import numba.
"""

from __future__ import annotations

import numba

from plant import surge

_thrust1 = numba.njit(cache=True)(surge.thrust_drive)
_drag1 = numba.njit(cache=True)(surge.drag_rate)
_lag1 = numba.njit(cache=True)(surge.lag_rate)


@numba.njit(cache=True)
def _rates5(u_r, big_f, n0, n1, nss0, nss1, f0, f1, u_f, du_f_dt, prm):
    """d/dt of one vehicle state [X, u_r, F, n_port, n_stbd] (the X entry is not needed:
    nothing depends on it): plant.surge's terms (the thrust drive of each shaft, the
    drag and lag rates) and the shaft lag toward n_ss. ``prm``: (alpha, beta,
    gamma, astern efficiency, tau, k_b, port and starboard shaft time constants)."""
    alpha, beta, gamma, astern, tau, k_b, tc0, tc1 = prm
    thrust = (_thrust1(n0, u_r, f0, beta, gamma, astern)
              + _thrust1(n1, u_r, f1, beta, gamma, astern))
    return (u_r + u_f, _drag1(u_r, big_f, du_f_dt, alpha, k_b),
            _lag1(thrust, big_f, tau), (nss0 - n0) / tc0, (nss1 - n1) / tc1)


@numba.njit(cache=True)
def rates_all(y, nss, fac, u_f, du_f_dt, prm, out):
    """d/dt (B, 5) into ``out`` of each row of ``y`` (B, 5), with its shafts' steady
    speeds ``nss`` and thrust factors ``fac`` (B, 2) and its water ``u_f``, ``du_f_dt``
    (B,)."""
    for b in range(y.shape[0]):
        out[b, 0], out[b, 1], out[b, 2], out[b, 3], out[b, 4] = _rates5(
            y[b, 1], y[b, 2], y[b, 3], y[b, 4], nss[b, 0], nss[b, 1], fac[b, 0], fac[b, 1],
            u_f[b], du_f_dt[b], prm)


@numba.njit(cache=True)
def rk4_all(y, nss, fac, u_f, du_f_dt, h, prm, out):
    """Classical RK4 (:func:`plant.integrate.rk4_step`'s arithmetic, element by element)
    over ``u_f.shape[0] // 3`` steps of ``h`` s for each row of ``y`` (B, 5); the water
    ``u_f``, ``du_f_dt`` (3 * steps, B) at each step's start, middle and end."""
    h2, h6 = 0.5 * h, h / 6.0
    for b in range(y.shape[0]):
        x, u, big_f, n0, n1 = y[b, 0], y[b, 1], y[b, 2], y[b, 3], y[b, 4]
        s0, s1, f0, f1 = nss[b, 0], nss[b, 1], fac[b, 0], fac[b, 1]
        for i in range(u_f.shape[0] // 3):
            j = 3 * i
            a0, a1, a2, a3, a4 = _rates5(u, big_f, n0, n1, s0, s1, f0, f1,
                                         u_f[j, b], du_f_dt[j, b], prm)
            b0, b1, b2, b3, b4 = _rates5(u + h2 * a1, big_f + h2 * a2, n0 + h2 * a3,
                                         n1 + h2 * a4, s0, s1, f0, f1,
                                         u_f[j + 1, b], du_f_dt[j + 1, b], prm)
            c0, c1, c2, c3, c4 = _rates5(u + h2 * b1, big_f + h2 * b2, n0 + h2 * b3,
                                         n1 + h2 * b4, s0, s1, f0, f1,
                                         u_f[j + 1, b], du_f_dt[j + 1, b], prm)
            d0, d1, d2, d3, d4 = _rates5(u + h * c1, big_f + h * c2, n0 + h * c3,
                                         n1 + h * c4, s0, s1, f0, f1,
                                         u_f[j + 2, b], du_f_dt[j + 2, b], prm)
            x = x + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
            u = u + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            big_f = big_f + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
            n0 = n0 + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
            n1 = n1 + h6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
        out[b, 0], out[b, 1], out[b, 2], out[b, 3], out[b, 4] = x, u, big_f, n0, n1
