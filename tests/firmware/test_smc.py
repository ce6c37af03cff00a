"""SMC surge law (Case III) closed on the firmware's own design model."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_sim.control.smc import SlidingModeController, SMCParams
from firmware_sim.model import SurgeModel, SurgeModelParams, solve_thrust_equation

MODEL = SurgeModel()
T = MODEL.params.T
SUB = 10  # plant sub-steps per 8 Hz control tick (forward Euler at 80 Hz)
N_MAX = 800.0 / 60.0


def sine_uf(t, amp=0.05, f=0.1, mean=-0.1):
    """Monochromatic water velocity (m/s) and its first two time derivatives."""
    w = 2 * np.pi * f
    return (
        mean + amp * np.sin(w * t),
        amp * w * np.cos(w * t),
        -amp * w * w * np.sin(w * t),
    )


def simulate(ctrl, duration, X0=0.0, X_d=0.0, full_ff=False, amp=0.05, f=0.1):
    """Close ctrl on the design model; returns time, X, n (all per tick), saturated flags.

    Works on a batch: ctrl params may be shared, X0 may be an array.
    """
    x0, _ = MODEL.holding_point(-0.1)
    X0 = np.asarray(X0, float)
    x = np.broadcast_to(x0, X0.shape + (3,)).copy()
    x[..., 0] = X0
    ticks = int(round(duration / T))
    Xs, ns, sats = [], [], []
    for k in range(ticks):
        t = k * T
        uf, ufd, ufdd = sine_uf(t, amp, f)
        if full_ff:
            n = ctrl.step(x[..., 0], x[..., 1], x[..., 2], uf, X_d=X_d, u_f_dot=ufd, u_f_ddot=ufdd)
        else:
            n = ctrl.step(x[..., 0], x[..., 1], x[..., 2], uf, X_d=X_d)
        sats.append(np.copy(ctrl.last_saturated))
        for j in range(SUB):
            uf_j = sine_uf(t + j * T / SUB, amp, f)[0]
            x = MODEL.euler_step(x, n, uf_j, T / SUB)
        Xs.append(np.copy(x[..., 0]))
        ns.append(np.copy(n))
    return np.arange(1, ticks + 1) * T, np.array(Xs), np.array(ns), np.array(sats)


def test_positive_error_gives_astern_thrust():
    ctrl = SlidingModeController()
    assert ctrl.step(0.5, 0.0, 0.0, 0.0) < 0
    assert ctrl.step(-0.5, 0.0, 0.0, 0.0) > 0
    # also when the vehicle is already moving toward the target, a large error dominates
    assert ctrl.step(2.0, -0.05, 0.0, 0.0) < 0


def test_full_feedforward_closes_5m_to_half_metre_and_cancels_sine():
    """Case IIIa (Fig 5.24): start at 5 m, commanded 0.5 m, u_f and derivatives known.

    The full law of eq. 5.27 (thrust-reduction term kept) on its own model cancels the sine
    up to the 8 Hz zero-order hold.
    """
    ctrl = SlidingModeController(SMCParams(drop_thrust_reduction=False), MODEL)
    t, X, n, _ = simulate(ctrl, 120.0, X0=5.0, X_d=0.5, full_ff=True)
    e = X - 0.5
    assert abs(e[0]) > 4.0
    assert np.max(np.abs(e[t > 90.0])) < 5e-3
    assert np.max(np.abs(n)) * 60.0 <= 800.0 + 1e-9


def test_measured_uf_only_matches_closed_loop_transfer_and_respects_limits():
    """Only u_f fed forward: steady error amplitude = |s(s+2lam+k)/((s+k)(s+lam)^2)| * amp."""
    p = SMCParams()
    ctrl = SlidingModeController(p, MODEL)
    amp, f = 0.05, 0.1
    t, X, n, sat = simulate(ctrl, 300.0, amp=amp, f=f)
    steady = t > 150.0
    s = 2j * np.pi * f
    k = p.surface_rate(MODEL.params.beta, MODEL.params.tau)
    lam = p.lam
    predicted = amp * abs(s * (s + 2 * lam + k) / ((s + k) * (s + lam) ** 2))
    assert abs(ctrl.error_response(2 * np.pi * f)) * amp == pytest.approx(predicted, rel=1e-12)
    assert abs(ctrl.error_response(2 * np.pi * f, "u_g")) == pytest.approx(
        2 * np.pi * f * predicted / amp, rel=1e-12)
    measured = np.sqrt(2.0) * np.std(X[steady])
    assert measured == pytest.approx(predicted, rel=0.1)
    mean = np.mean(X[steady])
    assert np.max(np.abs(X[steady] - mean)) < 1.2 * predicted
    # the dropped thrust-reduction term leaves a small offset in the -0.1 m/s current
    assert abs(mean) < 0.05
    assert np.max(np.abs(n)) * 60.0 <= 800.0
    assert not sat.any()


def test_literal_sigma_dot_reading_chatters_at_8hz_while_default_does_not():
    """Documents the scaling choice: sigma' = -100 sat(sigma/1) saturates bang-bang at 8 Hz."""
    literal = SlidingModeController(SMCParams(eta=100.0, eta_acts_on="sigma_dot"), MODEL)
    default = SlidingModeController(SMCParams(eta=100.0), MODEL)
    _, _, n_lit, sat_lit = simulate(literal, 60.0)
    _, _, n_def, sat_def = simulate(default, 60.0)
    assert sat_lit[80:].mean() > 0.5
    assert np.std(n_lit[80:]) > 0.8 * N_MAX
    assert not sat_def.any()
    assert np.std(n_def[80:]) < 0.2 * N_MAX


