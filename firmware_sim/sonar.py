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
"""

from __future__ import annotations

from dataclasses import dataclass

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
