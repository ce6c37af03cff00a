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
