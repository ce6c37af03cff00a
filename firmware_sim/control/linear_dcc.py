"""Linear analysis of the DCC about holding station (dissertation VI.P, Figs 6.11-6.12).

"Using linear design techniques, the combined controller filter transfer function from ADV
input to propeller output was formed. By adjusting the level of the measurement noise
parameters, attenuation of the noise into the control system was accomplished."

The loop is linearised about holding station in the steady current u_c:

* plant: the design model, Euler-discretised at T (firmware_sim.model.linearise);
* estimator: the EKF with its steady-state gain. The asynchronous schedule is replaced by
  a time-invariant equivalent in which every channel is fused each tick with its variance
  scaled by control_rate / channel_rate (the same information per second; an
  approximation, exact only for the 8 Hz channel);
* controller: the SMC's local gain d n / d [X, u_r, F, u_f] at the holding point (central
  differences of SlidingModeController.step, inside the boundary layer).

adv_to_propeller() returns the frequency response from an additive ADV (u_r) measurement
error to the propeller command, rev/s per m/s.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from firmware_sim.control.ekf import CHANNELS, EKFDesign
from firmware_sim.control.smc import SlidingModeController

__all__ = ["smc_gain", "dcc_loop", "adv_to_propeller", "DEFAULT_RATES_HZ"]

DEFAULT_RATES_HZ = {"x": 8.0, "u_r": 6.0, "u_g": 2.0}


def smc_gain(ctrl: SlidingModeController, u_c: float, X_d: float = 0.0) -> np.ndarray:
    """d n / d [X, u_r, F, u_f] (rev/s per m, m/s, m/s^2, m/s) at holding station in u_c."""
    x0, _ = ctrl.model.holding_point(u_c, X_d)
    base = np.array([x0[0], x0[1], x0[2], u_c])
    g = np.zeros(4)
    for j in range(4):
        h = 1e-6 * max(1.0, abs(base[j]))
        up, dn = base.copy(), base.copy()
        up[j] += h
        dn[j] -= h
        g[j] = (ctrl.step(*up, X_d=X_d) - ctrl.step(*dn, X_d=X_d)) / (2 * h)
    return g


def dcc_loop(
    design: EKFDesign,
    ctrl: SlidingModeController,
    u_c: float,
    rates_hz: dict[str, float] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closed-loop state space (A, B, C, D) from ADV error (m/s) to propeller (rev/s).

    State: [plant deviation (3), estimator prior deviation (dim)].
    """
    rates = dict(DEFAULT_RATES_HZ if rates_hz is None else rates_hz)
    for c in CHANNELS:
        if c not in rates or not np.isfinite(rates[c]) or rates[c] <= 0:
            raise ValueError(f"rates_hz[{c!r}] must be a positive rate in Hz")
    T = design.model.params.T
    lin = design.model.linearise(u_c)
    x_est0 = design.x0()
    x_est0[:3] = lin.x0
    x_est0[3] = u_c - design.ar.mean
    Fj = design.F_jac(x_est0, lin.n0)
    h = 1e-6
    Bn = (design.f(x_est0, lin.n0 + h) - design.f(x_est0, lin.n0 - h)) / (2 * h)
    H = np.stack([design.h_row(c) for c in CHANNELS])
    R = np.diag([design.r_of(c) / (T * rates[c]) for c in CHANNELS])
    P = scipy.linalg.solve_discrete_are(Fj.T, H.T, design.Q(), R)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    g = smc_gain(ctrl, u_c)
    S = np.zeros((4, design.dim))
    S[0, 0], S[1, 1], S[2, 2], S[3, 3] = 1.0, 1.0, 1.0, 1.0
    gS = g @ S  # (dim,)
    Hp = np.zeros((3, 3))
    Hp[0, 0], Hp[1, 1], Hp[2, 1] = 1.0, 1.0, 1.0  # u_g = u_r + u_f, u_f deviation = 0
    e_adv = np.zeros(3)
    e_adv[1] = 1.0
    n_e = design.dim
    IKH = np.eye(n_e) - K @ H
    # posterior = IKH xm + K Hp xp + K e_adv v ;  dn = gS posterior
    post_xm, post_xp, post_v = IKH, K @ Hp, K @ e_adv
    dn_xm, dn_xp, dn_v = gS @ post_xm, gS @ post_xp, gS @ post_v
    Bd = lin.Bd[:, 0]
    A = np.zeros((3 + n_e, 3 + n_e))
    A[:3, :3] = lin.Ad + np.outer(Bd, dn_xp)
    A[:3, 3:] = np.outer(Bd, dn_xm)
    A[3:, :3] = Fj @ post_xp + np.outer(Bn, dn_xp)
    A[3:, 3:] = Fj @ post_xm + np.outer(Bn, dn_xm)
    B = np.concatenate([Bd * dn_v, Fj @ post_v + Bn * dn_v])[:, None]
    C = np.concatenate([dn_xp, dn_xm])[None, :]
    D = np.array([[dn_v]])
    return A, B, C, D


def adv_to_propeller(
    design: EKFDesign,
    ctrl: SlidingModeController,
    u_c: float,
    freqs_hz: ArrayLike,
    rates_hz: dict[str, float] | None = None,
) -> np.ndarray:
    """Complex gain (rev/s per m/s) from ADV error to propeller command at freqs_hz."""
    f = np.asarray(freqs_hz, float)
    T = design.model.params.T
    if np.any(f <= 0) or np.any(f >= 0.5 / T) or not np.all(np.isfinite(f)):
        raise ValueError(f"freqs_hz must lie in (0, {0.5 / T}) Hz (below Nyquist)")
    A, B, C, D = dcc_loop(design, ctrl, u_c, rates_hz)
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        raise ValueError("the linearised DCC loop is unstable at this design")
    z = np.exp(2j * np.pi * f * T)
    eye = np.eye(A.shape[0])
    out = np.array([(C @ np.linalg.solve(zi * eye - A, B) + D)[0, 0] for zi in z])
    return out
