"""cos-2s directional spreading: normalisation, moments, mean direction (nautical from)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from plant.seaway import spreading as spr


@settings(max_examples=60, deadline=None)
@given(s=st.floats(0.0, 300.0), theta0=st.floats(-10.0, 10.0))
def test_integrates_to_one_over_the_circle(s, theta0):
    # One full turn about theta0 (the density is 2 pi periodic: checked at the ends): the
    # cusp |x|^(2s) opposite the mean lies at the interval's ends, where QUADPACK's
    # endpoint extrapolation is exact enough; with the cusp inside (a breakpoint), a small s
    # (0.045, found by hypothesis) made quad miss by 7e-6 while it estimated 1e-8.
    f = lambda th: spr.cos2s(th, theta0, s)  # noqa: E731
    val, _ = quad(f, theta0 - math.pi, theta0 + math.pi, limit=200)
    assert val == pytest.approx(1.0, abs=1e-6)
    assert f(theta0 + 1.0) == pytest.approx(f(theta0 + 1.0 - 2 * math.pi), rel=1e-9)


@settings(max_examples=40, deadline=None)
@given(s=st.floats(0.0, 200.0), x=st.floats(-math.pi, math.pi))
def test_cdf_is_the_integral_of_the_density(s, x):
    val, _ = quad(lambda th: spr.cos2s(th, 0.0, s), -math.pi, x, points=[0.0] if x > 0 else None,
                  limit=200)
    assert spr.cos2s_cdf(x + 1.0, 1.0, s) == pytest.approx(val, abs=1e-8)


@pytest.mark.parametrize("s", [1.0, 5.0, 20.0])
def test_moments_and_spread(s):
    th = np.linspace(-math.pi, math.pi, 200001)
    D = spr.cos2s(th, 0.0, s)
    m1 = np.trapezoid(D * np.cos(th), th)
    m2 = np.trapezoid(D * np.cos(2 * th), th)
    assert m1 == pytest.approx(s / (s + 1), abs=1e-6)
    assert m2 == pytest.approx(s * (s - 1) / ((s + 1) * (s + 2)), abs=1e-6)
    sigma = math.sqrt(2 * (1 - m1))
    assert spr.spread_from_s(s) == pytest.approx(sigma, rel=1e-6)
    assert spr.s_from_spread(sigma) == pytest.approx(s, rel=1e-5)


@settings(max_examples=60, deadline=None)
@given(n_dir=st.integers(2, 72), mean=st.floats(0.0, 359.99), s=st.floats(0.5, 60.0))
def test_direction_bins_weights_and_mean_from(n_dir, mean, s):
    dirs, w = spr.direction_bins(n_dir, mean, s)
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(w >= 0) and np.all((dirs >= 0) & (dirs < 2 * math.pi))
    got = spr.mean_direction_deg(dirs, w)
    assert (got - mean + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-6)


def test_readme_buoy_spread_example():
    # spread 25 deg (the buoy record's) -> s ~ 9.5; bins centred on 219 from
    s = spr.s_from_spread(math.radians(25.0))
    assert s == pytest.approx(2 / math.radians(25.0) ** 2 - 1)
    dirs, w = spr.direction_bins(36, 219.0, s)
    assert math.degrees(dirs[np.argmax(w)]) == pytest.approx(219.0)
    assert spr.mean_direction_deg(dirs, w) == pytest.approx(219.0, abs=1e-9)


def test_long_crested_and_isotropic():
    dirs, w = spr.direction_bins(1, 30.0, None)
    assert w.tolist() == [1.0] and math.degrees(dirs[0]) == pytest.approx(30.0)
    assert spr.cos2s(1.0, 0.0, 0.0) == pytest.approx(1 / (2 * math.pi))
    assert spr.cos2s_norm(1.0) == pytest.approx(1 / (2 * math.pi) * 2)  # (1/pi) cos^2(x/2)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: spr.cos2s(0.0, 0.0, -1.0), "s"),
        (lambda: spr.cos2s(float("nan"), 0.0, 1.0), "theta"),
        (lambda: spr.direction_bins(0, 0.0, 1.0), "n_dir"),
        (lambda: spr.direction_bins(8, 0.0, None), "spreading_s"),
        (lambda: spr.direction_bins(1, 0.0, 3.0), "spreading_s"),
        (lambda: spr.direction_bins(8, float("nan"), 3.0), "direction_from_deg"),
        (lambda: spr.s_from_spread(2.0), "sigma"),
    ],
)
def test_bad_input_names_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()
