"""Surge model (eq. 2.94, Table 4.1) and the fixed-step RK4 integrator."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant import surge
from plant.integrate import integrate_fixed, rk4_step

P = surge.SurgeParams()
NEUTRAL = surge.SurgeParams(net_buoyancy_n=0.0)
T = 0.125  # control period, s


def run(state, n, seconds, disturbance=None, p=P, thrust_factor=1.0, substeps=10):
    y = np.asarray(state, dtype=float)
    for k in range(int(round(seconds / T))):
        y = surge.step(y, n, k * T, T, disturbance, p, substeps, thrust_factor)
    return y


def wave(amp=0.3, period=8.0, current=0.0):
    w = 2 * math.pi / period

    def d(t):
        return current + amp * math.sin(w * t), amp * w * math.cos(w * t)

    return d, w


def test_defaults_are_table_4_1():
    for name, b in surge.TABLE_4_1.items():
        assert getattr(P, name) == b.estimate
        assert b.lower <= b.estimate <= b.upper
    assert P.mass == 197.2
    # 8.9 N buoyant -> (rho Vol - m) = 0.9075 kg over m + A = 213.1 kg
    assert P.mismatch_gain == pytest.approx(8.9 / surge.G / (197.2 + P.added_mass))
    assert 15.0 < P.added_mass < 17.0
    assert NEUTRAL.mismatch_gain == 0.0


def test_free_drift_follows_the_water_neutral_hull():
    d, w = wave(amp=0.3, period=8.0, current=-0.1)
    y = run([0.0, 0.0, 0.0], [0.0, 0.0], 40.0, d, NEUTRAL)
    t = 40.0
    x_water = -0.1 * t + 0.3 * (1 - math.cos(w * t)) / w
    assert y[0] == pytest.approx(x_water, abs=1e-9)
    assert y[1] == pytest.approx(0.0, abs=1e-12) and y[2] == 0.0


def test_free_drift_relative_speed_decays_like_quadratic_drag():
    u0 = 0.6
    y = run([0.0, u0, 0.0], [0.0, 0.0], 10.0, surge.steady_current(0.2), NEUTRAL)
    # du/dt = alpha u^2  ->  u(t) = u0 / (1 - alpha u0 t); X = 0.2 t + ln(1 - alpha u0 t)/(-alpha)
    a = NEUTRAL.alpha
    assert y[1] == pytest.approx(u0 / (1 - a * u0 * 10.0), rel=1e-6)
    assert y[0] == pytest.approx(2.0 + math.log(1 - a * u0 * 10.0) / -a, rel=1e-6)


def test_buoyant_hull_is_excited_by_fluid_acceleration():
    d, _ = wave(amp=0.3, period=8.0)
    ys, uf = [], []
    y = np.zeros(3)
    for k in range(160):
        y = surge.step(y, [0.0, 0.0], k * T, T, d, P)
        ys.append(y[1])
        uf.append(d((k + 1) * T)[0])
    # du_r/dt = k_b du_f/dt (+ negligible drag at mm/s): a buoyant hull moves WITH the
    # fluid acceleration, u_r = k_b (u_f - u_f(0)), in phase with the water
    np.testing.assert_allclose(ys, P.mismatch_gain * np.array(uf), atol=5e-3 * P.mismatch_gain)
    assert np.max(np.abs(ys)) > 0.9 * P.mismatch_gain * 0.3


def test_steady_thrust_reaches_analytic_speed_ahead_and_astern():
    for n in (8.0, -8.0, 3.0):
        y = run([0.0, 0.0, 0.0], [n, n], 60.0)
        expect = surge.steady_state_speed([n, n])
        assert y[1] == pytest.approx(expect, rel=1e-4)
        # F settles on the thrust at that speed: sum of the per-shaft contributions
        assert y[2] == pytest.approx(surge.shaft_thrust([n, n], y[1], P).sum(), rel=1e-4)
    ahead, astern = surge.steady_state_speed([[8.0, 8.0], [-8.0, -8.0]])
    assert ahead > 0 > astern and abs(astern) < ahead


def test_astern_less_efficient_than_ahead():
    ahead = surge.shaft_thrust([6.0, 6.0], 0.0, P).sum()
    astern = surge.shaft_thrust([-6.0, -6.0], 0.0, P).sum()
    assert astern == pytest.approx(-P.astern_efficiency * ahead)
    assert P.astern_efficiency < 1.0
    sym = surge.SurgeParams(astern_efficiency=1.0)
    assert surge.steady_state_speed([-6, -6], sym) == pytest.approx(
        -surge.steady_state_speed([6, 6], sym))


def test_each_shaft_contributes_beta_over_two_and_failed_shaft_halves_thrust():
    n = 7.0
    both = surge.shaft_thrust([n, n], 0.0, P)
    assert both.sum() == pytest.approx(P.beta * n * n)  # equivalent single shaft
    one = surge.shaft_thrust([n, n], 0.0, P, thrust_factor=np.array([1.0, 0.0]))
    assert one.sum() == pytest.approx(0.5 * both.sum())
    # at any relative speed the thrust drive (dF/dt from F = 0) halves
    fixed_ur = 0.3
    d = surge.derivative([0.0, fixed_ur, 0.0], [n, n], 0.0, 0.0, P, np.array([0.0, 1.0]))
    d2 = surge.derivative([0.0, fixed_ur, 0.0], [n, n], 0.0, 0.0, P)
    assert d[2] == pytest.approx(0.5 * d2[2])


def test_holding_station_in_minus_0p1_current():
    hp = surge.holding_point(-0.1)
    assert hp.u_r == pytest.approx(0.1)
    assert hp.thrust == pytest.approx(2.5412 * 0.01)
    # closed form of the positive root of beta n^2 + gamma u_r n - F = 0
    b, g = 0.0359, -0.1796
    n = (-g * 0.1 + math.sqrt((g * 0.1) ** 2 + 4 * b * hp.thrust)) / (2 * b)
    assert hp.n_rps == pytest.approx(n)
    assert hp.n_rpm == pytest.approx(60 * hp.n_rps)
    # it is an equilibrium of the model: all derivatives vanish in the current
    d = surge.derivative([5.0, hp.u_r, hp.thrust], [hp.n_rps, hp.n_rps], -0.1, 0.0, P)
    np.testing.assert_allclose(d, 0.0, atol=1e-12)
    # and the vehicle indeed holds station over a minute
    y = run([0.0, hp.u_r, hp.thrust], [hp.n_rps] * 2, 60.0, surge.steady_current(-0.1))
    assert abs(y[0]) < 1e-9
    # the advance term costs thrust: n above the bollard value
    assert hp.n_rps > math.sqrt(hp.thrust / b)


def test_holding_sign_logic_current_from_ahead_needs_astern_thrust():
    hp = surge.holding_point(+0.1)
    assert hp.u_r < 0 and hp.thrust < 0 and hp.n_rps < 0
    assert abs(hp.n_rps) > surge.holding_speed(-0.1)  # astern is less efficient
    d = surge.derivative([0.0, hp.u_r, hp.thrust], [hp.n_rps] * 2, 0.1, 0.0, P)
    np.testing.assert_allclose(d, 0.0, atol=1e-12)
    assert surge.holding_speed(0.0) == 0.0


def test_batch_equals_individual_runs():
    d, _ = wave()
    states = np.array([[0.0, 0.0, 0.0], [1.0, 0.2, 0.05], [-2.0, -0.3, -0.1]])
    ns = np.array([[5.0, 5.0], [-4.0, 6.0], [0.0, 9.0]])
    batch = run(states, ns, 5.0, d)
    for i in range(3):
        np.testing.assert_allclose(batch[i], run(states[i], ns[i], 5.0, d), rtol=1e-14)


def test_rk4_80hz_matches_solve_ivp_in_waves():
    d, _ = wave(amp=0.4, period=6.0, current=-0.1)
    n = np.array([6.0, 5.0])

    def f(t, y):
        u_f, a_f = d(t)
        return surge.derivative(y, n, u_f, a_f, P)

    y0 = np.array([0.0, -0.2, 0.0])
    y = run(y0, n, 30.0, d)
    ref = solve_ivp(f, (0.0, 30.0), y0, method="DOP853", rtol=1e-11, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(y, ref, atol=2e-7)


def test_rk4_fourth_order_convergence():
    def f(t, y):
        return np.array([y[1], -y[0]])

    errs = []
    for sub in (5, 10, 20):
        y = integrate_fixed(f, 0.0, np.array([1.0, 0.0]), 2.0, sub)
        errs.append(abs(y[0] - math.cos(2.0)))
    rates = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.8 < r < 4.2 for r in rates), rates
    np.testing.assert_allclose(rk4_step(f, 0.0, np.array([1.0, 0.0]), 1e-3),
                               [math.cos(1e-3), -math.sin(1e-3)], atol=1e-15)


@pytest.mark.parametrize("kwargs,match", [
    ({"state": [0.0, float("nan"), 0.0]}, "state"),
    ({"state": [0.0, 0.0]}, "state"),
    ({"shaft_speeds": [float("nan"), 1.0]}, "shaft_speeds"),
    ({"shaft_speeds": [1.0]}, "shaft_speeds"),
    ({"dt": -0.125}, "dt"),
    ({"dt": float("nan")}, "dt"),
    ({"t": float("inf")}, "t"),
    ({"substeps": 0}, "substeps"),
    ({"disturbance": lambda t: (float("nan"), 0.0)}, "disturbance"),
    ({"thrust_factor": 1.5}, "thrust_factor"),
    ({"thrust_factor": [1.0, float("nan")]}, "thrust_factor"),
])
def test_bad_input_raises_naming_argument(kwargs, match):
    args = {"state": [0.0, 0.0, 0.0], "shaft_speeds": [1.0, 1.0], "t": 0.0, "dt": T,
            "disturbance": None, "p": P, "substeps": 10, "thrust_factor": 1.0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        surge.step(**args)


@pytest.mark.parametrize("field,value", [("alpha", float("nan")), ("alpha", 1.0),
                                         ("beta", 0.0), ("tau", -1.0), ("added_mass", -1.0),
                                         ("astern_efficiency", 0.0)])
def test_bad_params_raise(field, value):
    with pytest.raises(ValueError, match=field):
        surge.SurgeParams(**{field: value})


def test_bad_current_raises():
    with pytest.raises(ValueError, match="u_c"):
        surge.holding_point(float("nan"))
