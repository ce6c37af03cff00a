"""Station-keeping statistics (dissertation chapters V and VIII).

All functions take time series with time on the LAST axis and any leading batch shape,
and use only the samples at or after ``settle_s``. Units: position m, velocities m/s,
propeller speed rev/s (converted to rpm here). Standard deviations are population
(ddof = 0) about each run's own mean.

- ``drr`` (disturbance rejection ratio, chapter VIII) = std(ground velocity) /
  std(fluid velocity): 0 perfect, 1 free drift, > 1 the control excites the vehicle.
- ``rpm_std_norm`` = std(n) / n_max with n_max = 800 rpm (Table 8.1's sigma_n/n_max).
- ``rpm_max_abs`` reads the command as applied, which the control laws clip at n_max
  themselves: it can never exceed the limit. Whether a law stays "within propulsion system
  limits" is ``rpm_demand_max_abs`` (the law's command before its clip) or
  ``pct_time_saturated`` (time spent at the rail).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

N_MAX_RPM = 800.0


def settled(t: np.ndarray, settle_s: float) -> np.ndarray:
    """Boolean mask of the samples used for statistics (t >= settle_s)."""
    t = np.asarray(t, dtype=float)
    if settle_s < 0:
        raise ValueError(f"settle_s: must be >= 0, got {settle_s}")
    mask = t >= settle_s - 1e-9
    if mask.sum() < 2:
        raise ValueError(f"settle_s: {settle_s} s leaves fewer than 2 samples of {t[-1]:.3g} s")
    return mask


def _std(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return np.std(np.asarray(x, dtype=float)[..., mask], axis=-1)


def position_std_m(t: ArrayLike, x: ArrayLike, settle_s: float) -> np.ndarray:
    """std of the position X (m)."""
    return _std(x, settled(t, settle_s))


def ground_velocity_std_mps(t: ArrayLike, u_g: ArrayLike, settle_s: float) -> np.ndarray:
    """std of the ground velocity u_g = u_r + u_f (m/s)."""
    return _std(u_g, settled(t, settle_s))


def fluid_velocity_std_mps(t: ArrayLike, u_f: ArrayLike, settle_s: float) -> np.ndarray:
    """std of the along-hull water velocity u_f (m/s)."""
    return _std(u_f, settled(t, settle_s))


def drr(t: ArrayLike, u_g: ArrayLike, u_f: ArrayLike, settle_s: float) -> np.ndarray:
    """Disturbance rejection ratio std(u_g) / std(u_f) (dimensionless); NaN where the water
    velocity does not vary (still water: the ratio is undefined)."""
    sg = ground_velocity_std_mps(t, u_g, settle_s)
    sf = fluid_velocity_std_mps(t, u_f, settle_s)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(sf > 0, sg / np.where(sf > 0, sf, 1.0), np.nan)


def rpm_std_norm(t: ArrayLike, n_rev_s: ArrayLike, settle_s: float,
                 n_max_rpm: float = N_MAX_RPM) -> np.ndarray:
    """std of the propeller speed over n_max (n in rev/s, n_max in rpm)."""
    return _std(np.asarray(n_rev_s) * 60.0, settled(t, settle_s)) / n_max_rpm


def rpm_max_abs(t: ArrayLike, n_rev_s: ArrayLike, settle_s: float) -> np.ndarray:
    """max |n| in rpm over the settled part."""
    m = settled(t, settle_s)
    return np.max(np.abs(np.asarray(n_rev_s, dtype=float)[..., m]), axis=-1) * 60.0


def pct_time_saturated(t: ArrayLike, n_rev_s: ArrayLike, settle_s: float,
                       n_max_rpm: float = N_MAX_RPM) -> np.ndarray:
    """Percentage of settled samples with |n| at (within 1e-9 relative of) or above n_max."""
    m = settled(t, settle_s)
    rpm = np.abs(np.asarray(n_rev_s, dtype=float)[..., m]) * 60.0
    return 100.0 * np.mean(rpm >= n_max_rpm * (1 - 1e-9), axis=-1)


def summary(t: ArrayLike, x: ArrayLike, u_g: ArrayLike, u_f: ArrayLike, n_rev_s: ArrayLike,
            settle_s: float, setpoint_m: float = 0.0, n_max_rpm: float = N_MAX_RPM,
            n_demand_rev_s: ArrayLike | None = None) -> dict[str, Any]:
    """Every statistic above, as a dict of arrays of the batch shape (floats for one run);
    with ``n_demand_rev_s`` (the unclipped command, rev/s) also ``rpm_demand_max_abs``."""
    m = settled(t, settle_s)
    xs = np.asarray(x, dtype=float)[..., m]
    out = {
        "position_std_m": position_std_m(t, x, settle_s),
        "position_mean_m": np.mean(xs, axis=-1),
        "position_rms_error_m": np.sqrt(np.mean((xs - setpoint_m) ** 2, axis=-1)),
        "ground_velocity_std_mps": ground_velocity_std_mps(t, u_g, settle_s),
        "fluid_velocity_std_mps": fluid_velocity_std_mps(t, u_f, settle_s),
        "drr": drr(t, u_g, u_f, settle_s),
        "rpm_std_norm": rpm_std_norm(t, n_rev_s, settle_s, n_max_rpm),
        "rpm_max_abs": rpm_max_abs(t, n_rev_s, settle_s),
        "pct_time_saturated": pct_time_saturated(t, n_rev_s, settle_s, n_max_rpm),
    }
    if n_demand_rev_s is not None:
        out["rpm_demand_max_abs"] = rpm_max_abs(t, n_demand_rev_s, settle_s)
    if np.ndim(out["drr"]) == 0:
        out = {k: float(v) for k, v in out.items()}
    return out
