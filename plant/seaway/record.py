"""Recorded wave-buoy data -> sub-surface water-particle kinematics (dissertation ch. III.E).

The dissertation's "Fourier analysis method": FFT the surface record, multiply every
Fourier coefficient by the linear depth transfer function of its frequency, inverse FFT.
Unlike shaping a PSD, this keeps amplitude AND phase, so u, w (and the elevation) stay
mutually consistent sample by sample.

Frames and signs: output (N, 3) arrays are NED [m/s or m/s^2]; ``depth`` [m] is below still
water, positive down, 0 <= depth <= water_depth; wave directions are nautical "from",
degrees true. numpy's FFT convention x(t) = sum X e^{+i omega t} makes d/dt a factor
i omega. With k from the finite-depth dispersion relation for each bin:

* from elevation eta, one direction (waves travelling toward beta = from + 180):
  u_h = omega cosh(k(h-d))/sinh(kh) eta, (u_N, u_E) = u_h (cos beta, sin beta),
  u_D = -i omega sinh(k(h-d))/sinh(kh) eta;
* from displacements (x east, y north, z up of a GPS buoy = a surface particle, so the
  direction comes from the data): u_N = i omega y cosh(k(h-d))/cosh(kh),
  u_E = i omega x cosh(k(h-d))/cosh(kh), u_D = -i omega z sinh(k(h-d))/sinh(kh).

Frequency band and its choices (documented, none hidden):

* ``cutoff_hz`` (default 0.5 Hz): bins above it are set to zero (brick wall). The velocity
  transfer grows like omega (omega coth kh at the surface), so the weak high-frequency tail
  - where buoy noise, nonlinear bound harmonics and the buoy's own response dominate and
  linear theory is poorest - would be amplified. Below the surface the attenuation
  e^{-kd} makes the choice largely moot (at 0.5 Hz, k ~ 1 rad/m: e^{-5} at 5 m). The cutoff
  must not exceed the Nyquist frequency (ValueError: nothing is clipped silently).
* ``low_cutoff_hz`` (default 0): optional high-pass; the mean (DC bin) is always removed.
  Long-period content maps to u ~ sqrt(g/h) eta (shallow-water limit), so drift in the
  record would show up as a slow current; GPS buoys already high-pass their displacements.
* The Nyquist bin (even N) is always zeroed: its phase is undefined for a derivative.
* ``detrend`` "constant" (default; subtract the mean), "linear" or None. No taper window:
  a taper would change amplitudes at the record's ends. The FFT treats the record as
  periodic, so the first and last few wave periods carry some wrap-around leakage.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from plant.checks import depth_in_column, finite, nonnegative, positive
from plant.seaway.dispersion import wavenumber
from plant.seaway.synthesis import depth_factors

DEFAULT_CUTOFF_HZ = 0.5
"""Default upper frequency limit of the depth transforms [Hz] (see module docstring)."""


def load_spotter_csv(
    path: str | os.PathLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Read a Sofar Spotter displacement CSV.

    Columns: year, month, day, hour, min, sec, msec, x [m, east], y [m, north],
    z [m, up = surface elevation]; '#' lines are comments. Returns
    (t_s [s since the first sample], x_east, y_north, z_up) as float64 arrays.
    ValueError if the layout is wrong or time does not increase.
    """
    data = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
    if data.shape[1] != 10 or data.shape[0] < 2:
        raise ValueError(f"path: {path}: need >= 2 rows of 10 columns, got {data.shape}")
    y, mo, d, hh, mi, ss, ms = (data[:, i].astype(np.int64) for i in range(7))
    stamp = (
        (y - 1970).astype("datetime64[Y]")
        + (mo - 1).astype("timedelta64[M]")
    ).astype("datetime64[ms]")
    stamp = stamp + (d - 1).astype("timedelta64[D]") + hh.astype("timedelta64[h]")
    stamp = stamp + mi.astype("timedelta64[m]") + ss.astype("timedelta64[s]")
    stamp = stamp + ms.astype("timedelta64[ms]")
    t = (stamp - stamp[0]).astype(np.int64) / 1000.0
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"path: {path}: time stamps do not increase")
    return t, data[:, 7].copy(), data[:, 8].copy(), data[:, 9].copy()


def sample_rate(t_s: ArrayLike, rel_tol: float = 0.01) -> float:
    """Sample rate [Hz] of a uniformly sampled time vector [s].

    ValueError if any interval differs from the median by more than ``rel_tol`` (a gap or
    jitter the FFT method cannot take); the Spotter's +/-1 ms stamp jitter passes.
    """
    t = finite("t_s", t_s)
    dt = np.diff(t)
    if dt.size == 0:
        raise ValueError("t_s: need at least two samples")
    med = float(np.median(dt))
    if med <= 0 or np.max(np.abs(dt - med)) > rel_tol * med:
        raise ValueError(
            f"t_s: not uniformly sampled (intervals {dt.min():.4g}..{dt.max():.4g} s)"
        )
    return 1.0 / med


