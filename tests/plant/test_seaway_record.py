"""Buoy record -> sub-surface velocity by FFT x depth transfer function (dissertation III.E)."""

import math

import numpy as np
import pytest
from scipy import signal

from hil import data
from plant.seaway import record as rec
from plant.seaway.dispersion import wavenumber
from plant.seaway.synthesis import Seaway

BUOY_DEPTH = 45.0  # the record's water depth is not given; 45 m as in the Monterey case


@pytest.fixture(scope="module")
def buoy():
    t, x, y, z = rec.load_spotter_csv(data.data_file(data.BUOY_RECORD))
    return t, x, y, z, rec.sample_rate(t)


@pytest.mark.parametrize("from_deg", [0.0, 219.0])
@pytest.mark.parametrize("d", [0.0, 3.0, 6.0])
def test_monochromatic_record_equals_analytic_velocity(from_deg, d):
    a, T, h, phi, fs = 0.5, 10.0, 6.0, 0.4, 4.0
    t = np.arange(int(60 * T * fs)) / fs  # an integer number of periods: no leakage
    w = 2 * math.pi / T
    k = wavenumber(w, h)
    eta = a * np.cos(w * t - phi)  # chi = -w t + phi at the origin
    v = rec.velocity_from_elevation(eta, fs, d, h, direction_from_deg=from_deg)
    beta = math.radians(from_deg + 180)
    U = a * w * math.cosh(k * (h - d)) / math.sinh(k * h) * np.cos(w * t - phi)
    W_up = a * w * math.sinh(k * (h - d)) / math.sinh(k * h) * np.sin(phi - w * t)
    np.testing.assert_allclose(v[:, 0], U * math.cos(beta), atol=1e-12)
    np.testing.assert_allclose(v[:, 1], U * math.sin(beta), atol=1e-12)
    np.testing.assert_allclose(v[:, 2], -W_up, atol=1e-12)
    # acceleration: one more d/dt
    acc = rec.velocity_from_elevation(eta, fs, d, h, from_deg, derivative=1)
    dU = -a * w**2 * math.cosh(k * (h - d)) / math.sinh(k * h) * np.sin(w * t - phi)
    np.testing.assert_allclose(acc[:, 0], dU * math.cos(beta), atol=1e-12)
    # and the same as the synthesised regular wave (the plant's own kinematics)
    sea = Seaway.regular(2 * a, T, h, direction_from_deg=from_deg, phase=phi)
    np.testing.assert_allclose(v, sea.velocity(t, 0.0, 0.0, d), atol=1e-6)