def test_gain_labels_order_switching_authority_and_surface_rate():
    rates = [
        SMCParams(eta=g).surface_rate(MODEL.params.beta, MODEL.params.tau)
        for g in (100.0, 50.0, 25.0, 10.0)
    ]
    assert rates == sorted(rates, reverse=True)
    # the high gain stays inside the 8 Hz loop's stability limit 2/T of the discrete surface
    assert rates[0] * T < 2.0
    # eta = 100 rev^2/s^2 of n|n| is 600 rpm of switching authority, inside 800 rpm
    assert np.sqrt(100.0) * 60.0 < 800.0


def test_batch_equals_scalar_and_saturation_flag():
    ctrl = SlidingModeController()
    rng = np.random.default_rng(3)
    X = rng.normal(0.0, 3.0, 50)
    u_r = rng.normal(0.0, 0.3, 50)
    F = rng.normal(0.0, 0.1, 50)
    u_f = rng.normal(-0.1, 0.1, 50)
    nb = ctrl.step(X, u_r, F, u_f)
    sat_b = ctrl.last_saturated.copy()
    assert sat_b.any() and not sat_b.all()
    for i in range(50):
        assert ctrl.step(X[i], u_r[i], F[i], u_f[i]) == pytest.approx(nb[i], abs=1e-12)
        assert bool(ctrl.last_saturated) == sat_b[i]
    assert np.all(np.abs(nb) <= N_MAX)
    assert np.all(np.abs(nb[sat_b]) == pytest.approx(N_MAX))