def _transform(
    records: NDArray[np.float64],
    fs: float,
    water_depth: float,
    depth: float,
    gains: Callable[[NDArray, NDArray, NDArray, NDArray], NDArray],
    cutoff_hz: float,
    low_cutoff_hz: float,
    detrend: str | None,
) -> NDArray[np.float64]:
    """Apply complex per-frequency gains to (m, N) records -> (q, N) real outputs.

    ``gains(omega, k, fc, fs_)`` returns (q, m, nbins) complex transfer functions, where
    fc = cosh(k(h-d))/sinh(kh) and fs_ = sinh(k(h-d))/sinh(kh) for each kept bin.
    """
    n = records.shape[-1]
    if n < 4:
        raise ValueError("eta: need at least 4 samples")
    if detrend not in ("constant", "linear", None):
        raise ValueError(f"detrend: {detrend!r} is not 'constant', 'linear' or None")
    x = signal.detrend(records, axis=-1, type=detrend) if detrend else records
    f = np.fft.rfftfreq(n, d=1.0 / fs)
    nyq = fs / 2.0
    if cutoff_hz > nyq:
        raise ValueError(f"cutoff_hz: {cutoff_hz!r} Hz exceeds the Nyquist frequency {nyq!r} Hz")
    if low_cutoff_hz >= cutoff_hz:
        raise ValueError(f"low_cutoff_hz: {low_cutoff_hz!r} must be below cutoff_hz {cutoff_hz!r}")
    keep = (f > 0) & (f >= low_cutoff_hz) & (f <= cutoff_hz)
    if n % 2 == 0:
        keep[-1] = False  # Nyquist bin
    X = np.fft.rfft(x, axis=-1)
    w = 2.0 * np.pi * f[keep]
    k = np.asarray(wavenumber(w, water_depth))
    fc, fs_ = depth_factors(k, water_depth, depth)
    G = gains(w, k, fc, fs_)  # (q, m, nk)
    Y = np.zeros((G.shape[0], X.shape[-1]), dtype=complex)
    Y[:, keep] = np.einsum("qmf,mf->qf", G, X[:, keep])
    return np.fft.irfft(Y, n=n, axis=-1)


def _check_common(fs, depth, water_depth, cutoff_hz, low_cutoff_hz):
    fs = float(positive("fs", fs))
    h = float(positive("water_depth", water_depth))
    d = float(depth_in_column(depth, h))
    cut = float(positive("cutoff_hz", cutoff_hz))
    low = float(nonnegative("low_cutoff_hz", low_cutoff_hz))
    return fs, h, d, cut, low


def _series(name: str, x: ArrayLike) -> NDArray[np.float64]:
    arr = finite(name, x)
    if arr.ndim != 1:
        raise ValueError(f"{name}: need a 1-D time series, got shape {arr.shape}")
    return arr


def velocity_from_elevation(
    eta: ArrayLike,
    fs: float,
    depth: float,
    water_depth: float,
    direction_from_deg: float = 0.0,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    low_cutoff_hz: float = 0.0,
    detrend: str | None = "constant",
    derivative: int = 0,
) -> NDArray[np.float64]:
    """Water velocity (N, 3) NED [m/s] at ``depth`` from a surface-elevation record.

    ``eta`` [m, up] sampled at ``fs`` [Hz] at the point of interest; the sea is taken as
    long-crested from ``direction_from_deg`` (nautical from, degrees true). ``derivative``
    = 1 returns the local acceleration [m/s^2] instead (one more factor i omega).
    """
    x = _series("eta", eta)
    fs, h, d, cut, low = _check_common(fs, depth, water_depth, cutoff_hz, low_cutoff_hz)
    beta = np.deg2rad(float(finite("direction_from_deg", direction_from_deg))) + np.pi
    if derivative not in (0, 1):
        raise ValueError(f"derivative: {derivative!r} is not 0 (velocity) or 1 (acceleration)")

    def gains(w, k, fc, fs_):
        extra = (1j * w) ** derivative
        uh = w * fc * extra
        return np.stack([np.cos(beta) * uh, np.sin(beta) * uh, -1j * w * fs_ * extra])[:, None]

    out = _transform(x[None, :], fs, h, d, gains, cut, low, detrend)
    return out.T.copy()


def velocity_from_displacements(
    x_east: ArrayLike,
    y_north: ArrayLike,
    z_up: ArrayLike,
    fs: float,
    depth: float,
    water_depth: float,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    low_cutoff_hz: float = 0.0,
    detrend: str | None = "constant",
    derivative: int = 0,
) -> NDArray[np.float64]:
    """Water velocity (N, 3) NED [m/s] at ``depth`` from a GPS buoy's displacements [m].

    Directional: the horizontal surface particle velocity is the time derivative of the
    buoy's horizontal displacement, carried down by cosh(k(h-d))/cosh(kh); the vertical
    one is d z/dt times sinh(k(h-d))/sinh(kh). ``derivative`` = 1: acceleration [m/s^2].
    """
    xs = _series("x_east", x_east)
    ys = _series("y_north", y_north)
    zs = _series("z_up", z_up)
    if not (xs.size == ys.size == zs.size):
        raise ValueError("x_east: x_east, y_north, z_up must have equal length")
    fs, h, d, cut, low = _check_common(fs, depth, water_depth, cutoff_hz, low_cutoff_hz)
    if derivative not in (0, 1):
        raise ValueError(f"derivative: {derivative!r} is not 0 (velocity) or 1 (acceleration)")

    def gains(w, k, fc, fs_):
        iw = (1j * w) ** (1 + derivative)
        ratio_h = fc * np.tanh(k * h)  # cosh(k(h-d)) / cosh(kh)
        zero = np.zeros_like(iw)
        return np.stack(
            [
                np.stack([zero, iw * ratio_h, zero]),  # u_N from y_north
                np.stack([iw * ratio_h, zero, zero]),  # u_E from x_east
                np.stack([zero, zero, -iw * fs_]),  # u_D from z_up
            ]
        )

    out = _transform(np.stack([xs, ys, zs]), fs, h, d, gains, cut, low, detrend)
    return out.T.copy()