def test_off_bin_frequency_leaks_only_at_the_ends():
    a, T, h, fs = 0.5, 9.3, 10.0, 2.0
    t = np.arange(0, 1000.0, 1 / fs)  # 107.5 periods
    sea = Seaway.regular(2 * a, T, h, 90.0)
    v = rec.velocity_from_elevation(sea.elevation(t, 0.0, 0.0), fs, 4.0, h, 90.0)
    ref = sea.velocity(t, 0.0, 0.0, 4.0)
    mid = slice(len(t) // 4, 3 * len(t) // 4)
    amp = np.abs(ref[:, 1]).max()
    assert np.max(np.abs(v[mid] - ref[mid])) < 0.03 * amp


def test_irregular_directional_sea_both_routes_match_synthesis():
    h, d, fs = 20.0, 4.0, 2.0
    sea = Seaway.from_spectrum("jonswap", h, np.random.default_rng(21), n_freq=128, n_dir=18,
                               direction_from_deg=300.0, spreading_s=6.0, hs=2.0, tp=8.0)
    t = np.arange(0.0, 1800.0, 1 / fs)
    truth = sea.velocity(t, 0.0, 0.0, d)
    # surface particle displacements of the same sea (linear theory, at the origin)
    beta = sea.direction_from + math.pi
    chi = -np.outer(t, sea.omega) + sea.phase
    xi = -(np.sin(chi) * (sea.amplitude / np.tanh(sea.k * h)))  # along propagation
    x_east, y_north = xi @ np.sin(beta), xi @ np.cos(beta)
    z = np.cos(chi) @ sea.amplitude
    vd = rec.velocity_from_displacements(x_east, y_north, z, fs, d, h, cutoff_hz=1.0)
    ve = rec.velocity_from_elevation(z, fs, d, h, 300.0, cutoff_hz=1.0)
    mid = slice(len(t) // 10, -len(t) // 10)
    scale = truth[mid].std(axis=0)
    err_d = (vd[mid] - truth[mid]).std(axis=0) / scale
    assert np.all(err_d < 0.05)  # directional route: all three components
    # the elevation route assumes a long-crested sea: vertical exact; horizontally the
    # component along the mean direction is close, the cross component is lost
    err_e = (ve[mid] - truth[mid]).std(axis=0) / scale
    assert err_e[2] < 0.05
    b = math.radians(300.0 + 180.0)
    along = lambda u: u[mid, 0] * math.cos(b) + u[mid, 1] * math.sin(b)  # noqa: E731
    cross = lambda u: -u[mid, 0] * math.sin(b) + u[mid, 1] * math.cos(b)  # noqa: E731
    assert (along(ve) - along(truth)).std() / along(truth).std() < 0.25
    assert np.abs(cross(ve)).max() < 1e-12 < cross(truth).std()
    np.testing.assert_allclose(ve[:, 2], vd[:, 2], atol=1e-12)


def test_buoy_record_loads(buoy):
    t, x, y, z, fs = buoy
    assert len(t) == 9000 and t[0] == 0.0
    assert fs == pytest.approx(2.5, rel=1e-6)
    assert 4 * np.std(z) == pytest.approx(3.0, rel=0.03)  # README: Hs about 3.0 m
    f, pzz = signal.welch(z, fs=fs, nperseg=512)
    assert 1 / f[np.argmax(pzz)] == pytest.approx(8.5, rel=0.1)  # README: Tp about 8.5 s


def test_buoy_velocities_decay_with_depth_as_transfer_function_says(buoy):
    t, x, y, z, fs = buoy
    depths = [0.0, 5.0, 10.0, 22.5, 40.0]
    f, pzz = signal.welch(z, fs=fs, nperseg=512)
    band = (f > 0) & (f <= rec.DEFAULT_CUTOFF_HZ)
    w = 2 * math.pi * f[band]
    k = wavenumber(w, BUOY_DEPTH)
    pxx = signal.welch(x, fs=fs, nperseg=512)[1][band]
    pyy = signal.welch(y, fs=fs, nperseg=512)[1][band]
    df = f[1] - f[0]
    prev = np.inf
    for d in depths:
        v = rec.velocity_from_displacements(x, y, z, fs, d, BUOY_DEPTH)
        ve = rec.velocity_from_elevation(z, fs, d, BUOY_DEPTH, 219.0)
        assert np.all(np.isfinite(v))
        horiz_var = v[:, 0].var() + v[:, 1].var()
        # predicted through |H|^2 from the record's PSDs: horizontal from the horizontal
        # displacement PSD x omega^2 (cosh(k(h-d))/cosh(kh))^2, vertical from the heave PSD
        # x omega^2 (sinh(k(h-d))/sinh(kh))^2; the elevation route's horizontal speed from
        # the heave PSD x omega^2 (cosh(k(h-d))/sinh(kh))^2
        Hd = w * np.cosh(k * (BUOY_DEPTH - d)) / np.cosh(k * BUOY_DEPTH)
        Hv = w * np.sinh(k * (BUOY_DEPTH - d)) / np.sinh(k * BUOY_DEPTH)
        He = w * np.cosh(k * (BUOY_DEPTH - d)) / np.sinh(k * BUOY_DEPTH)
        assert horiz_var == pytest.approx(np.sum(Hd**2 * (pxx + pyy)) * df, rel=0.05)
        assert v[:, 2].var() == pytest.approx(np.sum(Hv**2 * pzz[band]) * df, rel=0.05)
        assert ve[:, 0].var() + ve[:, 1].var() == pytest.approx(
            np.sum(He**2 * pzz[band]) * df, rel=0.05)
        # plausible magnitudes for Hs 3 m, Tp 8.5 s: orbital speeds (99.9th percentile) far
        # below the ~13 m/s phase speed at the peak (the breaking limit), decaying with depth
        assert np.percentile(np.hypot(v[:, 0], v[:, 1]), 99.9) < 3.5
        assert np.sqrt(horiz_var) < prev
        prev = np.sqrt(horiz_var)
    # surface rms horizontal speed ~ omega_p sigma_eta ~ 0.55 m/s for this sea
    v0 = rec.velocity_from_displacements(x, y, z, fs, 0.0, BUOY_DEPTH)
    assert 0.4 < math.sqrt(v0[:, 0].var() + v0[:, 1].var()) < 1.2
    # the seabed sees no vertical velocity
    vb = rec.velocity_from_displacements(x, y, z, fs, BUOY_DEPTH, BUOY_DEPTH)
    assert np.max(np.abs(vb[:, 2])) < 1e-12


def test_buoy_velocity_spectrum_shifts_low_with_depth(buoy):
    # the depth filter passes long waves: the velocity spectrum's centroid drops with depth
    t, x, y, z, fs = buoy
    cents = []
    for d in (0.0, 10.0, 22.5):
        v = rec.velocity_from_elevation(z, fs, d, BUOY_DEPTH, 219.0)
        f, p = signal.welch(np.hypot(1, 0) * v[:, 0], fs=fs, nperseg=512)
        cents.append(np.sum(f * p) / np.sum(p))
    assert cents[0] > cents[1] > cents[2]


def test_buoy_direction_survives_the_transform(buoy):
    # README: mean direction (from) about 219 deg. At the spectral peak, the horizontal
    # velocity in phase with eta points where the waves travel.
    t, x, y, z, fs = buoy
    v = rec.velocity_from_displacements(x, y, z, fs, 5.0, BUOY_DEPTH)
    f, cn = signal.csd(z, v[:, 0], fs=fs, nperseg=256)
    _, ce = signal.csd(z, v[:, 1], fs=fs, nperseg=256)
    _, pzz = signal.welch(z, fs=fs, nperseg=256)
    i = np.argmax(pzz)
    sl = slice(i - 2, i + 3)
    toward = math.degrees(math.atan2(np.sum(ce.real[sl]), np.sum(cn.real[sl])))
    assert (toward + 180.0) % 360.0 == pytest.approx(219.0, abs=6.0)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(depth=-1.0), "depth"),
        (dict(depth=50.0), "depth"),
        (dict(water_depth=0.0), "water_depth"),
        (dict(fs=0.0), "fs"),
        (dict(cutoff_hz=2.0), "cutoff_hz"),
        (dict(low_cutoff_hz=0.6), "low_cutoff_hz"),
        (dict(detrend="quadratic"), "detrend"),
        (dict(eta=np.array([0.0, np.nan] * 50)), "eta"),
        (dict(direction_from_deg=float("nan")), "direction_from_deg"),
    ],
)
def test_bad_input_names_argument(kwargs, name):
    args = dict(eta=np.sin(np.arange(100) / 3), fs=2.0, depth=5.0, water_depth=45.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        rec.velocity_from_elevation(**args)


def test_bad_records(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("# header\n1,2,3\n4,5,6\n")
    with pytest.raises(ValueError, match="path"):
        rec.load_spotter_csv(p)
    with pytest.raises(ValueError, match="t_s"):
        rec.sample_rate(np.array([0.0, 0.4, 0.8, 2.0]))
    with pytest.raises(ValueError, match="x_east"):
        rec.velocity_from_displacements(np.zeros(10), np.zeros(11), np.zeros(10), 2.0, 1.0, 5.0)