def test_thrust_reduction_kept_solves_quadratic_exactly():
    rng = np.random.default_rng(5)
    p = MODEL.params
    y = rng.normal(0.0, 2.0, 200)
    u_r = rng.normal(0.0, 0.5, 200)
    n = solve_thrust_equation(y, u_r, p.beta, p.gamma)
    np.testing.assert_allclose(p.beta * n * np.abs(n) + p.gamma * np.abs(n) * u_r, y, atol=1e-12)
    assert np.all(np.sign(n) == np.sign(y))
    # In a steady current the flown law (term dropped) holds off station, the full law does not.
    offsets = {}
    for drop in (True, False):
        ctrl = SlidingModeController(SMCParams(drop_thrust_reduction=drop), MODEL)
        _, X, _, _ = simulate(ctrl, 200.0, amp=0.0)
        offsets[drop] = abs(X[-1])
    assert offsets[False] < 1e-3
    assert offsets[True] > 10 * offsets[False]


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"eta": 0.0}, "eta"),
        ({"eta": -1.0}, "eta"),
        ({"phi": 0.0}, "phi"),
        ({"phi": float("nan")}, "phi"),
        ({"lam": float("nan")}, "lam"),
        ({"n_max_rpm": -5.0}, "n_max_rpm"),
        ({"eta_acts_on": "x"}, "eta_acts_on"),
    ],
)
def test_bad_parameters_raise_naming_them(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SMCParams(**kwargs)


def test_bad_inputs_raise_naming_them():
    ctrl = SlidingModeController()
    with pytest.raises(ValueError, match="u_f"):
        ctrl.step(0.0, 0.0, 0.0, float("nan"))
    with pytest.raises(ValueError, match="X"):
        ctrl.step(np.array([0.0, np.inf]), 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="tau"):
        SurgeModelParams(tau=0.0)
    with pytest.raises(ValueError, match="alpha"):
        SurgeModelParams(alpha=float("nan"))


def test_propeller_activity_scales_as_sqrt_eta_like_table_8_1():
    """Table 8.1: sigma_n/n_max 0.27/0.19/0.13/0.083 at eta 100/50/25/10, i.e. ~ sqrt(eta)."""
    from firmware_sim.control.ar import ARModel, simulate_ar

    r, w = 0.995, 2 * np.pi * 0.08 * T
    d = simulate_ar(
        ARModel(np.array([2 * r * np.cos(w), -r * r]), 1.0), 2400, np.random.default_rng(4)
    )
    uf = -0.1 + 0.015 * d / np.std(d)
    etas = np.array([100.0, 50.0, 25.0, 10.0])
    ctrls = [SlidingModeController(SMCParams(eta=e), MODEL) for e in etas]
    x0, _ = MODEL.holding_point(-0.1)
    x = np.tile(x0, (etas.size, 1))
    ns = []
    for k in range(uf.size):
        n = np.array([c.step(*x[i], uf[k]) for i, c in enumerate(ctrls)])
        for _ in range(SUB):
            x = MODEL.euler_step(x, n, uf[k], T / SUB)
        ns.append(n)
    sn = np.std(np.array(ns)[480:], axis=0)
    ratio = sn / np.sqrt(etas)
    assert np.all(np.diff(sn) < 0)
    assert np.max(ratio) / np.min(ratio) < 1.5


@pytest.mark.parametrize("params", [SMCParams(), SMCParams(eta=10.0, lam=0.3),
                                    SMCParams(drop_thrust_reduction=False),
                                    SMCParams(eta=5.0, eta_acts_on="sigma_dot")])
def test_one_run_float_path_gives_the_array_path_bits(params):
    """One run's tick goes through Python floats (firmware_sim.model.SCALAR): every output
    and diagnostic must equal the numpy path's bit for bit (lockstep digests rely on it)."""
    rng = np.random.default_rng(8)
    X = np.concatenate([rng.normal(0.0, 3.0, 300), [0.0, -0.0, 0.0, 40.0]])
    u_r = np.concatenate([rng.normal(0.0, 0.3, 300), [0.0, -0.0, 0.1, -0.0]])
    F = np.concatenate([rng.normal(0.0, 0.1, 300), [0.0, 0.0, -0.0, 0.0]])
    u_f = np.concatenate([rng.normal(-0.1, 0.1, 300), [0.0, 0.0, -0.1, 0.0]])
    arr = SlidingModeController(params)
    nb = arr.step(X, u_r, F, u_f, 0.25)
    one = SlidingModeController(params)
    for i in range(X.size):
        n = one.step(float(X[i]), float(u_r[i]), float(F[i]), float(u_f[i]), 0.25)
        assert type(n) is float
        assert np.float64(n).tobytes() == nb[i].tobytes(), i
        assert np.float64(one.last_n_unsat).tobytes() == arr.last_n_unsat[i].tobytes(), i
        assert np.float64(one.last_sigma).tobytes() == arr.last_sigma[i].tobytes(), i
        assert one.last_saturated == arr.last_saturated[i]
    assert arr.last_saturated.any() and not arr.last_saturated.all()
