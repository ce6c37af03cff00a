"""Dispersion relation, wavelengths and regime limits (dissertation ch. II.E)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plant.seaway import dispersion as disp


def test_dissertation_wavelengths_of_10s_wave_in_6m():
    # "The deep water and shallow water wavelengths are 156 meters and 76.7 meters"
    assert disp.deep_water_wavelength(10.0) == pytest.approx(156.0, abs=0.5)
    assert disp.shallow_water_wavelength(10.0, 6.0) == pytest.approx(76.7, abs=0.05)
    # h/L ratios quoted in the text: 0.038 (deep L) and 0.078 (shallow L)
    assert 6.0 / disp.deep_water_wavelength(10.0) == pytest.approx(0.038, abs=0.0005)
    assert 6.0 / disp.shallow_water_wavelength(10.0, 6.0) == pytest.approx(0.078, abs=0.0005)
    # the true finite-depth wavelength lies below the shallow-water one, and the wave is
    # intermediate ("neither the deep water nor shallow water simplifications may be used")
    L = disp.wavelength(10.0, 6.0)
    assert 70.0 < L < 76.7
    assert L == pytest.approx(73.62, abs=0.01)
    assert disp.depth_regime(10.0, 6.0) == "intermediate"
    assert disp.depth_regime(10.0, 6.0, wavelength_model="shallow") == "intermediate"


def test_dissertation_shallow_limits():
    assert disp.shallow_limit_depth(10.0) == pytest.approx(2.45, abs=0.005)
    assert disp.shallow_limit_period(6.0) == pytest.approx(15.6, abs=0.05)
    assert 1.0 / disp.shallow_limit_period(6.0) == pytest.approx(0.064, abs=0.0005)
    # with the finite-depth wavelength kh = pi/10 exactly
    h = disp.shallow_limit_depth(10.0, wavelength_model="finite")
    assert disp.wavenumber(2 * math.pi / 10.0, h) * h == pytest.approx(math.pi / 10, rel=1e-12)
    T = disp.shallow_limit_period(6.0, wavelength_model="finite")
    assert disp.wavenumber(2 * math.pi / T, 6.0) * 6.0 == pytest.approx(math.pi / 10, rel=1e-12)
    # the limits classify consistently with depth_regime under the same wavelength model
    assert disp.depth_regime(10.0, 0.99 * disp.shallow_limit_depth(10.0), "shallow") == "shallow"
    assert disp.depth_regime(10.0, 1.01 * disp.shallow_limit_depth(10.0), "shallow") != "shallow"
    assert disp.depth_regime(16.0, 6.0, "shallow") == "shallow"
    assert disp.depth_regime(15.0, 6.0, "shallow") == "intermediate"
    assert disp.depth_regime(3.0, 100.0) == "deep"
    assert disp.deep_limit_depth(10.0) == pytest.approx(78.07, abs=0.01)


def test_dispersion_residual_tiny_over_wide_kh_range():
    omega = np.logspace(-3, 2, 400)
    depth = np.logspace(-1, 4, 60)[:, None]
    k = disp.wavenumber(omega, depth)
    kh = k * depth
    assert kh.min() < 1e-3 and kh.max() > 1e5  # shallow to extremely deep, no overflow
    assert np.max(np.abs(disp.dispersion_residual(omega, k, depth))) < 1e-13


@settings(max_examples=200, deadline=None)
@given(
    omega=st.floats(1e-4, 50.0, allow_nan=False),
    depth=st.floats(1e-2, 1e4, allow_nan=False),
)
def test_dispersion_property(omega, depth):
    k = disp.wavenumber(omega, depth)
    assert abs(disp.dispersion_residual(omega, k, depth)) < 1e-12
    # tanh(x) <= min(1, x): k is at least both the deep- and the shallow-water wavenumber,
    # and approaches the larger of them
    lower = max(omega**2 / disp.G, omega / math.sqrt(disp.G * depth))
    assert lower * (1 - 1e-12) <= k <= 1.2 * lower


def test_limits_and_speeds():
    assert disp.wavenumber(3.0, np.inf) == pytest.approx(9.0 / 9.81, rel=1e-15)
    assert disp.wavenumber(3.0, 1e4) == pytest.approx(9.0 / 9.81, rel=1e-12)
    w = 2 * math.pi / 10.0
    assert disp.phase_speed(w, 6.0) == pytest.approx(disp.wavelength(10.0, 6.0) / 10.0)
    # group speed: c/2 in deep water, sqrt(g h) in shallow water, between in between
    assert disp.group_speed(3.0, np.inf) == pytest.approx(0.5 * 9.81 / 3.0, rel=1e-12)
    assert disp.group_speed(1e-3, 1.0) == pytest.approx(math.sqrt(9.81), rel=1e-6)
    c, cg = disp.phase_speed(w, 6.0), disp.group_speed(w, 6.0)
    assert 0.5 * c < cg < c


def test_vectorised_shapes():
    k = disp.wavenumber(np.ones((3, 1)), np.array([5.0, 10.0]))
    assert np.shape(k) == (3, 2)
    assert list(disp.depth_regime(np.array([3.0, 10.0, 40.0]), 6.0)) == [
        "intermediate", "intermediate", "shallow"]


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: disp.wavenumber(-1.0, 5.0), "omega"),
        (lambda: disp.wavenumber(0.0, 5.0), "omega"),
        (lambda: disp.wavenumber(1.0, -5.0), "depth"),
        (lambda: disp.wavenumber(float("nan"), 5.0), "omega"),
        (lambda: disp.wavenumber(1.0, float("nan")), "depth"),
        (lambda: disp.wavelength(-10.0, 5.0), "period"),
        (lambda: disp.shallow_limit_depth(10.0, "bogus"), "wavelength_model"),
        (lambda: disp.shallow_limit_period(0.0), "depth"),
    ],
)
def test_bad_input_names_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()
