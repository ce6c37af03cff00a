"""Input checks shared by the vehicle-side plant modules: bad input raises, never clips."""

from __future__ import annotations

import math

import numpy as np


def finite_array(name: str, value, last_dim: int | None = None) -> np.ndarray:
    """``value`` as a float array; ValueError naming ``name`` if any entry is NaN/inf
    or if the last axis is not ``last_dim`` long (when given)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, got {value!r}") from None
    if last_dim is not None and (arr.ndim == 0 or arr.shape[-1] != last_dim):
        raise ValueError(f"{name} must have shape (..., {last_dim}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values: {value!r}")
    return arr


def finite_float(name: str, value, positive: bool = False, nonnegative: bool = False) -> float:
    """``value`` as a finite float (optionally > 0 or >= 0); ValueError naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and x <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonnegative and x < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return x
