"""Rayleigh statistics of wave amplitudes (dissertation III.B.2, Table 3.1).

For a narrow-band sea the amplitudes r follow p(r) = (2 r / R^2) exp(-r^2 / R^2), with
R^2 the mean square amplitude (R the rms amplitude) [Longuet-Higgins 1953]. The fraction
larger than r0 is f = exp(-r0^2/R^2), so r0 = R sqrt(ln(1/f)); the mean of that highest
fraction is (1/f) * integral_{r0}^inf r p(r) dr, which in closed form is

    mean / R = sqrt(ln(1/f)) + sqrt(pi) / (2 f) * erfc(sqrt(ln(1/f))).

f = 1 gives sqrt(pi)/2 = 0.886 (the mean amplitude); f = 1/3 the significant amplitude.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy import integrate
from scipy.special import erfc

from plant.checks import finite, positive


def _fraction(f: ArrayLike) -> np.ndarray:
    arr = np.asarray(f, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any((arr <= 0.0) | (arr > 1.0)):
        raise ValueError(f"f (fraction of highest amplitudes) must lie in (0, 1], got {f!r}")
    return arr


def pdf(r: ArrayLike, rms: float = 1.0) -> np.ndarray:
    """Rayleigh density of amplitudes r (same unit as ``rms``), 1/unit."""
    r = finite("r", r)
    rms = float(positive("rms", rms))
    return np.where(r >= 0, 2.0 * r / rms**2 * np.exp(-(r / rms) ** 2), 0.0)


def threshold(f: ArrayLike) -> np.ndarray:
    """r0 / R: the amplitude exceeded by the fraction ``f`` of the waves."""
    return np.sqrt(np.log(1.0 / _fraction(f)))


def mean_of_highest_fraction(f: ArrayLike) -> np.ndarray | float:
    """Mean amplitude of the highest fraction ``f`` over the rms amplitude (closed form)."""
    ff = _fraction(f)
    a = np.sqrt(np.log(1.0 / ff))
    out = a + np.sqrt(np.pi) / (2.0 * ff) * erfc(a)
    return float(out) if out.ndim == 0 else out


def mean_of_highest_fraction_quad(f: float) -> float:
    """The same ratio by numerical integration of r p(r) over [r0, inf) (scipy quad)."""
    ff = float(_fraction(f))
    r0 = float(threshold(ff))
    val, _ = integrate.quad(lambda r: r * float(pdf(r)), r0, np.inf, epsabs=1e-13, epsrel=1e-12)
    return val / ff
