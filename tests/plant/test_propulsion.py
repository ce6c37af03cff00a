"""Propulsion train: voltage -> shaft speed lag with friction, saturation, failures."""

import math

import numpy as np
import pytest

from plant import propulsion as pr
from plant.propulsion import PORT, STARBOARD, ShaftFailure
from plant.surge import SurgeParams


def test_published_full_voltage_speeds():
    # Fig. 4.9: starboard ~8.5 rps, port almost 10 rps at 24 V
    assert float(pr.steady_shaft_speed(24.0, PORT)) == pytest.approx(10.0, abs=1e-9)
    assert float(pr.steady_shaft_speed(24.0, STARBOARD)) == pytest.approx(8.5, abs=1e-9)
    # the same motor (same gain, load): the difference is friction only
    assert STARBOARD.friction_rps > PORT.friction_rps
    assert STARBOARD.gain_rps_per_volt == PORT.gain_rps_per_volt
    # the starboard train needs more voltage for the same revolutions at every speed
    n = np.linspace(0.5, 8.5, 9)
    assert np.all(pr.voltage_for_speed(n, STARBOARD) > pr.voltage_for_speed(n, PORT))


def test_steady_speed_is_the_torque_balance_and_monotone():
    v = np.linspace(-24, 24, 97)
    for s in (PORT, STARBOARD):
        n = pr.steady_shaft_speed(v, s)
        moving = n != 0
        resid = s.gain_rps_per_volt * v - n - s.load_coeff * n * np.abs(n) \
            - s.friction_rps * np.sign(n)
        np.testing.assert_allclose(resid[moving], 0.0, atol=1e-12)
        assert np.all(np.diff(n) >= 0)
        # breakaway band: friction holds the shaft below f/K volts
        assert np.all(n[np.abs(v) <= s.friction_rps / s.gain_rps_per_volt] == 0.0)
        np.testing.assert_allclose(pr.voltage_for_speed(n[moving], s), v[moving], rtol=1e-12)
        # antisymmetric
        np.testing.assert_allclose(n, -n[::-1])


def test_first_order_lag_time_constant():
    n = pr.shaft_step(0.0, 24.0, PORT.time_constant_s, PORT)
    assert float(n) == pytest.approx(10.0 * (1 - math.exp(-1.0)))
    assert float(pr.shaft_derivative(0.0, 24.0, PORT)) == pytest.approx(10.0 / 0.2)


def test_saturation_is_reported_not_hidden():
    assert float(pr.steady_shaft_speed(40.0, PORT)) == float(pr.steady_shaft_speed(24.0, PORT))
    np.testing.assert_array_equal(pr.is_saturated([23.9, 24.0, 24.1, -30.0], PORT),
                                  [False, False, True, True])
    with pytest.raises(ValueError, match="speed"):
        pr.voltage_for_speed(11.0, PORT)  # beyond what 24 V can hold


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), [1.0, float("nan")]])
def test_nan_voltage_raises(bad):
    with pytest.raises(ValueError, match="voltage"):
        pr.steady_shaft_speed(bad, PORT)
    with pytest.raises(ValueError, match="voltage"):
        pr.shaft_step(0.0, bad, 0.1, PORT)


def test_bad_dt_and_params_raise():
    with pytest.raises(ValueError, match="dt"):
        pr.shaft_step(0.0, 10.0, -0.1, PORT)
    with pytest.raises(ValueError, match="time_constant_s"):
        pr.ShaftParams(0.5, 0.03, 0.3, time_constant_s=0.0)
    with pytest.raises(ValueError, match="friction_rps"):
        pr.ShaftParams(0.5, 0.03, -0.3)
    with pytest.raises(ValueError, match="speed_at_limit_rps"):
        pr.ShaftParams.calibrated(20.0)
    with pytest.raises(ValueError, match="thrust_loss"):
        pr.thrust_factor(ShaftFailure.NONE, 1.5)
    with pytest.raises(ValueError, match="failure"):
        pr.steady_shaft_speed(10.0, PORT, "melted")


def test_failures():
    assert float(pr.steady_shaft_speed(24.0, STARBOARD, ShaftFailure.STOPPED)) == 0.0
    free = float(pr.steady_shaft_speed(24.0, STARBOARD, "freewheel"))
    assert free > 8.5  # unloaded shaft spins faster
    assert pr.thrust_factor(ShaftFailure.FREEWHEEL) == 0.0
    assert pr.thrust_factor(ShaftFailure.STOPPED) == 0.0
    assert pr.thrust_factor(ShaftFailure.NONE, 0.25) == 0.75
    p = SurgeParams()
    t = pr.shaft_thrusts([8.0, 8.0], 0.0, p, (ShaftFailure.NONE, ShaftFailure.FREEWHEEL))
    assert t[1] == 0.0 and t[0] == pytest.approx(p.beta / 2 * 64.0)
    both = pr.shaft_thrusts([8.0, 8.0], 0.0, p).sum()
    assert t.sum() == pytest.approx(0.5 * both)


def test_astern_thrust_less_than_ahead():
    p = SurgeParams()
    ahead = pr.shaft_thrusts([7.0, 7.0], 0.0, p)
    astern = pr.shaft_thrusts([-7.0, -7.0], 0.0, p)
    assert np.all(np.abs(astern) < np.abs(ahead))
    np.testing.assert_allclose(-astern, p.astern_efficiency * ahead)
