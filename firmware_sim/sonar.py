"""Scanning-sonar target identification (dissertation Appendix D: returns thresholded above
10, clusters of contiguous high returns reduced to centroids, small groups ignored).

Input: one sweep as a polar image ``intensity[bearing, bin]`` (bearings [deg clockwise from
the bow], bin i centred at (i + 0.5) range / nbins), the vehicle position (north, east) [m]
and heading [deg true]. Steps:

1. threshold: cells with intensity > ``threshold`` (default 10) are "high";
2. contiguous clusters: scipy.ndimage.label with 4-connectivity (adjacent bearing or
   adjacent bin); the image is first rolled so that it starts at a bearing with no high
   cell, so a cluster across the bow (the 0/360 seam) stays one;
3. size limits: clusters of fewer than ``min_cells`` (noise specks) or more than
   ``max_cells`` cells (a wall, the seabed) are rejected and counted;
4. centroid: the intensity-weighted mean of the cells' positions in north/east.

The range of a bin is the sonar's slant range: a target off the head's horizontal plane
(inside the 24 deg vertical beam) is placed at its slant range.

Sweeps from a ping stream: :func:`sweep_image` (the last full turn of a list of pings, for
the offline command) and :class:`SweepAssembler` (turn by turn, online: the firmware's
sonar task, firmware_sim/tasks/sonar.py). Pings are :class:`drivers.sonar.Ping` s
(``bearing_deg``, ``range_m``, ``step_deg``, ``nbins``, ``intensity``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

DEFAULT_THRESHOLD = 10
DEFAULT_MIN_CELLS = 4
DEFAULT_MAX_CELLS = 400


@dataclass(frozen=True)
class SonarTarget:
    """A cluster: centroid (north, east) [m], its range [m] and true bearing [deg] from the
    vehicle, number of cells, peak intensity."""

    north_m: float
    east_m: float
    range_m: float
    bearing_true_deg: float
    cells: int
    peak: int


@dataclass(frozen=True)
class ClusterResult:
    targets: list[SonarTarget]
    rejected_small: int
    rejected_large: int


def find_targets(bearings_deg: ArrayLike, intensity: ArrayLike, range_m: float,
                 vehicle_ne: tuple[float, float] = (0.0, 0.0), heading_deg: float = 0.0,
                 threshold: float = DEFAULT_THRESHOLD, min_cells: int = DEFAULT_MIN_CELLS,
                 max_cells: int = DEFAULT_MAX_CELLS) -> ClusterResult:
    """Targets of one sweep (module docstring). ``bearings_deg`` (nb,) increasing."""
    b = np.asarray(bearings_deg, dtype=float)
    img = np.asarray(intensity, dtype=float)
    if img.ndim != 2 or img.shape[0] != b.size:
        raise ValueError(f"intensity: need (bearings, bins) = ({b.size}, n), got {img.shape}")
    high = img > threshold
    quiet = np.flatnonzero(~high.any(axis=1))
    shift = int(quiet[0]) if quiet.size else 0
    high, img_r, b_r = (np.roll(x, -shift, axis=0) for x in (high, img, b))
    labels, n = ndimage.label(high)
    nbins = img.shape[1]
    r = (np.arange(nbins) + 0.5) * range_m / nbins
    targets, small, large = [], 0, 0
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        mask = labels[sl] == k
        cells = int(mask.sum())
        if cells < min_cells:
            small += 1
            continue
        if cells > max_cells:
            large += 1
            continue
        w = np.where(mask, img_r[sl], 0.0)
        brg = np.deg2rad(heading_deg + b_r[sl[0]])[:, None]
        rr = r[sl[1]][None, :]
        north = float((w * rr * np.cos(brg)).sum() / w.sum()) + vehicle_ne[0]
        east = float((w * rr * np.sin(brg)).sum() / w.sum()) + vehicle_ne[1]
        dn, de = north - vehicle_ne[0], east - vehicle_ne[1]
        targets.append(SonarTarget(north, east, float(np.hypot(dn, de)),
                                   float(np.degrees(np.arctan2(de, dn)) % 360.0), cells,
                                   int(img_r[sl][mask].max())))
    return ClusterResult(sorted(targets, key=lambda t: t.range_m), small, large)


def sweep_image(pings: Sequence[Any]) -> tuple[np.ndarray, np.ndarray, float]:
    """(bearings [deg], intensity image (bearings, bins), range [m]) of the LAST full turn
    of ``pings`` (those with the last ping's range, bins and step); ValueError if there is
    none."""
    if not pings:
        raise ValueError("no valid sonar frame found")
    last = pings[-1]
    same = [p for p in pings if (p.range_m, p.nbins, p.step_deg) ==
            (last.range_m, last.nbins, last.step_deg)]
    per_turn = int(round(360.0 / last.step_deg))
    if len(same) < per_turn:
        raise ValueError(f"{len(same)} pings, a full sweep needs {per_turn}")
    turn = same[-per_turn:]
    order = np.argsort([p.bearing_deg for p in turn])
    return (np.array([turn[i].bearing_deg for i in order]),
            np.stack([turn[i].intensity for i in order]), last.range_m)


class SweepAssembler:
    """Pings -> complete turns, online. A turn is the pings from one bearing wrap (the
    head starts each ``GO`` at the bow) to the next, all with the same range, bins and
    step; it is complete with 360 / step pings of distinct bearings. :meth:`add` returns
    (bearings, image, range) when a ping completes a turn, else None; a turn cut short (lost
    frames, a setting changed) is dropped and counted in :attr:`partial`."""

    def __init__(self) -> None:
        self.turn: list[Any] = []
        self.complete = 0
        self.partial = 0

    def add(self, ping: Any) -> tuple[np.ndarray, np.ndarray, float] | None:
        t = self.turn
        if t and (ping.bearing_deg <= t[-1].bearing_deg or (ping.range_m, ping.nbins,
                                                            ping.step_deg) !=
                  (t[-1].range_m, t[-1].nbins, t[-1].step_deg)):
            self.partial += 1
            t.clear()
        t.append(ping)
        if len(t) < int(round(360.0 / ping.step_deg)):
            return None
        out = (np.array([p.bearing_deg for p in t]), np.stack([p.intensity for p in t]),
               float(ping.range_m))
        t.clear()
        self.complete += 1
        return out
