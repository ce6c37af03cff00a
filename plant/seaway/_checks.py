"""Input checks shared by the seaway modules: every failure is a ValueError naming the argument.

Nothing here clips or repairs a value; a check either passes the array through (as float64)
or raises.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def finite(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """``value`` as a float64 array; ValueError naming ``name`` if any element is NaN/inf."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: not a real number or array ({exc})") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite (got NaN or inf)")
    return arr


def positive(name: str, value: ArrayLike, allow_inf: bool = False) -> NDArray[np.float64]:
    """Strictly positive values (optionally +inf, e.g. an infinitely deep sea)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: not a real number or array ({exc})") from None
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name}: must not be NaN")
    if not allow_inf and np.any(np.isinf(arr)):
        raise ValueError(f"{name}: must be finite")
    if np.any(arr <= 0):
        raise ValueError(f"{name}: must be > 0 (got min {float(np.min(arr))!r})")
    return arr


def nonnegative(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """Finite values >= 0."""
    arr = finite(name, value)
    if np.any(arr < 0):
        raise ValueError(f"{name}: must be >= 0 (got min {float(np.min(arr))!r})")
    return arr


def depth_in_column(depth: ArrayLike, water_depth: float) -> NDArray[np.float64]:
    """Depth below still water [m, positive down], required within [0, water_depth]."""
    d = nonnegative("depth", depth)
    if np.any(d > water_depth):
        raise ValueError(
            f"depth: {float(np.max(d))!r} m is below the seabed (water_depth {water_depth!r} m)"
        )
    return d


def scalar(arr: NDArray[np.float64]) -> float | NDArray[np.float64]:
    """A 0-d array as a Python float, anything else unchanged."""
    return float(arr) if arr.ndim == 0 else arr
