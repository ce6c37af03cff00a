"""Design model linearisation and the chapter-V LQR baselines (Cases I and II)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from firmware_sim.control.ar import ARModel, fit_ar, simulate_ar
from firmware_sim.control.lqr import LQRARController, LQRController
from firmware_sim.model import SurgeModel

MODEL = SurgeModel()
T = MODEL.params.T
Q = np.diag([1.0, 0.0, 0.0])


def test_holding_point_is_an_equilibrium_and_matches_eq_5_14():
    x0, n0 = MODEL.holding_point(-0.1)
    p = MODEL.params
    np.testing.assert_allclose(MODEL.deriv(x0, n0, -0.1), 0.0, atol=1e-12)
    assert x0[1] == pytest.approx(0.1) and x0[2] == pytest.approx(-p.alpha * 0.01)
    assert n0 > 0  # same sign as u_r0
    x1, n1 = MODEL.holding_point(+0.2)
    np.testing.assert_allclose(MODEL.deriv(x1, n1, 0.2), 0.0, atol=1e-12)
    assert n1 < 0


def test_jacobians_match_finite_differences():
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = rng.normal(0.0, [1.0, 0.3, 0.1])
        n = rng.normal(0.0, 5.0)
        u_f = rng.normal(-0.1, 0.1)
        A, B, E = MODEL.jacobians(x, n, u_f)
        h = 1e-7
        for j in range(3):
            dx = np.zeros(3)
            dx[j] = h
            fd = (MODEL.deriv(x + dx, n, u_f) - MODEL.deriv(x - dx, n, u_f)) / (2 * h)
            np.testing.assert_allclose(A[:, j], fd, atol=1e-6)
        fd_n = (MODEL.deriv(x, n + h, u_f) - MODEL.deriv(x, n - h, u_f)) / (2 * h)
        np.testing.assert_allclose(B, fd_n, atol=1e-6)
        fd_u = (MODEL.deriv(x, n, u_f + h) - MODEL.deriv(x, n, u_f - h)) / (2 * h)
        np.testing.assert_allclose(E, fd_u, atol=1e-6)


def test_discretisations():
    lin = MODEL.linearise(-0.1, "euler")
    np.testing.assert_allclose(lin.Ad, np.eye(3) + T * lin.A)
    np.testing.assert_allclose(lin.Bd, T * lin.B)
    z = MODEL.linearise(-0.1, "zoh")
    np.testing.assert_allclose(z.Ad, scipy.linalg.expm(lin.A * T), atol=1e-12)
    np.testing.assert_allclose(z.Ad, lin.Ad, atol=0.02)  # Euler is first order in T
    with pytest.raises(ValueError, match="method"):
        MODEL.linearise(-0.1, "tustin")


@pytest.mark.parametrize("R", [1e-3, 1e-1, 10.0])
def test_lqr_gain_stabilises_discretised_loop_and_solves_the_are(R):
    c = LQRController.design(MODEL, -0.1, Q, R)
    eig = np.abs(np.linalg.eigvals(c.closed_loop_matrix()))
    assert np.all(eig < 1.0)
    A, B, S, Rm = c.lin.Ad, c.lin.Bd, c.S, np.array([[R]])
    resid = A.T @ S @ A - S - A.T @ S @ B @ np.linalg.solve(Rm + B.T @ S @ B, B.T @ S @ A) + Q
    assert np.max(np.abs(resid)) < 1e-8 * max(1.0, np.max(np.abs(S)))
    # sign: a positive position error commands less than the holding speed (astern-going)
    assert c.step(0.5, c.lin.x0[1], c.lin.x0[2]) < c.lin.n0


def wave_uf(n: int, seed: int) -> np.ndarray:
    r, w = 0.99, 2 * np.pi * 0.1 * T
    d = simulate_ar(
        ARModel(np.array([2 * r * np.cos(w), -r * r]), 1.0), n, np.random.default_rng(seed)
    )
    return -0.1 + 0.02 * d / np.std(d)


def closed_loop_std(ctrl, uf: np.ndarray, uses_uf: bool) -> tuple[float, float]:
    """Position std (m) and propeller std (rpm) on the nonlinear model at 80 Hz."""
    x, _ = MODEL.holding_point(-0.1)
    Xs, ns = [], []
    for k in range(uf.size):
        n = ctrl.step(x[0], x[1], x[2], uf[k]) if uses_uf else ctrl.step(x[0], x[1], x[2])
        for _ in range(10):
            x = MODEL.euler_step(x, n, uf[k], T / 10)
        Xs.append(x[0])
        ns.append(n)
    return float(np.std(Xs[400:])), float(60 * np.std(ns[400:]))


@pytest.mark.parametrize("R", [1e-3, 1e-2])
def test_lqr_ar_beats_lqr_at_equal_control_weight(R):
    uf = wave_uf(5000, 2)
    ar6 = fit_ar(uf[:2500], 6)  # the AR model is fitted on a different stretch of the record
    a = LQRController.design(MODEL, -0.1, Q, R, n_max_rpm=None)
    b = LQRARController.design(ar6, MODEL, -0.1, Q, R, n_max_rpm=None)
    assert np.all(np.abs(np.linalg.eigvals(b.closed_loop_matrix())) < 1.0)
    sa, _ = closed_loop_std(a, uf[2500:], False)
    sb, _ = closed_loop_std(b, uf[2500:], True)
    assert sb < 0.7 * sa


def test_lqr_ar_estimator_tracks_measured_disturbance_and_batches():
    uf = wave_uf(800, 5)
    ar = fit_ar(uf, 4)
    b = LQRARController.design(ar, MODEL, -0.1, Q, 1e-2)
    x0 = b.lin.x0
    outs = [b.step(0.0, x0[1], x0[2], u) for u in uf[:400]]
    # with near-noise-free measurements z_hat[0] follows u_f - u_c, z_hat[1] the previous one
    assert b.z_hat[0] == pytest.approx(uf[399] + 0.1, abs=1e-4)
    assert b.z_hat[1] == pytest.approx(uf[398] + 0.1, abs=1e-3)
    batch = LQRARController.design(ar, MODEL, -0.1, Q, 1e-2)
    X = np.zeros(3)
    outs_b = [batch.step(X, x0[1], x0[2], np.full(3, u)) for u in uf[:400]]
    np.testing.assert_allclose(np.array(outs_b)[:, 1], outs, atol=1e-12)


def test_saturation_flag_and_bad_weights():
    c = LQRController.design(MODEL, -0.1, Q, 1e-3)
    n = c.step(np.array([0.0, 50.0]), 0.1, 0.0254)
    assert c.last_saturated.tolist() == [False, True]
    assert abs(n[1]) == pytest.approx(800.0 / 60.0)
    with pytest.raises(ValueError, match="R"):
        LQRController.design(MODEL, -0.1, Q, 0.0)
    with pytest.raises(ValueError, match="Q"):
        LQRController.design(MODEL, -0.1, np.eye(2), 1.0)
    with pytest.raises(ValueError, match="Q"):
        LQRController.design(MODEL, -0.1, np.diag([np.nan, 0, 0]), 1.0)
    with pytest.raises(ValueError, match="n_max_rpm"):
        LQRController.design(MODEL, -0.1, Q, 1.0, n_max_rpm=-1.0)
    with pytest.raises(ValueError, match="stable"):
        LQRARController.design(ARModel(np.array([1.2]), 1.0), MODEL)
    with pytest.raises(ValueError, match="u_f"):
        LQRARController.design(fit_ar(wave_uf(400, 1), 2), MODEL).step(0, 0, 0, np.nan)
