"""Building blocks of the seaway estimator checked against closed forms (no synthesis)."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_sim.seaway import spectra, waves
from firmware_sim.seaway.directional import (
    Moments,
    cos2s_distribution,
    cos2s_fit,
    doppler_true_frequency,
    from_deg_to_toward_rad,
    mem_distribution,
    toward_rad_to_from_deg,
)
from firmware_sim.seaway.frames import body_to_ned

GRID = np.arange(360) * 1.0


def _moments_of(d, from_deg):
    th = from_deg_to_toward_rad(from_deg)
    dth = 2 * np.pi / th.size
    return [float(np.sum(d * f(th)) * dth) for f in
            (np.cos, np.sin, lambda x: np.cos(2 * x), lambda x: np.sin(2 * x))]


def test_dispersion_satisfies_relation_and_limits():
    w = np.geomspace(0.05, 10.0, 200)
    for h in (2.0, 30.0, 4000.0):
        k = waves.wavenumber(w, h)
        np.testing.assert_allclose(waves.G * k * np.tanh(k * h), w**2, rtol=1e-10)
    # phoenix-facts sec. 7: a 10 s wave is 156 m long in deep water; in 6 m the shallow-water
    # formula gives 76.7 m, the finite-depth relation a little less
    w10 = 2 * np.pi / 10.0
    assert 2 * np.pi / float(waves.wavenumber(w10, np.inf)) == pytest.approx(156.1, abs=0.1)
    assert 70.0 < 2 * np.pi / float(waves.wavenumber(w10, 6.0)) < 76.7


def test_welch_dof_of_hann_half_overlap_is_about_1p9_per_segment():
    nu = spectra.window_dof(256, 40)
    assert 1.85 * 40 < nu < 1.92 * 40
    assert spectra.window_dof(256, 1) == pytest.approx(2.0)


def test_record_too_short_names_the_resolution():
    with pytest.raises(spectra.RecordTooShort, match="resolution_hz: 0.01 Hz"):
        spectra.plan_segments(n=600, fs=2.0, resolution_hz=0.01)  # 300 s, 200 s segments


def test_mem_is_a_density_reproducing_the_four_moments_of_a_bimodal_distribution():
    th = from_deg_to_toward_rad(GRID)
    d = (0.6 * np.exp(30 * np.cos(th - from_deg_to_toward_rad(115.0)))
         + 0.4 * np.exp(20 * np.cos(th - from_deg_to_toward_rad(25.0))))
    d /= d.sum() * 2 * np.pi / d.size
    m = Moments(*(np.asarray(v) for v in _moments_of(d, GRID)))
    fine = np.arange(3600) * 0.1  # MEM peaks are sharp: integrate on a 0.1 deg grid
    mem = mem_distribution(m, fine)
    assert float(mem.sum() * 2 * np.pi / fine.size) == pytest.approx(1.0, abs=1e-4)
    np.testing.assert_allclose(_moments_of(mem, fine), _moments_of(d, GRID), atol=1e-3)
    assert np.all(mem >= 0)


def test_cos2s_fit_recovers_direction_and_s():
    th0, s = from_deg_to_toward_rad(200.0), 12.0
    th = from_deg_to_toward_rad(GRID)
    d = np.cos((th - th0) / 2) ** (2 * s)
    d /= d.sum() * 2 * np.pi / d.size
    m = Moments(*(np.asarray(v) for v in _moments_of(d, GRID)))
    theta, s_fit = cos2s_fit(m)
    assert float(toward_rad_to_from_deg(theta)) == pytest.approx(200.0, abs=1e-6)
    assert float(s_fit) == pytest.approx(s, rel=1e-3)
    assert float(m.spread_deg) == pytest.approx(np.degrees(np.sqrt(2 / (s + 1))), abs=0.05)
    np.testing.assert_allclose(cos2s_distribution(m, GRID), d, rtol=1e-3, atol=1e-6)


def test_doppler_iteration_inverts_the_encounter_equation():
    f = np.array([0.08, 0.125, 0.25])
    h = 30.0
    th = np.full(3, 0.3)
    v = (1.2, -0.9)  # north, east
    k = waves.wavenumber(2 * np.pi * f, h)
    u = v[1] * np.cos(th) + v[0] * np.sin(th)
    f_enc = f - k * u / (2 * np.pi)
    f_back, jac, ok, _ = doppler_true_frequency(f_enc, th, v, h)
    assert ok.all()
    np.testing.assert_allclose(f_back, f, rtol=1e-9)
    # a following sea outrunning its group speed is ambiguous and dropped, not guessed
    _, _, ok2, _ = doppler_true_frequency(np.array([0.6]), np.array([0.0]), (0.0, 1.5), h)
    assert not ok2.any()


def test_body_to_ned_heading_and_pitch():
    v = body_to_ned([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], 90.0)
    np.testing.assert_allclose(v, [[0, 1, 0], [-1, 0, 0]], atol=1e-12)
    v = body_to_ned([[1.0, 0.0, 0.0]], 0.0, pitch_deg=30.0)  # bow up: forward has an up part
    np.testing.assert_allclose(v, [[np.cos(np.pi / 6), 0, -0.5]], atol=1e-12)


def test_heading_rule_turns_the_short_way_and_holds_without_a_dominant_direction():
    from firmware_sim.seaway.mission import heading_command

    c = heading_command(bulk_from_deg=10.0, bulk_spread_deg=25.0, current_heading_deg=350.0)
    assert (c.heading_cmd_deg, c.turn_deg, c.held) == (10.0, 20.0, False)  # not -340
    c = heading_command(bulk_from_deg=200.0, bulk_spread_deg=70.0, current_heading_deg=90.0)
    assert c.held and c.heading_cmd_deg == 90.0 and c.turn_deg == 0.0
    c = heading_command(80.0, 40.0, 90.0, rule="peak", peak_from_deg=115.0)
    assert c.heading_cmd_deg == 115.0 and c.turn_deg == 25.0
    with pytest.raises(ValueError, match="rule"):
        heading_command(0.0, 10.0, 0.0, rule="downwind")
