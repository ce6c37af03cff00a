"""Body-frame velocities -> North-East-Down (dissertation eq. 2.8) for the seaway estimator.

Body axes (forward, starboard, down); heading psi [deg true, clockwise from north], pitch
theta [deg, bow up positive], roll phi [deg, starboard down positive]: the aerospace
z-y-x Euler sequence, v_NED = Rz(psi) Ry(theta) Rx(phi) v_body (scipy's
Rotation.from_euler("ZYX", [psi, theta, phi])).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation


def body_to_ned(v_body: ArrayLike, heading_deg: ArrayLike, pitch_deg: ArrayLike = 0.0,
                roll_deg: ArrayLike = 0.0) -> NDArray[np.float64]:
    """(N, 3) body-frame vectors -> (N, 3) NED, angles per sample (broadcast) in degrees."""
    v = np.atleast_2d(np.asarray(v_body, dtype=float))
    if v.shape[-1] != 3:
        raise ValueError(f"v_body: need (N, 3) body vectors, got shape {v.shape}")
    n = v.shape[0]
    ang = np.stack([np.broadcast_to(np.asarray(a, dtype=float), (n,))
                    for a in (heading_deg, pitch_deg, roll_deg)], axis=1)
    if not np.all(np.isfinite(ang)):
        raise ValueError("heading_deg: heading, pitch and roll must be finite")
    return Rotation.from_euler("ZYX", ang, degrees=True).apply(v)


def earth_channels(t: ArrayLike, adv_body: ArrayLike, heading_deg: ArrayLike,
                   pitch_deg: ArrayLike, roll_deg: ArrayLike, dvl_body: ArrayLike
                   ) -> tuple[float, NDArray, NDArray, NDArray, tuple[float, float]]:
    """ADV samples -> uniformly sampled Earth-frame water velocity for the estimator.

    ``adv_body`` (N, 3): water relative to the probe, body axes [m/s]; ``dvl_body`` (N, 3):
    the vehicle over the ground, body axes [m/s] (zeros without bottom lock); angles per
    sample [deg]; ``t`` (N,) increasing sample times [s]. The water over the ground is
    R (adv + dvl), rotated per sample, then linearly interpolated onto a uniform grid at the
    samples' mean rate. Returns (fs [Hz], up, east, north [m/s], mean vehicle velocity over
    the ground (north, east) [m/s]).
    """
    t = np.asarray(t, dtype=float)
    if t.size < 8 or np.any(np.diff(t) <= 0):
        raise ValueError(f"t: need >= 8 increasing sample times, got {t.size}")
    adv, dvl = np.asarray(adv_body, float), np.asarray(dvl_body, float)
    ground = body_to_ned(dvl, heading_deg, pitch_deg, roll_deg)
    water = body_to_ned(adv + dvl, heading_deg, pitch_deg, roll_deg)
    fs = (t.size - 1) / (t[-1] - t[0])
    grid = t[0] + np.arange(t.size) / fs
    n, e, d = (np.interp(grid, t, water[:, i]) for i in range(3))
    return fs, -d, e, n, (float(ground[:, 0].mean()), float(ground[:, 1].mean()))
