"""Wave frequency spectra S(omega) [m^2 s] and their moments.

All spectra are one-sided in angular frequency omega [rad/s] (omega >= 0; S(0) = 0), so
m_n = integral omega^n S(omega) d omega and Hs = 4 sqrt(m0). g = 9.81 m/s^2.
The two-parameter family is S = A omega^-5 exp(-B omega^-4) (dissertation eq. 3.5-3.10);
constants from ../shared/reference/wave-formulas.md section 1 (Fossen / MSS waveSpectrum.m,
Lewis 1989 PNA, DNV-RP-C205):

=============  ==========================  =====================================================
name           parameters                  form
=============  ==========================  =====================================================
"pm"           wind_speed [m/s, 19.5 m]    A = 8.1e-3 g^2, B = 0.74 (g/V)^4 (Hs ~ 0.21 V^2/g)
"ittc"         hs [m]                      A = 8.1e-3 g^2, B = 0.0324 g^2 / Hs^2 (= 4 A / Hs^2)
"bretschneider" hs [m], tp [s] (modal)      A = (5/16) Hs^2 wp^4, B = (5/4) wp^4, wp = 2 pi/Tp
"issc"         hs [m], t1 [s] (mean)        A = 0.11 Hs^2 w1^4, B = 0.44 w1^4, w1 = 2 pi/T1
"jonswap"      hs [m], tp [s], gamma=3.3    Bretschneider(Hs, Tp) (1 - 0.287 ln gamma) gamma^r,
                                           r = exp(-(w - wp)^2 / (2 sigma^2 wp^2)),
                                           sigma = 0.07 (w <= wp) / 0.09 (w > wp); DNV
                                           normalisation, valid 1 <= gamma <= 7
=============  ==========================  =====================================================

The dissertation's Bretschneider uses the "significant period" Ts; this module takes the
modal (peak) period Tp, which is unambiguous (for this shape T1 = 0.772 Tp, Tz = 0.710 Tp).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from plant.checks import finite, nonnegative, positive, scalar
from plant.seaway.dispersion import G

Spectrum = Callable[..., NDArray[np.float64]]


def _two_parameter(omega: NDArray[np.float64], A, B) -> NDArray[np.float64]:
    """A omega^-5 exp(-B omega^-4), exactly 0 at omega = 0 (the limit)."""
    w = np.where(omega > 0, omega, 1.0)
    with np.errstate(over="ignore", under="ignore"):
        s = A * w**-5 * np.exp(-B * w**-4)
    return np.where(omega > 0, s, 0.0)


def _omega(omega: ArrayLike) -> NDArray[np.float64]:
    return nonnegative("omega", omega)


def pierson_moskowitz(omega: ArrayLike, wind_speed: float) -> NDArray[np.float64]:
    """Pierson-Moskowitz spectrum of a fully developed sea for wind speed V [m/s] (19.5 m ASL)."""
    w = _omega(omega)
    V = positive("wind_speed", wind_speed)
    return _two_parameter(w, 8.1e-3 * G**2, 0.74 * (G / V) ** 4)


def ittc(omega: ArrayLike, hs: float) -> NDArray[np.float64]:
    """ITTC one-parameter (modified PM) spectrum for significant height ``hs`` [m] (eq. 3.8)."""
    w = _omega(omega)
    Hs = positive("hs", hs)
    return _two_parameter(w, 8.1e-3 * G**2, 0.0324 * G**2 / Hs**2)


def bretschneider(omega: ArrayLike, hs: float, tp: float) -> NDArray[np.float64]:
    """Bretschneider (two-parameter PM) spectrum for ``hs`` [m] and modal period ``tp`` [s]."""
    w = _omega(omega)
    Hs = positive("hs", hs)
    wp = 2.0 * np.pi / positive("tp", tp)
    return _two_parameter(w, 5.0 / 16.0 * Hs**2 * wp**4, 1.25 * wp**4)


def issc(omega: ArrayLike, hs: float, t1: float) -> NDArray[np.float64]:
    """ISSC spectrum for ``hs`` [m] and mean (centroid) period ``t1`` = 2 pi m0/m1 [s]."""
    w = _omega(omega)
    Hs = positive("hs", hs)
    w1 = 2.0 * np.pi / positive("t1", t1)
    return _two_parameter(w, 0.11 * Hs**2 * w1**4, 0.44 * w1**4)


def jonswap(omega: ArrayLike, hs: float, tp: float, gamma: float = 3.3) -> NDArray[np.float64]:
    """JONSWAP spectrum for ``hs`` [m], peak period ``tp`` [s], peak enhancement ``gamma``.

    DNV-RP-C205 normalisation (1 - 0.287 ln gamma) keeps Hs within 0.2 % for
    1 <= gamma <= 7; gamma outside that range raises ValueError (the normalisation is not
    valid there). gamma = 1 is the Bretschneider spectrum.
    """
    w = _omega(omega)
    g_ = float(finite("gamma", gamma))
    if not 1.0 <= g_ <= 7.0:
        raise ValueError(f"gamma: {g_!r} outside [1, 7] where the DNV normalisation holds")
    wp = 2.0 * np.pi / positive("tp", tp)
    base = bretschneider(w, hs, tp)
    sigma = np.where(w <= wp, 0.07, 0.09)
    r = np.exp(-((w - wp) ** 2) / (2.0 * sigma**2 * wp**2))
    return (1.0 - 0.287 * np.log(g_)) * base * g_**r


SPECTRA: dict[str, Spectrum] = {
    "pm": pierson_moskowitz,
    "ittc": ittc,
    "bretschneider": bretschneider,
    "issc": issc,
    "jonswap": jonswap,
}
"""Spectra by name, for :func:`spectrum` and scenario files."""


def get_spectrum(name: str) -> Spectrum:
    """The spectrum function called ``name``; ValueError listing the known names otherwise."""
    try:
        return SPECTRA[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"spectrum name: {name!r} unknown; known: {', '.join(sorted(SPECTRA))}"
        ) from None


def spectrum(name: str, omega: ArrayLike, **params: float) -> NDArray[np.float64]:
    """S(omega) [m^2 s] of the spectrum ``name`` (see :data:`SPECTRA`) with its parameters.

    Unknown names or parameters raise ValueError naming them.
    """
    fn = get_spectrum(name)
    try:
        return fn(omega, **params)
    except TypeError as exc:
        raise ValueError(f"spectrum {name!r}: bad parameters {sorted(params)} ({exc})") from None


def moments(omega: ArrayLike, S: ArrayLike) -> dict[str, float | NDArray[np.float64]]:
    """Spectral moments and periods of S(omega) sampled on the increasing grid ``omega``.

    Returns m0, m1, m2, m4 (trapezoidal, m_n = int omega^n S d omega), hs = 4 sqrt(m0) [m],
    t1 = 2 pi m0/m1, tz = 2 pi sqrt(m0/m2) and tp = 2 pi/omega_peak [s]; omega_peak is
    refined by a parabola through the largest sample and its neighbours. ``S`` may carry
    leading batch dimensions; integration is over the last axis.
    """
    w = _omega(omega)
    s = finite("S", S)
    if w.ndim != 1 or w.size < 3 or s.shape[-1] != w.size:
        raise ValueError("omega: need a 1-D grid of >= 3 points matching S's last axis")
    if np.any(np.diff(w) <= 0):
        raise ValueError("omega: grid must be strictly increasing")
    m = {f"m{n}": np.trapezoid(w**n * s, w, axis=-1) for n in (0, 1, 2, 4)}
    if np.any(m["m0"] <= 0):
        raise ValueError("S: zero total energy (m0 <= 0)")
    i = np.clip(np.argmax(s, axis=-1), 1, w.size - 2)
    y0, y1, y2 = (np.take_along_axis(s, np.expand_dims(i + d, -1), -1)[..., 0] for d in (-1, 0, 1))
    denom = y0 - 2.0 * y1 + y2
    frac = np.where(denom < 0, 0.5 * (y0 - y2) / np.where(denom < 0, denom, -1.0), 0.0)
    wpk = w[i] + frac * np.where(frac >= 0, w[i + 1] - w[i], w[i] - w[i - 1])
    out = {k: scalar(np.asarray(v)) for k, v in m.items()}
    out["hs"] = scalar(np.asarray(4.0 * np.sqrt(m["m0"])))
    out["t1"] = scalar(np.asarray(2.0 * np.pi * m["m0"] / m["m1"]))
    out["tz"] = scalar(np.asarray(2.0 * np.pi * np.sqrt(m["m0"] / m["m2"])))
    out["tp"] = scalar(np.asarray(2.0 * np.pi / wpk))
    return out
