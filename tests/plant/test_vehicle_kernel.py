"""plant.vehicle's compiled integrator (plant.vehicle_kernel) against the interpreted
arithmetic it replaces, bit for bit: the derivative against plant.surge's numpy terms,
the step against plant.integrate.integrate_fixed on that derivative (one vehicle, batches,
broadcast water, failed shafts)."""

from __future__ import annotations

import numpy as np
import pytest

from plant import propulsion, surge, vehicle
from plant.integrate import integrate_fixed, stage_times
from plant.propulsion import ShaftFailure

P = vehicle.VehicleParams()
RNG = np.random.default_rng(7)


def _numpy_derivative(y, v, u_f, a_f, failures=vehicle.NO_FAILURES, thrust_loss=(0.0, 0.0)):
    """The 5-state derivative from plant.surge's numpy functions (no compiled code)."""
    y = np.asarray(y, float)
    fac = propulsion.thrust_factors(failures, thrust_loss)
    n_ss = vehicle.shaft_targets(v, P, failures)
    top = surge.derivative(y[..., :3], y[..., 3:], u_f, a_f, P.surge, fac)
    tc = np.array([s.time_constant_s for s in P.shafts])
    return np.concatenate([top, np.broadcast_to((n_ss - y[..., 3:]) / tc, top.shape[:-1] + (2,))],
                          axis=-1)


def _waves(t):
    return 0.3 * np.sin(1.3 * t), 0.39 * np.cos(1.3 * t)


@pytest.mark.parametrize("shape", [(), (7,)])
def test_derivative_is_the_numpy_terms_bit_for_bit(shape):
    y = RNG.normal(size=shape + (5,)) * [1, 1, 0.3, 6, 6]
    v = RNG.normal(scale=12, size=shape + (2,))
    u_f, a_f = RNG.normal(size=shape), RNG.normal(size=shape)
    assert np.array_equal(vehicle.derivative(y, v, u_f, a_f, P), _numpy_derivative(y, v, u_f, a_f))


@pytest.mark.parametrize("substeps", [1, 2, 10])
@pytest.mark.parametrize("failures", [vehicle.NO_FAILURES,
                                      (ShaftFailure.STOPPED, ShaftFailure.FREEWHEEL)])
def test_step_is_integrate_fixed_bit_for_bit(substeps, failures):
    y0 = np.array([0.4, 0.2, 0.05, 3.0, -2.0])
    v = np.array([9.0, -14.0])
    for t in (0.0, 12.375, 1e4 + 0.125):
        want = integrate_fixed(lambda tt, y: _numpy_derivative(y, v, *_waves(tt), failures),
                               t, y0, 0.125, substeps)
        got = vehicle.step(y0, v, t, 0.125, lambda tt: tuple(map(float, _waves(tt))),
                           failures=failures, substeps=substeps)
        assert got.shape == (5,) and np.array_equal(got, want)


def test_a_batch_with_broadcast_water_steps_each_row_as_alone():
    y0 = RNG.normal(size=(6, 5)) * [1, 1, 0.3, 6, 6]
    v = RNG.normal(scale=12, size=(6, 2))
    gains = np.linspace(0.5, 1.5, 6)
    batch = vehicle.step(y0, v, 3.0, 0.125, lambda tt: (gains * _waves(tt)[0],
                                                        gains * _waves(tt)[1]))
    assert batch.shape == (6, 5)
    for i in range(6):
        alone = vehicle.step(y0[i], v[i], 3.0, 0.125, lambda tt, g=gains[i]: (
            float(g * _waves(tt)[0]), float(g * _waves(tt)[1])))
        assert np.array_equal(batch[i], alone)
    one_state = vehicle.step(y0[0], v[0], 3.0, 0.125, lambda tt: (gains * _waves(tt)[0],
                                                                  gains * _waves(tt)[1]))
    assert one_state.shape == (6, 5)  # one state, six waters: six rows


def test_the_water_is_asked_at_the_rk4_stage_times_once_each():
    asked = []

    def water(tt):
        asked.append(tt)
        return 0.0, 0.0

    vehicle.step(np.zeros(5), [5.0, 5.0], 2.0, 0.125, water, substeps=4)
    assert asked == stage_times(2.0, 0.125, 4)[1]
    assert len(asked) == 12 and asked[0] == 2.0 and asked[-1] == 2.0 + 3 * 0.03125 + 0.03125
