"""Auto- and cross-spectra of a vertical and two horizontal channels (Welch), with their
equivalent degrees of freedom.

Method (documented, no hidden choice): scipy.signal.csd, Hann window, segments of
``nperseg = round(fs / resolution_hz)`` samples (so the bin width is fs/nperseg ~
``resolution_hz``), 50 % overlap, a straight line removed from each segment
(``detrend="linear"``: the vehicle's slow speed changes and drift), one-sided density
scaling [unit^2/Hz]. scipy's csd(x, y) is the mean over segments of conj(X) Y.

Equivalent degrees of freedom of the segment-averaged estimate (Percival & Walden 1993,
eq. 292b): nu = 2 K / (1 + 2 sum_{m=1}^{K-1} (1 - m/K) rho_m^2), K segments,
rho_m = sum_t w_t w_{t+mS} / sum_t w_t^2 the window's overlap correlation at shift m S
(S = step between segments). For Hann at 50 % overlap rho_1 = 0.167, nu ~ 1.89 K.

A record too short for the requested resolution (fewer than ``min_dof`` degrees of
freedom) raises :class:`RecordTooShort` naming the resolution and the record length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

WINDOW = "hann"
OVERLAP = 0.5
DETREND = "linear"
DEFAULT_MIN_DOF = 16.0
"""Fewest equivalent degrees of freedom accepted (90 % confidence interval of a spectral
density about 0.6..2.0 times the estimate at nu = 16)."""


class RecordTooShort(ValueError):
    """The record cannot give the requested frequency resolution with enough averaging."""


@dataclass(frozen=True)
class CrossSpectra:
    """One-sided spectral matrix of (r, e, n): r vertical (up), e east, n north.

    ``f`` [Hz] bin centres (DC left out); auto-spectra ``rr, ee, nn`` [unit^2/Hz] real;
    cross-spectra ``re, rn, en`` complex (csd(first, second) = <conj(first) second>);
    ``dof`` equivalent degrees of freedom, ``nperseg`` samples per segment, ``segments``
    K, ``fs`` [Hz].
    """

    f: NDArray[np.float64]
    rr: NDArray[np.float64]
    ee: NDArray[np.float64]
    nn: NDArray[np.float64]
    re: NDArray[np.complex128]
    rn: NDArray[np.complex128]
    en: NDArray[np.complex128]
    dof: float
    nperseg: int
    segments: int
    fs: float

    @property
    def df(self) -> float:
        """Bin width [Hz]."""
        return self.fs / self.nperseg


def window_dof(nperseg: int, segments: int, overlap: float = OVERLAP) -> float:
    """Equivalent degrees of freedom of a Hann-windowed Welch average (module docstring)."""
    w = signal.get_window(WINDOW, nperseg)
    step = nperseg - int(nperseg * overlap)
    total = 1.0
    for m in range(1, segments):
        lag = m * step
        if lag >= nperseg:
            break
        rho = float(np.dot(w[: nperseg - lag], w[lag:]) / np.dot(w, w))
        total += 2.0 * (1.0 - m / segments) * rho**2
    return 2.0 * segments / total


def plan_segments(n: int, fs: float, resolution_hz: float,
                  min_dof: float = DEFAULT_MIN_DOF) -> tuple[int, int, float]:
    """(nperseg, segments, dof) for ``n`` samples at ``fs`` [Hz] and the requested
    ``resolution_hz``; :class:`RecordTooShort` if the record cannot give ``min_dof``."""
    if not resolution_hz > 0:
        raise ValueError(f"resolution_hz: must be > 0, got {resolution_hz!r}")
    nperseg = int(round(fs / resolution_hz))
    if nperseg < 8:
        raise ValueError(f"resolution_hz: {resolution_hz:g} Hz is coarser than fs/8 "
                         f"({fs / 8:g} Hz at fs = {fs:g} Hz)")
    step = nperseg - int(nperseg * OVERLAP)
    segments = 0 if n < nperseg else 1 + (n - nperseg) // step
    dof = window_dof(nperseg, segments) if segments else 0.0
    if dof < min_dof:
        need_s = (nperseg + step * max(0, int(np.ceil(min_dof / 1.89)) - 1)) / fs
        raise RecordTooShort(
            f"resolution_hz: {resolution_hz:g} Hz needs {nperseg / fs:.0f} s segments; the "
            f"{n / fs:.0f} s record gives {segments} segment(s), {dof:.1f} degrees of "
            f"freedom < {min_dof:g} (need about {need_s:.0f} s, or a coarser resolution)")
    return nperseg, segments, dof


def cross_spectra(vertical: ArrayLike, east: ArrayLike, north: ArrayLike, fs: float,
                  resolution_hz: float, min_dof: float = DEFAULT_MIN_DOF) -> CrossSpectra:
    """Welch spectral matrix of three equally long, uniformly sampled channels."""
    r, e, n = (np.asarray(x, dtype=float) for x in (vertical, east, north))
    if not (r.ndim == e.ndim == n.ndim == 1 and r.size == e.size == n.size):
        raise ValueError("vertical: the three channels must be 1-D and of equal length")
    for name, x in (("vertical", r), ("east", e), ("north", n)):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name}: contains NaN or inf samples")
    nperseg, segments, dof = plan_segments(r.size, fs, resolution_hz, min_dof)
    kw = dict(fs=fs, window=WINDOW, nperseg=nperseg, noverlap=int(nperseg * OVERLAP),
              detrend=DETREND, scaling="density")
    chans = {"r": r, "e": e, "n": n}
    out = {}
    for a, b in ("rr", "ee", "nn", "re", "rn", "en"):
        f, p = signal.csd(chans[a], chans[b], **kw)
        out[a + b] = p[1:]
    return CrossSpectra(f[1:], out["rr"].real, out["ee"].real, out["nn"].real,
                        out["re"], out["rn"], out["en"], dof, nperseg, segments, float(fs))
