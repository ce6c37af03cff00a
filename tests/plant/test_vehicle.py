"""Full longitudinal vehicle: surge + two shafts driven by motor voltages."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant import propulsion as pr
from plant import surge
from plant import vehicle as ve
from plant.propulsion import ShaftFailure

T = 0.125
P = ve.VehicleParams()


def run(state, volts, seconds, disturbance=None, params=P, **kw):
    y = np.asarray(state, dtype=float)
    for k in range(int(round(seconds / T))):
        y = ve.step(y, volts, k * T, T, disturbance, params, **kw)
    return y


def test_full_voltage_shaft_speeds_and_steady_speed():
    y = run(ve.initial_state(), [24.0, 24.0], 40.0)
    assert y[ve.N_PORT] == pytest.approx(10.0, abs=1e-6)
    assert y[ve.N_STBD] == pytest.approx(8.5, abs=1e-6)
    assert y[ve.U_R] == pytest.approx(float(surge.steady_state_speed([10.0, 8.5])), rel=1e-4)


def test_holds_station_in_minus_0p1_current():
    state, volts = ve.holding_state(-0.1)
    n_hold = surge.holding_point(-0.1).n_rps  # the surge model's own equilibrium
    assert state[ve.N_PORT] == state[ve.N_STBD] == pytest.approx(n_hold, rel=1e-12)
    assert volts[1] > volts[0]  # starboard needs more voltage for the same revolutions
    y = run(state, volts, 60.0, surge.steady_current(-0.1))
    assert abs(y[ve.X]) < 1e-8
    # without thrust the same vehicle drifts off with the current
    y0 = run(ve.initial_state(), [0.0, 0.0], 20.0, surge.steady_current(-0.1))
    assert y0[ve.X] == pytest.approx(-2.0, abs=1e-9)


def test_free_drift_follows_wave_and_relative_speed_decays():
    neutral = ve.VehicleParams(surge=surge.SurgeParams(net_buoyancy_n=0.0))
    w = 2 * math.pi / 7.0

    def d(t):
        return 0.25 * math.sin(w * t), 0.25 * w * math.cos(w * t)

    y = run(ve.initial_state(u_r=0.4), [0.0, 0.0], 56.0, d, neutral)
    u_a = 0.4 / (1 + 2.5412 * 0.4 * 56.0)
    assert y[ve.U_R] == pytest.approx(u_a, rel=1e-6)
    assert y[ve.X] == pytest.approx(math.log(1 + 2.5412 * 0.4 * 56.0) / 2.5412, rel=1e-6)


def test_stopped_shaft_halves_the_input_gain():
    # equal shaft speeds, voltages from each shaft's own map
    n = 6.0
    volts = [float(pr.voltage_for_speed(n, s)) for s in P.shafts]
    state = ve.initial_state(shaft_speeds=(n, n))
    healthy = ve.derivative(state, volts, 0.0, 0.0, P)
    failed = ve.derivative(state, volts, 0.0, 0.0, P, (ShaftFailure.NONE, ShaftFailure.STOPPED))
    assert failed[ve.F] == pytest.approx(0.5 * healthy[ve.F])
    # the stopped shaft spins down, the healthy one holds
    y = run(state, volts, 5.0, failures=(ShaftFailure.NONE, ShaftFailure.STOPPED))
    assert y[ve.N_PORT] == pytest.approx(n, abs=1e-9) and abs(y[ve.N_STBD]) < 1e-9
    # steady: F equals the single shaft's thrust at the reached speed
    y = run(y, volts, 60.0, failures=(ShaftFailure.NONE, ShaftFailure.STOPPED))
    assert y[ve.U_R] == pytest.approx(
        float(surge.steady_state_speed([n, 0.0])), rel=1e-4)
    assert y[ve.F] == pytest.approx(P.surge.beta / 2 * n * n + P.surge.gamma / 2 * n * y[ve.U_R],
                                    rel=1e-4)


def test_freewheel_spins_faster_with_no_thrust():
    fw = (ShaftFailure.FREEWHEEL, ShaftFailure.FREEWHEEL)
    y = run(ve.initial_state(u_r=0.5), [24.0, 24.0], 20.0, failures=fw)
    assert y[ve.N_PORT] > 10.0 and y[ve.N_STBD] > 8.5
    assert abs(y[ve.F]) < 1e-12 and 0 < y[ve.U_R] < 0.5 / (1 + 2.5412 * 0.5 * 20.0) * 1.0001


def test_astern_slower_than_ahead():
    ahead = run(ve.initial_state(), [15.0, 15.0], 40.0)
    astern = run(ve.initial_state(), [-15.0, -15.0], 40.0)
    np.testing.assert_allclose(astern[3:], -ahead[3:], rtol=1e-9)  # same shaft speeds
    assert 0 < -astern[ve.U_R] < ahead[ve.U_R]


def test_batch_with_per_member_disturbance():
    states = np.zeros((4, 5))
    volts = np.array([[24.0, 24.0], [10.0, 12.0], [-8.0, 0.0], [0.0, 0.0]])
    currents = np.array([0.0, -0.1, 0.2, 0.3])

    def d(t):
        return currents, np.zeros(4)

    batch = run(states, volts, 3.0, d)
    for i in range(4):
        single = run(states[i], volts[i], 3.0, surge.steady_current(currents[i]))
        np.testing.assert_allclose(batch[i], single, rtol=1e-13, atol=1e-15)


def test_rk4_80hz_matches_solve_ivp():
    w = 2 * math.pi / 5.0

    def d(t):
        return -0.1 + 0.3 * math.sin(w * t), 0.3 * w * math.cos(w * t)

    volts = np.array([18.0, 20.0])

    def f(t, y):
        u, a = d(t)
        return ve.derivative(y, volts, u, a, P)

    y0 = ve.initial_state(u_r=-0.1)
    ref = solve_ivp(f, (0, 20.0), y0, method="DOP853", rtol=1e-11, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(run(y0, volts, 20.0, d), ref, atol=1e-6)
    coarse = run(y0, volts, 20.0, d, substeps=1)  # 8 Hz RK4 is visibly worse
    assert np.max(np.abs(coarse - ref)) > 10 * np.max(np.abs(run(y0, volts, 20.0, d) - ref))


@pytest.mark.parametrize("kwargs,match", [
    ({"voltages": [float("nan"), 0.0]}, "voltages"),
    ({"voltages": [1.0, 2.0, 3.0]}, "voltages"),
    ({"state": np.zeros(3)}, "state"),
    ({"state": [0, 0, float("nan"), 0, 0]}, "state"),
    ({"dt": -0.1}, "dt"),
    ({"dt": 0.0}, "dt"),
    ({"failures": ("none", "broken")}, "failures"),
    ({"failures": ("none",)}, "failures"),
    ({"thrust_loss": (0.0, -0.1)}, "thrust_loss"),
])
def test_bad_input_raises(kwargs, match):
    args = {"state": np.zeros(5), "voltages": [1.0, 1.0], "t": 0.0, "dt": T}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ve.step(**args)
