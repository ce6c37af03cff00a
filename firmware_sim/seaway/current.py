"""Current (set and drift) from a triangular time-based run (dissertation ch. VIII, Fig. 8.14).

A time-based (TB) run steers a commanded heading at a speed through the water for a set
time per leg. Dead reckoning through the water, using each leg's MEAN MEASURED heading
(commanded heading + the autopilot's mean heading error on that leg) and speed, predicts
where the vehicle would end in still water; the fix at the end of the run differs from it
by the current's displacement. Hence

    current (north, east) = (fix_end - fix_start - sum_legs U_i T_i (cos h_i, sin h_i)) / sum T_i

with h_i = commanded + mean heading error [deg true]. Set = the direction the current flows
TOWARD [deg true]; drift = its speed [m/s]. The short-term check: on each leg the mean of
(velocity over the ground - velocity through the water) in NED, from the DVL bottom track and
the water-relative ADV/log speed rotated by the heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class Leg:
    """One leg: commanded heading [deg true], duration [s], speed through the water [m/s],
    mean heading error (measured - commanded) [deg] on the leg."""

    heading_cmd_deg: float
    duration_s: float
    speed_mps: float
    heading_error_deg: float = 0.0

    @property
    def water_displacement_ne(self) -> NDArray[np.float64]:
        """(north, east) [m] travelled through the water on the leg."""
        h = np.deg2rad(self.heading_cmd_deg + self.heading_error_deg)
        return self.speed_mps * self.duration_s * np.array([np.cos(h), np.sin(h)])


@dataclass(frozen=True)
class Current:
    """velocity_ne (north, east) [m/s]; set_deg: direction TOWARD, deg true; drift_mps."""

    velocity_ne: NDArray[np.float64]

    @property
    def set_deg(self) -> float:
        return float(np.mod(np.rad2deg(np.arctan2(self.velocity_ne[1], self.velocity_ne[0])),
                            360.0))

    @property
    def drift_mps(self) -> float:
        return float(np.hypot(*self.velocity_ne))

    def as_dict(self) -> dict:
        return {"set_toward_deg_true": self.set_deg, "drift_mps": self.drift_mps,
                "north_mps": float(self.velocity_ne[0]), "east_mps": float(self.velocity_ne[1])}


def set_and_drift(legs: list[Leg], fix_start_ne: ArrayLike, fix_end_ne: ArrayLike) -> Current:
    """Current from the closing error of a (triangular) time-based run (module docstring)."""
    if not legs:
        raise ValueError("legs: need at least one leg")
    total = sum(leg.duration_s for leg in legs)
    if not total > 0:
        raise ValueError("legs: total duration must be > 0")
    dr = np.sum([leg.water_displacement_ne for leg in legs], axis=0)
    closing = np.asarray(fix_end_ne, float) - np.asarray(fix_start_ne, float) - dr
    return Current(closing / total)


def legs_from_samples(t: ArrayLike, leg: ArrayLike, heading_cmd_deg: ArrayLike,
                      heading_deg: ArrayLike, speed_mps: ArrayLike) -> list[Leg]:
    """Legs from uniformly sampled run data: ``leg`` index per sample (0, 1, 2, ...),
    commanded and measured heading [deg true], speed through the water [m/s]; each leg's
    duration is its sample count times the sample interval, its heading error the circular
    mean of (measured - commanded)."""
    t, leg = np.asarray(t, float), np.asarray(leg)
    dt = float(np.median(np.diff(t)))
    out = []
    for k in np.unique(leg):
        sel = leg == k
        err = np.deg2rad(np.asarray(heading_deg, float)[sel]
                         - np.asarray(heading_cmd_deg, float)[sel])
        mean_err = float(np.rad2deg(np.arctan2(np.sin(err).mean(), np.cos(err).mean())))
        cmd = np.deg2rad(np.asarray(heading_cmd_deg, float)[sel])
        cmd_deg = float(np.rad2deg(np.arctan2(np.sin(cmd).mean(), np.cos(cmd).mean())))
        out.append(Leg(cmd_deg, dt * int(sel.sum()), float(np.mean(np.asarray(speed_mps)[sel])),
                       mean_err))
    return out


def leg_averages(leg: ArrayLike, ground_ne: ArrayLike, heading_deg: ArrayLike,
                 speed_mps: ArrayLike) -> list[Current]:
    """Short-term current per leg: mean over the leg of ground velocity (north, east) [m/s]
    minus the through-water velocity speed (cos h, sin h)."""
    leg = np.asarray(leg)
    g = np.asarray(ground_ne, float)
    h = np.deg2rad(np.asarray(heading_deg, float))
    water = np.asarray(speed_mps, float)[:, None] * np.stack([np.cos(h), np.sin(h)], axis=1)
    return [Current((g[leg == k] - water[leg == k]).mean(axis=0)) for k in np.unique(leg)]
