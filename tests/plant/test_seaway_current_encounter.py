"""Steady current (direction "toward") and encounter frequency."""

import math

import numpy as np
import pytest

from plant.seaway.current import SteadyCurrent
from plant.seaway.dispersion import wavenumber
from plant.seaway.encounter import encounter_frequency, relative_wave_angle
from plant.seaway.synthesis import Seaway


def test_current_toward_convention():
    c = SteadyCurrent(0.5, direction_to_deg=90.0)
    np.testing.assert_allclose(c.velocity_ned(), [0.0, 0.5, 0.0], atol=1e-15)
    assert SteadyCurrent(0.1, 180.0).along_track(0.0) == pytest.approx(-0.1)
    v = c.velocity(np.arange(5.0), 0.0, 0.0, np.array([[1.0], [2.0]]))
    assert v.shape == (2, 5, 3) and np.allclose(v[..., 1], 0.5)


def test_current_bad_input():
    with pytest.raises(ValueError, match="speed"):
        SteadyCurrent(-0.1, 0.0)
    with pytest.raises(ValueError, match="direction_to_deg"):
        SteadyCurrent(0.1, float("nan"))
    with pytest.raises(ValueError, match="depth"):
        SteadyCurrent(0.1, 0.0).velocity(0.0, 0.0, 0.0, -1.0)


def test_encounter_frequency_matches_moving_probe():
    # a probe moving at U on a straight course sees the wave at omega - k U cos(beta)
    T, h, U = 8.0, 30.0, 1.5
    w = 2 * math.pi / T
    k = wavenumber(w, h)
    for course, wave_from in ((0.0, 180.0), (0.0, 0.0), (45.0, 270.0)):
        beta = relative_wave_angle(course, wave_from)
        we = encounter_frequency(w, k, U, beta)
        sea = Seaway.regular(1.0, T, h, direction_from_deg=wave_from)
        t = np.arange(0.0, 2000.0, 0.25)
        c = math.radians(course)
        eta = sea.elevation(t, U * t * math.cos(c), U * t * math.sin(c))
        spec = np.abs(np.fft.rfft(eta * np.hanning(len(t))))
        f = np.fft.rfftfreq(len(t), 0.25)
        assert 2 * math.pi * f[np.argmax(spec)] == pytest.approx(abs(we), abs=2 * math.pi / 2000)
    # following sea lowers, head sea raises the frequency
    assert encounter_frequency(w, k, U, 0.0) < w < encounter_frequency(w, k, U, math.pi)
    assert relative_wave_angle(0.0, 180.0) == pytest.approx(0.0)  # waves from astern


def test_phoenix_doppler_magnitude():
    # phoenix-facts 7: for 1.5 m/s the Doppler shift is about +/-1 s in period
    T = 8.0
    w = 2 * math.pi / T
    k = wavenumber(w, 30.0)
    Te_head = 2 * math.pi / encounter_frequency(w, k, 1.5, math.pi)
    assert 0.5 < T - Te_head < 1.8


def test_encounter_bad_input():
    with pytest.raises(ValueError, match="speed"):
        encounter_frequency(1.0, 0.1, -1.0, 0.0)
    with pytest.raises(ValueError, match="omega"):
        encounter_frequency(float("nan"), 0.1, 1.0, 0.0)
