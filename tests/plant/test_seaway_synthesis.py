"""Random-phase synthesis and linear kinematics of plant.seaway.synthesis.Seaway."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from plant.seaway import spectra as sp
from plant.seaway.dispersion import G, wavenumber
from plant.seaway.spreading import mean_direction_deg
from plant.seaway.synthesis import Seaway

H, T, DEPTH = 1.0, 10.0, 6.0


def airy(a, w, h, from_deg, phase, t, north, east, d):
    """Independent textbook Airy kinematics (cosh/sinh written out), NED, z = -d."""
    k = wavenumber(w, h)
    beta = math.radians(from_deg + 180.0)  # toward
    chi = k * (north * math.cos(beta) + east * math.sin(beta)) - w * t + phase
    z = -d
    U = a * w * np.cosh(k * (z + h)) / np.sinh(k * h) * np.cos(chi)
    W = a * w * np.sinh(k * (z + h)) / np.sinh(k * h) * np.sin(chi)
    dU = a * w**2 * np.cosh(k * (z + h)) / np.sinh(k * h) * np.sin(chi)
    dW = -a * w**2 * np.sinh(k * (z + h)) / np.sinh(k * h) * np.cos(chi)
    vel = np.stack([U * math.cos(beta), U * math.sin(beta), -W], axis=-1)
    acc = np.stack([dU * math.cos(beta), dU * math.sin(beta), -dW], axis=-1)
    return a * np.cos(chi), vel, acc


@pytest.mark.parametrize("from_deg", [0.0, 90.0, 219.0, 270.0])
@pytest.mark.parametrize("d", [0.0, 2.0, 6.0])
def test_regular_wave_matches_airy(from_deg, d):
    sea = Seaway.regular(H, T, DEPTH, direction_from_deg=from_deg, phase=0.7)
    rng = np.random.default_rng(3)
    t = rng.uniform(0, 3600, 50)
    north, east = rng.uniform(-500, 500, (2, 50))
    eta, vel, acc = airy(H / 2, 2 * math.pi / T, DEPTH, from_deg, 0.7, t, north, east, d)
    kin = sea.kinematics(t, north, east, d)
    amp = H / 2 * 2 * math.pi / T * 1.7  # velocity scale
    np.testing.assert_allclose(kin.elevation, eta, atol=1e-5 * H)
    np.testing.assert_allclose(kin.velocity, vel, atol=1e-5 * amp)
    np.testing.assert_allclose(kin.acceleration, acc, atol=1e-5 * amp)
    np.testing.assert_allclose(sea.velocity(t, north, east, d), kin.velocity)
    np.testing.assert_allclose(sea.elevation(t, north, east), kin.elevation)


def test_direction_convention_nautical_from():
    # waves from 270 (west) travel east: under a crest the water moves east, at a trough west
    sea = Seaway.regular(1.0, 8.0, 50.0, direction_from_deg=270.0)
    crest = sea.velocity(0.0, 0.0, 0.0, 1.0)
    trough = sea.velocity(4.0, 0.0, 0.0, 1.0)
    assert sea.elevation(0.0, 0.0, 0.0) == pytest.approx(0.5, abs=1e-6)
    assert crest[1] > 0.3 and abs(crest[0]) < 1e-6
    assert trough[1] < -0.3
    # the crest moves east at the phase speed
    L = 2 * math.pi / wavenumber(2 * math.pi / 8.0, 50.0)
    assert sea.elevation(2.0, 0.0, L / 4) == pytest.approx(0.5, abs=1e-5)
    # waves from north (0) travel south
    assert Seaway.regular(1.0, 8.0, 50.0, 0.0).velocity(0.0, 0.0, 0.0, 1.0)[0] < -0.3


def test_surface_and_seabed_boundary_conditions():
    sea = Seaway.from_spectrum("jonswap", 12.0, np.random.default_rng(5), n_freq=64,
                               n_dir=9, spreading_s=8.0, hs=1.5, tp=7.0)
    t = np.arange(0.0, 200.0, 0.05)
    eta = sea.elevation(t, 3.0, -4.0)
    w_up = -sea.velocity(t, 3.0, -4.0, 0.0)[:, 2]
    # kinematic surface condition (linear): w = d eta / dt at z = 0
    deta = np.gradient(eta, t)
    assert np.max(np.abs(w_up[5:-5] - deta[5:-5])) < 0.01 * np.std(w_up)
    # impermeable seabed: no vertical velocity at d = h
    assert np.max(np.abs(sea.velocity(t, 3.0, -4.0, 12.0)[:, 2])) < 1e-6
    # acceleration is the time derivative of velocity at fixed depth
    v = sea.velocity(t, 3.0, -4.0, 5.0)
    a = sea.acceleration(t, 3.0, -4.0, 5.0)
    dv = np.gradient(v, t, axis=0)
    assert np.max(np.abs(a[5:-5] - dv[5:-5])) < 0.01 * np.std(a)


def test_deep_water_decay_without_overflow():
    sea = Seaway.regular(2.0, 6.0, 1e4)  # kh ~ 1100
    k = wavenumber(2 * math.pi / 6.0, 1e4)
    v0 = np.linalg.norm(sea.velocity(0.0, 0.0, 0.0, 0.0))
    v = np.linalg.norm(sea.velocity(0.0, 0.0, 0.0, 10.0))
    assert np.isfinite(v) and v0 == pytest.approx(1.0 * 2 * math.pi / 6.0, rel=1e-5)
    assert v / v0 == pytest.approx(math.exp(-k * 10.0), rel=1e-4)


def test_varying_depth_path_matches_constant_depth():
    sea = Seaway.from_spectrum("bretschneider", 20.0, np.random.default_rng(2), n_freq=40,
                               n_dir=5, spreading_s=4.0, hs=2.0, tp=9.0)
    t = np.linspace(0, 100, 300)
    d = np.linspace(0.0, 20.0, 300)
    k1 = sea.kinematics(t, 1.0, 2.0, d)
    for i in (0, 77, 150, 299):
        k2 = sea.kinematics(t[i], 1.0, 2.0, d[i])
        np.testing.assert_allclose(k1.velocity[i], k2.velocity, atol=1e-5)
        np.testing.assert_allclose(k1.acceleration[i], k2.acceleration, atol=1e-5)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), span=st.sampled_from([10.0, 300.0, 1000.0]))
def test_float32_kernel_against_float64_sum(seed, span):
    rng = np.random.default_rng(seed)
    sea = Seaway.from_spectrum("jonswap", 30.0, rng, n_freq=30, n_dir=6, spreading_s=3.0,
                               hs=3.0, tp=8.0)
    n = 200
    t = np.sort(rng.uniform(0, 3600, n))
    north, east = rng.uniform(-span, span, (2, n))
    beta = sea.direction_from + math.pi
    chi = (sea.k * (north[:, None] * np.cos(beta) + east[:, None] * np.sin(beta))
           - sea.omega * t[:, None] + sea.phase)
    eta = np.cos(chi) @ sea.amplitude
    tol = 1e-5 * np.sum(sea.amplitude) * max(1.0, span / 300.0)
    np.testing.assert_allclose(sea.elevation(t, north, east), eta, atol=tol)


def test_broadcast_shapes():
    sea = Seaway.regular(1.0, 8.0, 20.0)
    t = np.arange(4.0)[:, None]
    east = np.arange(3.0)
    assert sea.velocity(t, 0.0, east, 1.0).shape == (4, 3, 3)
    assert sea.elevation(t, 0.0, east).shape == (4, 3)
    assert sea.acceleration(0.0, 0.0, 0.0, 1.0).shape == (3,)
    assert sea.along_track(t, 0.0, east, 1.0, 90.0).shape == (4, 3)


def test_along_track_projection():
    sea = Seaway.from_spectrum("ittc", 15.0, np.random.default_rng(8), n_freq=32, n_dir=3,
                               spreading_s=2.0, hs=1.0, direction_from_deg=200.0)
    t = np.linspace(0, 50, 101)
    v = sea.velocity(t, 0.0, 0.0, 3.0)
    for psi in (0.0, 45.0, 90.0, 300.0):
        r = math.radians(psi)
        np.testing.assert_allclose(sea.along_track(t, 0.0, 0.0, 3.0, psi),
                                   v[:, 0] * math.cos(r) + v[:, 1] * math.sin(r), atol=1e-12)


def _long_record(sea, fs=2.0, hours=3.0):
    t = np.arange(0.0, hours * 3600.0, 1.0 / fs)
    return t, sea.elevation(t, 0.0, 0.0)


@pytest.mark.parametrize("equal_energy", [False, True])
def test_irregular_sea_reproduces_target_spectrum_and_hs(equal_energy):
    hs, tp, fs = 2.0, 8.0, 2.0
    sea = Seaway.from_spectrum("jonswap", 40.0, np.random.default_rng(11), n_freq=256,
                               equal_energy=equal_energy, hs=hs, tp=tp)
    t, eta = _long_record(sea, fs)
    # Hs within 3 % over the 3 h record
    assert 4.0 * np.std(eta) == pytest.approx(hs, rel=0.03)
    f, pxx = signal.welch(eta, fs=fs, nperseg=512)
    target = 2 * math.pi * sp.jonswap(2 * math.pi * f, hs, tp)  # S(f) = 2 pi S(omega)
    band = target > 0.1 * target.max()  # the energetic band
    assert band.sum() >= 15
    ratio = pxx[band] / target[band]
    # stated tolerance: median ratio within 5 %, every bin within 35 %, band energy 5 %
    assert abs(np.median(ratio) - 1.0) < 0.05
    assert np.all(np.abs(ratio - 1.0) < 0.35)
    df = f[1] - f[0]
    assert pxx[band].sum() * df == pytest.approx(target[band].sum() * df, rel=0.05)


def test_equal_energy_bands_and_realisation_hs():
    sea = Seaway.from_spectrum("bretschneider", 30.0, np.random.default_rng(1), n_freq=100,
                               equal_energy=True, hs=3.0, tp=10.0)
    np.testing.assert_allclose(sea.amplitude, sea.amplitude[0], rtol=1e-3)
    assert sea.hs == pytest.approx(3.0, rel=0.01)
    # equal-energy bands crowd around the peak: denser sampling there than in the tail
    w = np.sort(sea.omega)
    near_peak = np.sum(np.abs(w - 2 * math.pi / 10.0) < 0.1)
    assert near_peak > 100 * 0.2 / (w[-1] - w[0])


def test_short_crested_mean_direction_and_velocity_direction():
    sea = Seaway.from_spectrum("jonswap", 40.0, np.random.default_rng(4), n_freq=128, n_dir=36,
                               direction_from_deg=219.0, spreading_s=6.0, hs=3.0, tp=8.5)
    assert mean_direction_deg(sea.direction_from, sea.amplitude**2) == pytest.approx(219.0,
                                                                                    abs=1e-6)
    assert sea.hs == pytest.approx(3.0, rel=0.01)
    t = np.arange(0.0, 1800.0, 0.5)
    eta = sea.elevation(t, 0.0, 0.0)
    v = sea.velocity(t, 0.0, 0.0, 0.0)
    # horizontal velocity in phase with eta points where the waves go (toward = from + 180)
    toward = math.degrees(math.atan2(np.mean(eta * v[:, 1]), np.mean(eta * v[:, 0]))) % 360
    assert toward == pytest.approx(39.0, abs=5.0)


def test_bimodal_sea_combines_systems():
    rng = np.random.default_rng(99)
    swell = Seaway.from_spectrum("jonswap", 20.0, rng, n_freq=64, n_dir=12,
                                 direction_from_deg=115.0, spreading_s=20.0,
                                 hs=1.0, tp=12.0, gamma=5.0)
    wind = Seaway.from_spectrum("bretschneider", 20.0, rng, n_freq=64, n_dir=12,
                                direction_from_deg=25.0, spreading_s=4.0, hs=0.8, tp=4.0)
    sea = swell + wind
    assert sea.n_components == swell.n_components + wind.n_components
    assert sea.m0 == pytest.approx(swell.m0 + wind.m0)
    t = np.arange(0.0, 600.0, 0.25)
    np.testing.assert_allclose(sea.velocity(t, 5.0, 5.0, 2.0),
                               swell.velocity(t, 5.0, 5.0, 2.0) + wind.velocity(t, 5.0, 5.0, 2.0),
                               atol=1e-5)
    # two systems: energy near 115 (swell, long) and near 25 (wind sea, short)
    deg = np.degrees(sea.direction_from)
    e = sea.amplitude**2
    near = lambda c: e[np.abs((deg - c + 180) % 360 - 180) < 35].sum() / e.sum()  # noqa: E731
    assert near(115.0) > 0.45 and near(25.0) > 0.15
    assert near(115.0) > 5 * near(295.0) and near(25.0) > 5 * near(205.0)  # two real lobes
    with pytest.raises(ValueError, match="water_depth"):
        swell + Seaway.regular(1.0, 8.0, 21.0)


def test_seeded_determinism():
    a = Seaway.from_spectrum("ittc", 10.0, np.random.default_rng(7), n_freq=16, hs=1.0)
    b = Seaway.from_spectrum("ittc", 10.0, np.random.default_rng(7), n_freq=16, hs=1.0)
    c = Seaway.from_spectrum("ittc", 10.0, np.random.default_rng(8), n_freq=16, hs=1.0)
    np.testing.assert_array_equal(a.phase, b.phase)
    np.testing.assert_array_equal(a.omega, b.omega)
    assert not np.array_equal(a.phase, c.phase)


def test_callable_spectrum_and_frozen():
    def flat(w, level):
        return np.where((w > 0.5) & (w < 1.5), level, 0.0)

    sea = Seaway.from_spectrum(flat, 50.0, np.random.default_rng(0), n_freq=50,
                               omega_min=0.5, omega_max=1.5, level=0.02)
    assert sea.m0 == pytest.approx(0.02, rel=1e-3)  # integral of S over [0.5, 1.5]
    assert np.all((sea.omega >= 0.5) & (sea.omega <= 1.5))
    with pytest.raises(AttributeError):
        sea.water_depth = 3.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        sea.amplitude[0] = 2.0


def test_default_band_keeps_energy():
    sea = Seaway.from_spectrum("pm", 100.0, np.random.default_rng(0), wind_speed=12.0)
    w = np.linspace(0, 20, 40001)
    m0 = np.trapezoid(sp.pierson_moskowitz(w, 12.0), w)
    assert sea.m0 == pytest.approx(m0 * 0.998, rel=1e-3)
    assert G > 0


SEA = Seaway.regular(1.0, 8.0, 10.0)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: SEA.velocity(0.0, 0.0, 0.0, -1.0), "depth"),
        (lambda: SEA.velocity(0.0, 0.0, 0.0, 10.5), "depth"),
        (lambda: SEA.velocity(0.0, 0.0, 0.0, float("nan")), "depth"),
        (lambda: SEA.velocity(float("nan"), 0.0, 0.0, 1.0), "t"),
        (lambda: SEA.elevation(0.0, float("inf"), 0.0), "north"),
        (lambda: SEA.acceleration(0.0, 0.0, np.array([0.0, np.nan]), 1.0), "east"),
        (lambda: Seaway.regular(1.0, 8.0, -10.0), "water_depth"),
        (lambda: Seaway.regular(0.0, 8.0, 10.0), "height"),
        (lambda: Seaway.from_spectrum("ittc", 10.0, np.random.default_rng(0), hs=0.0), "hs"),
        (lambda: Seaway.from_spectrum("ittc", 10.0, np.random.default_rng(0), hs=-1.0), "hs"),
        (lambda: Seaway.from_spectrum("nope", 10.0, np.random.default_rng(0), hs=1.0),
         "known"),
        (lambda: Seaway.from_spectrum("ittc", 10.0, 42, hs=1.0), "rng"),
        (lambda: Seaway.from_spectrum("ittc", 10.0, np.random.default_rng(0), n_dir=8,
                                      hs=1.0), "spreading_s"),
        (lambda: Seaway.from_spectrum("ittc", 10.0, np.random.default_rng(0), n_freq=0,
                                      hs=1.0), "n_freq"),
        (lambda: Seaway.from_spectrum("ittc", 10.0, np.random.default_rng(0), omega_min=2.0,
                                      omega_max=1.0, hs=1.0), "omega_max"),
    ],
)
def test_bad_input_names_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


@pytest.mark.parametrize("n", [1, 7, 1000, 1031])
def test_straight_track_equals_general_kernel_and_float64_sum(n):
    sea = Seaway.from_spectrum("jonswap", 25.0, np.random.default_rng(n), n_freq=48, n_dir=8,
                               spreading_s=5.0, hs=2.0, tp=8.0)
    t0, dt, n0, e0, vn, ve, d = 100.0, 0.125, 50.0, -20.0, 1.2, -0.9, 4.0
    k1 = sea.straight_track(t0, dt, n, n0, e0, vn, ve, d)
    t = t0 + dt * np.arange(n)
    k2 = sea.kinematics(t, n0 + vn * (t - t0), e0 + ve * (t - t0), d)
    for a, b in zip(k1, k2, strict=True):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, atol=1e-5 * np.sum(sea.amplitude))
    beta = sea.direction_from + math.pi
    chi = (sea.k * (np.outer(n0 + vn * (t - t0), np.cos(beta))
                    + np.outer(e0 + ve * (t - t0), np.sin(beta)))
           - np.outer(t, sea.omega) + sea.phase)
    np.testing.assert_allclose(k1.elevation, np.cos(chi) @ sea.amplitude, atol=1e-11)


def test_straight_track_stationary_and_bad_input():
    sea = Seaway.regular(1.0, 8.0, 10.0, 45.0)
    k = sea.straight_track(0.0, 0.5, 64, 3.0, 4.0, 0.0, 0.0, 2.0)
    t = 0.5 * np.arange(64)
    np.testing.assert_allclose(k.velocity, sea.velocity(t, 3.0, 4.0, 2.0), atol=1e-6)
    with pytest.raises(ValueError, match="dt"):
        sea.straight_track(0.0, 0.0, 10, 0.0, 0.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="n_samples"):
        sea.straight_track(0.0, 0.1, 0, 0.0, 0.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="depth"):
        sea.straight_track(0.0, 0.1, 10, 0.0, 0.0, 0.0, 0.0, 11.0)
    with pytest.raises(ValueError, match="velocity_east"):
        sea.straight_track(0.0, 0.1, 10, 0.0, 0.0, 0.0, float("nan"), 1.0)
