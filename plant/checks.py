"""Input checks shared by every plant module (vehicle side and seaway alike).

Every failure is a ValueError naming the argument; nothing here clips or repairs a value:
a check either passes the value through (as float64) or raises.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _as_float_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: not a real number or array ({exc})") from None


def finite(name: str, value: ArrayLike, last_dim: int | None = None) -> NDArray[np.float64]:
    """``value`` as a float64 array; ValueError naming ``name`` if any element is NaN/inf
    or, when ``last_dim`` is given, if the last axis is not ``last_dim`` long."""
    arr = _as_float_array(name, value)
    if last_dim is not None and (arr.ndim == 0 or arr.shape[-1] != last_dim):
        raise ValueError(f"{name}: must have shape (..., {last_dim}), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: must be finite (got NaN or inf)")
    return arr


def positive(name: str, value: ArrayLike, allow_inf: bool = False) -> NDArray[np.float64]:
    """Strictly positive values (optionally +inf, e.g. an infinitely deep sea)."""
    arr = _as_float_array(name, value)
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


def finite_float(name: str, value: ArrayLike, positive: bool = False,
                 nonnegative: bool = False) -> float:
    """``value`` as one finite Python float (optionally > 0 or >= 0); ValueError naming
    ``name`` otherwise (also for an array of more than one element)."""
    if type(value) is float and math.isfinite(value):  # the common case, without an array
        x = value
    else:
        arr = finite(name, value)
        if arr.size != 1:
            raise ValueError(f"{name}: must be a single number, got shape {arr.shape}")
        x = float(arr.reshape(()))
    if positive and x <= 0.0:
        raise ValueError(f"{name}: must be > 0, got {x!r}")
    if nonnegative and x < 0.0:
        raise ValueError(f"{name}: must be >= 0, got {x!r}")
    return x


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
