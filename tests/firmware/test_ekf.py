"""Asynchronous EKF of the DCC on synthetic data from the firmware's own model."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_sim.control.ar import ARModel, fit_ar, simulate_ar
from firmware_sim.control.ekf import CHANNELS, BatchSurgeEKF, EKFDesign, SurgeEKF
from firmware_sim.control.linear_dcc import adv_to_propeller, smc_gain
from firmware_sim.control.smc import SlidingModeController
from firmware_sim.model import SurgeModel

MODEL = SurgeModel()
T = MODEL.params.T


def wave_uf(n: int, seed: int) -> np.ndarray:
    """Narrow-band water velocity near 0.12 Hz, std ~3 cm/s, in a -0.1 m/s current."""
    r, w = 0.99, 2 * np.pi * 0.12 * T
    a = np.array([2 * r * np.cos(w), -r * r])
    m = ARModel(a, innovation_var=1.0, mean=0.0)
    d = simulate_ar(m, n, np.random.default_rng(seed))
    return -0.1 + 0.03 * d / np.std(d)


UF = wave_uf(4000, 11)
AR4 = fit_ar(UF[:2000], 4)


def arrivals(k: int) -> tuple[bool, bool, bool]:
    """Which channels updated at tick k (t = (k+1) T): nav 8 Hz, ADV 6 Hz, DVL 2 Hz."""
    t = (k + 1) * T
    return True, int(t * 6 + 1e-9) != int((t - T) * 6 + 1e-9), k % 4 == 3


def closed_loop(design: EKFDesign, ticks: int, adv_noise=0.01, seed=1, X0_true=0.3, uf=UF):
    """SMC on EKF estimates, truth from the design model at 80 Hz; returns logs."""
    ekf = SurgeEKF(design, X0=0.0)
    ctrl = SlidingModeController(model=MODEL)
    x0, n = MODEL.holding_point(-0.1)
    x = x0.copy()
    x[0] = X0_true
    rng = np.random.default_rng(seed)
    est, true, ns, chans = [], [], [], []
    for k in range(ticks):
        for _ in range(10):
            x = MODEL.euler_step(x, n, uf[k], T / 10)
        nav, adv, dvl = arrivals(k)
        noise = rng.normal(size=3)
        z = {"x": x[0] + 0.01 * noise[0]}
        if adv:
            z["u_r"] = x[1] + adv_noise * noise[1]
        if dvl:
            z["u_g"] = x[1] + uf[k] + 0.003 * noise[2]
        e = ekf.step(n, z)
        n = ctrl.step(*e)
        est.append(e)
        true.append((x[0], x[1], x[2], uf[k]))
        ns.append(n)
        chans.append(ekf.last_channels)
    return ekf, np.array(est), np.array(true), np.array(ns), chans


def test_converges_on_model_data_with_asynchronous_channels():
    ekf, est, true, _, chans = closed_loop(EKFDesign(MODEL, AR4), 1200)
    err = est - true
    assert abs(err[0, 0]) < 0.03  # the 0.3 m initial error is fused away at the first nav fix
    early = np.sqrt(np.mean(err[:40, 3] ** 2))
    rms = np.sqrt(np.mean(err[240:] ** 2, axis=0))  # after 30 s
    assert rms[0] < 0.012  # X, m (nav noise 1 cm)
    assert rms[1] < 0.008  # u_r, m/s (ADV noise 1 cm/s)
    assert rms[2] < 0.01  # F, m/s^2
    assert rms[3] < 0.012  # u_f, m/s (std of u_f itself is 3 cm/s)
    assert rms[3] < 0.4 * np.std(true[240:, 3])
    assert rms[3] < early
    n_adv = sum(arrivals(k)[1] for k in range(1200))
    assert ekf.fused_counts == {"x": 1200, "u_r": n_adv, "u_g": 300}
    assert n_adv == 900
    # the measurement model switches each tick to exactly the channels that arrived
    for k in range(24):
        nav, adv, dvl = arrivals(k)
        want = tuple(c for c, on in zip(CHANNELS, (nav, adv, dvl), strict=True) if on)
        assert chans[k] == want


def test_zero_order_held_stream_with_stamps_fuses_each_sample_once():
    """The data-acquisition process repeats the last value; stamps keep the filter honest."""
    d = EKFDesign(MODEL, AR4)
    fresh, held = SurgeEKF(d), SurgeEKF(d)
    naive = SurgeEKF(d)
    rng = np.random.default_rng(7)
    last: dict[str, tuple[float, float]] = {}  # channel -> (held value, its sample time)
    n = 1.0
    stale = 0
    for k in range(400):
        t = (k + 1) * T
        z_new = {}
        for c, on in zip(CHANNELS, arrivals(k), strict=True):
            if on:
                last[c] = (float(rng.normal(0.0, 0.05)), t)
                z_new[c] = last[c][0]
            elif c in last:
                stale += 1
        z_held = {c: v for c, (v, _) in last.items()}
        stamps = {c: s for c, (_, s) in last.items()}
        a = fresh.step(n, z_new)
        b = held.step(n, z_held, stamps=stamps)
        naive.step(n, z_held)
        assert a == b
        np.testing.assert_array_equal(fresh.P, held.P)
    assert held.fused_counts == fresh.fused_counts
    assert sum(held.stale_dropped.values()) == stale
    # fusing the held values as if new (no stamps) gives a different, overconfident filter
    assert naive.fused_counts["u_g"] == 397 > fresh.fused_counts["u_g"] == 100
    assert naive.P[3, 3] < fresh.P[3, 3]


def test_tick_without_measurements_is_pure_prediction():
    d = EKFDesign(MODEL, AR4)
    ekf = SurgeEKF(d)
    ekf.step(1.0, {"x": 0.05, "u_r": 0.1, "u_g": 0.0})
    x_prev = ekf.x
    ekf.step(1.2, {})
    np.testing.assert_allclose(ekf.x, d.f(x_prev, 1.2), atol=1e-15)
    assert ekf.last_channels == ()


def test_r_adv_100_attenuates_adv_noise_in_propeller_command():
    """ADV-noise part of n_cmd (same run with and without ADV noise) shrinks at R_ADV = 100."""
    share = {}
    for r_adv in (10.0, 100.0):
        d = EKFDesign(MODEL, AR4, r_adv=r_adv)
        _, _, true_n, n_noisy, _ = closed_loop(d, 1600, adv_noise=0.02, seed=3)
        _, _, true_c, n_clean, _ = closed_loop(d, 1600, adv_noise=0.0, seed=3)
        share[r_adv] = np.std(n_noisy[400:] - n_clean[400:])
        pos = (np.std(true_n[400:, 0]), np.std(true_c[400:, 0]))
        assert pos[0] < 2.0 * pos[1]
    assert share[100.0] < 0.7 * share[10.0]


def test_linear_adv_to_propeller_gain_lower_at_r_adv_100_above_0p1_hz():
    """Figs 6.11-6.12: the ADV -> propeller transfer is attenuated by R_ADV = 100."""
    ctrl = SlidingModeController(model=MODEL)
    f = np.linspace(0.1, 3.9, 200)
    g10 = np.abs(adv_to_propeller(EKFDesign(MODEL, AR4, r_adv=10.0), ctrl, -0.1, f))
    g100 = np.abs(adv_to_propeller(EKFDesign(MODEL, AR4, r_adv=100.0), ctrl, -0.1, f))
    assert np.all(g100 < g10)
    assert np.max(g100) < 0.5 * np.max(g10)
    g = smc_gain(ctrl, -0.1)
    assert g[0] < 0  # position error ahead -> less propeller (astern-going)
    with pytest.raises(ValueError, match="freqs_hz"):
        adv_to_propeller(EKFDesign(MODEL, AR4), ctrl, -0.1, [5.0])


def test_linear_dcc_predicts_adv_noise_share_of_nonlinear_loop_in_still_water():
    """About holding station (steady current, small ADV noise) the LTI model of the
    asynchronous loop (rate-equivalent R) predicts the simulated propeller noise share."""
    ctrl = SlidingModeController(model=MODEL)
    still = np.full(UF.size, -0.1)
    f = (np.arange(4000) + 0.5) / 4000 * (0.5 / T)
    for r_adv in (10.0, 100.0):
        d = EKFDesign(MODEL, AR4, r_adv=r_adv)
        a = 5e-4  # m/s: small enough to stay linear
        _, _, _, n1, _ = closed_loop(d, 1600, adv_noise=a, seed=3, X0_true=0.0, uf=still)
        _, _, _, n0, _ = closed_loop(d, 1600, adv_noise=0.0, seed=3, X0_true=0.0, uf=still)
        simulated = np.std(n1[400:] - n0[400:])
        # ADV samples at 6 Hz: white noise of variance a^2 per sample -> a^2 * 8/6 per tick
        gain = adv_to_propeller(d, ctrl, -0.1, f)
        predicted = np.sqrt(a * a * 8.0 / 6.0 * np.mean(np.abs(gain) ** 2))
        assert simulated == pytest.approx(predicted, rel=0.25)


def test_batch_filter_equals_filterpy_path():
    d = EKFDesign(MODEL, AR4, r_adv=30.0)
    B = 6
    rng = np.random.default_rng(21)
    X0 = rng.normal(0.0, 0.5, B)
    batch = BatchSurgeEKF(d, B, X0=X0)
    singles = [SurgeEKF(d, X0=float(v)) for v in X0]
    for step in range(300):
        n = rng.normal(1.0, 3.0, B)
        z = {
            "x": rng.normal(0.0, 0.3, B),
            "u_r": rng.normal(0.1, 0.1, B),
            "u_g": rng.normal(0.0, 0.1, B),
        }
        mask = {c: rng.random(B) < p for c, p in zip(CHANNELS, (0.9, 0.6, 0.3), strict=True)}
        if step % 3 == 0:  # lock-step ticks: channels present for every run, no mask
            z = {c: v for c, v in z.items() if mask[c][0]}
            mask = {c: np.full(B, c in z) for c in CHANNELS}
            out_b = batch.step(n, z)
        else:
            out_b = batch.step(n, z, mask)
        for i, f in enumerate(singles):
            zi = {c: float(z[c][i]) for c in CHANNELS if mask[c][i]}
            out_s = f.step(float(n[i]), zi)
            np.testing.assert_allclose([o[i] for o in out_b], out_s, rtol=0, atol=1e-9)
    for i, f in enumerate(singles):
        np.testing.assert_allclose(batch.x[i], f.x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(batch.P[i], f.P, rtol=0, atol=1e-9)
        for c in CHANNELS:
            assert batch.fused_counts[c][i] == f.fused_counts[c]


def test_bad_inputs_raise_naming_them():
    with pytest.raises(ValueError, match="r_adv"):
        EKFDesign(MODEL, AR4, r_adv=0.0)
    with pytest.raises(ValueError, match="r_adv"):
        EKFDesign(MODEL, AR4, r_adv=float("nan"))
    with pytest.raises(ValueError, match="stable"):
        EKFDesign(MODEL, ARModel(np.array([1.5]), 1.0))
    ekf = SurgeEKF(EKFDesign(MODEL, AR4))
    with pytest.raises(ValueError, match="adv"):
        ekf.step(0.0, {"adv": 0.1})
    with pytest.raises(ValueError, match="u_r"):
        ekf.step(0.0, {"u_r": float("nan")})
    with pytest.raises(ValueError, match="n_cmd"):
        ekf.step(float("inf"), {})
    with pytest.raises(ValueError, match="u_g"):
        ekf.step(0.0, {"u_g": 0.0}, stamps={"x": 1.0})


def test_one_run_tick_on_floats_gives_the_design_model_bits():
    """SurgeEKF's per-tick prediction and Jacobian (Python floats, F rewritten in place)
    equal EKFDesign.f / F_jac (numpy) bit for bit, at zero and negative-zero speeds too."""
    d = EKFDesign(MODEL, AR4)
    kf = SurgeEKF(d).kf
    rng = np.random.default_rng(5)
    for k in range(400):
        x = rng.normal(0.0, [1.0, 0.3, 0.1, 0.05, 0.05, 0.05, 0.05])
        n = float(rng.normal(0.0, 5.0)) if k % 4 else (0.0, -0.0, 0.0, 8.0)[k // 4 % 4]
        if k % 7 == 0:
            x[1] = (0.0, -0.0)[k % 2]
        kf.x = x.reshape(-1, 1).copy()
        kf.set_jacobian(n)
        assert kf.F.tobytes() == d.F_jac(x, n).tobytes(), k
        kf.predict_x(n)
        assert kf.x.shape == (d.dim, 1)
        assert kf.x[:, 0].tobytes() == d.f(x, n).tobytes(), k
