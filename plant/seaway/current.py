"""Steady, depth-uniform current.

Direction convention: currents are given by the direction they flow TOWARD, degrees true
(clockwise from north) - the oceanographic convention, opposite to the "from" convention of
waves and wind. A current "toward 090" carries water east.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from plant.checks import finite, nonnegative


@dataclass(frozen=True)
class SteadyCurrent:
    """A uniform, steady current of ``speed`` [m/s] flowing toward ``direction_to_deg``.

    ``speed`` must be >= 0; a current "of -0.1 m/s" along some axis is a 0.1 m/s current
    toward the opposite bearing (direction_to_deg + 180).
    """

    speed: float
    direction_to_deg: float = 0.0

    def __post_init__(self) -> None:
        sp = float(nonnegative("speed", self.speed))
        dr = float(finite("direction_to_deg", self.direction_to_deg))
        object.__setattr__(self, "speed", sp)
        object.__setattr__(self, "direction_to_deg", dr)

    def velocity_ned(self) -> NDArray[np.float64]:
        """(3,) NED velocity [m/s]; the down component is 0."""
        r = np.deg2rad(self.direction_to_deg)
        return np.array([self.speed * np.cos(r), self.speed * np.sin(r), 0.0])

    def velocity(
        self, t: ArrayLike, north: ArrayLike, east: ArrayLike, depth: ArrayLike
    ) -> NDArray[np.float64]:
        """Same signature and shape as :meth:`Seaway.velocity`: broadcast(...) + (3,) NED."""
        shape = np.broadcast_shapes(
            *(np.shape(finite(n, v)) for n, v in
              (("t", t), ("north", north), ("east", east), ("depth", depth)))
        )
        nonnegative("depth", depth)  # m, positive down
        return np.broadcast_to(self.velocity_ned(), shape + (3,)).copy()

    def along_track(self, heading_deg: ArrayLike) -> NDArray[np.float64] | float:
        """Current component along a vehicle heading [deg true] (body x) [m/s]."""
        psi = np.deg2rad(finite("heading_deg", heading_deg))
        v = self.velocity_ned()
        out = v[0] * np.cos(psi) + v[1] * np.sin(psi)
        return float(out) if np.ndim(out) == 0 else out
