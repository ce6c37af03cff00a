"""What the plant integrates, in plain parameters: the :class:`World` (vehicle parameters,
placement, water field, faults, yaw model) and the water fields a world can carry.

A water field is ``(t s, north m, east m, depth m) -> (velocity NED (3,) m/s, acceleration
NED (3,) m/s^2)``.  The fields here take numbers and arrays, never a scenario: the
scenario's seas are turned into them by :func:`hil.world.world_from_scenario` (plant/ never
imports hil/).

* :func:`still_water_field` - a steady uniform current only;
* :class:`GridWater` - a synthesised :class:`plant.seaway.synthesis.Seaway` plus a current,
  at a fixed point, on the grid of RK4 stage times;
* :class:`SeawayWater` - a synthesised seaway plus a current evaluated directly at the
  point asked (float64, vectorised over points and components): the 6-DOF plant's sea,
  met where the vehicle is;
* :class:`RecordWater` - a recorded sea's velocity and acceleration at a fixed point plus a
  current, as a cubic Hermite interpolant from an offset inside the record.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from plant import vehicle
from plant import yaw as plant_yaw
from plant.vehicle import VehicleParams

if TYPE_CHECKING:  # the 6-DOF model (numba) is imported only by a plant that flies it
    from plant.sixdof import SixDofParams

WaterField = Callable[[float, float, float, float], tuple[np.ndarray, np.ndarray]]
"""``(t s, north m, east m, depth m) -> (velocity NED (3,) m/s, acceleration NED (3,) m/s^2)``;
given arrays (the 6-DOF plant's RK4 stage points, (P,)) the fields here answer (P, 3) or a
(3,) that broadcasts (still water)."""


def still_water_field(current_ned=(0.0, 0.0, 0.0)) -> WaterField:
    """A water field with only a steady uniform current (m/s NED)."""
    c = np.asarray(current_ned, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"current_ned: need 3 finite components (m/s NED), got {current_ned!r}")

    def water(t: float, north: float, east: float, depth: float):
        return c.copy(), np.zeros(3)

    return water


class GridWater:
    """Water field of a :class:`plant.seaway.synthesis.Seaway` plus a steady current (m/s
    NED), evaluated exactly at the fixed ``point`` (north m, east m, depth m), as the
    in-process study does, on the grid of RK4 stage times t_j = j * ``grid_s``.

    The kinematics are computed ``chunk`` grid points at a time in one vectorised call
    (per-call evaluation costs ~0.7 ms for 256 components, a chunk of 4096 about as much
    per point as 1/100 of that); a time off the grid is evaluated directly.
    """

    def __init__(self, seaway, current: np.ndarray, point: tuple[float, float, float],
                 grid_s: float, chunk: int = 4096) -> None:
        self.seaway, self.current = seaway, np.asarray(current, float)
        self.point, self.h, self.chunk = point, float(grid_s), int(chunk)
        self._j0 = -1
        self._vel = self._acc = np.zeros((0, 3))

    def _exact(self, t) -> tuple[np.ndarray, np.ndarray]:
        kin = self.seaway.kinematics(t, *self.point)
        vel = np.asarray(kin.velocity, float).reshape(-1, 3) + self.current
        return vel, np.asarray(kin.acceleration, float).reshape(-1, 3)

    def __call__(self, t: float, north: float, east: float, depth: float):
        if type(t) is not float and np.ndim(t):  # several times (the 6-DOF plant's stage
            # times): one by one
            pairs = [self(tj, north, east, depth) for tj in np.ravel(t).tolist()]
            return (np.array([p[0] for p in pairs]).reshape(np.shape(t) + (3,)),
                    np.array([p[1] for p in pairs]).reshape(np.shape(t) + (3,)))
        s = t / self.h
        j = int(round(s))
        if abs(s - j) > 1e-6 or j < 0:
            vel, acc = self._exact(t)
            return vel[0], acc[0]
        if not self._j0 <= j < self._j0 + len(self._vel):
            self._j0 = j
            self._vel, self._acc = self._exact((j + np.arange(self.chunk)) * self.h)
        i = j - self._j0
        return self._vel[i].copy(), self._acc[i].copy()


class SeawayWater:
    """Water field of a :class:`plant.seaway.synthesis.Seaway` plus a steady current
    ``current`` (m/s NED), evaluated exactly at the points asked: ``t`` (s), ``north``,
    ``east`` (m), ``depth`` (m below still water, clipped into the water column) broadcast
    together; returns velocity and acceleration (..., 3) NED (m/s, m/s^2).

    The Airy sums of plant.seaway.synthesis in plain float64 (phase chi per point and
    component, one cos and one sin pass, the depth factors Fc/Fs per point, seven dot
    products): for the handful of RK4 stage points of one control period this costs tens
    of microseconds, where :meth:`Seaway.kinematics` (chunked float32 kernel for long
    series) costs milliseconds per call.
    """

    def __init__(self, seaway, current) -> None:
        self.seaway = seaway
        self.current = np.asarray(current, float)
        cb, sb = -np.cos(seaway.direction_from), -np.sin(seaway.direction_from)
        self._kn, self._ke = seaway.k * cb, seaway.k * sb
        aw = seaway.amplitude * seaway.omega
        aw2 = aw * seaway.omega
        # weights of [Fc cos, Fc sin, Fs sin, Fs cos] -> (uN, uE), (aN, aE), uD, aD
        self._w_cos_c = np.stack([aw * cb, aw * sb], axis=1)
        self._w_sin_c = np.stack([aw2 * cb, aw2 * sb], axis=1)
        self._w_sin_s, self._w_cos_s = -aw, aw2
        kh = seaway.k * seaway.water_depth
        self._e2kh = np.exp(-2.0 * kh)
        self._den = -np.expm1(-2.0 * kh)

    def __call__(self, t, north, east, depth):
        sw = self.seaway
        t, north, east, depth = (np.asarray(x, float)[..., None]
                                 for x in (t, north, east, depth))
        chi = north * self._kn + east * self._ke - t * sw.omega + sw.phase
        c, s = np.cos(chi), np.sin(chi)
        # Fc, Fs = (e^{-kd} +/- e^{-k(2h-d)}) / (1 - e^{-2kh}) with one exp per point
        a = np.exp(-sw.k * np.clip(depth, 0.0, sw.water_depth))
        b = np.divide(self._e2kh, a, out=np.zeros(a.shape), where=a > 0)
        fc, fs = (a + b) / self._den, (a - b) / self._den
        cc, sc = c * fc, s * fc
        vel = np.empty(chi.shape[:-1] + (3,))
        acc = np.empty_like(vel)
        vel[..., :2] = cc @ self._w_cos_c
        vel[..., 2] = (s * fs) @ self._w_sin_s
        acc[..., :2] = sc @ self._w_sin_c
        acc[..., 2] = (c * fs) @ self._w_cos_s
        return vel + self.current, acc


class RecordWater:
    """Water field of a recorded sea plus a steady current: the record's NED velocity
    (m/s) and acceleration (m/s^2) at one point, ``velocity``/``acceleration`` (N, 3) at
    times ``t_s`` (N,), interpolated in time (cubic Hermite, the acceleration record as the
    derivative), from ``t0_s`` s into the record.  Position-independent (the hull moves
    centimetres)."""

    def __init__(self, t_s: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray,
                 t0_s: float, current: np.ndarray) -> None:
        from scipy.interpolate import CubicHermiteSpline

        self.t0 = float(t0_s)
        self.current = np.asarray(current, float)
        self._spline = CubicHermiteSpline(t_s, velocity, acceleration, axis=0)

    def __call__(self, t: float, north: float, east: float, depth: float):
        tt = self.t0 + t
        return self._spline(tt) + self.current, self._spline(tt, 1)


@dataclass(frozen=True)
class World:
    """What the plant integrates: vehicle parameters, placement and the water field.

    heading_deg: surge axis (deg true); north_m/east_m: position of X = 0; depth_m: below
    the still-water level; water_depth_m: to the seabed.  temperature_c, salinity_ppt,
    battery_v: the nominal instrument environment.  yaw: the hovering yaw model's
    coefficients (:func:`plant.yaw.thrusters`) to integrate the heading, or None (the
    heading stays ``heading_deg``).  faults: scheduled physical faults
    (objects with ``kind``, ``target``, ``params``, ``active(t)``, e.g.
    :class:`hil.faults.FaultSpec`), applied through :mod:`plant.faults` at the start of
    every period: shaft_stopped / shaft_freewheel / thrust_loss, current_step,
    buoyancy_change, low_battery, leak; other kinds are not the plant's and are ignored.
    targets: fixed reflectors of the world (:class:`drivers.truth.Reflector`, NED m), the
    objects a scanning sonar sees; the dynamics ignore them (the vehicle cannot hit them).
    sixdof: the 6-DOF model's parameters (:class:`plant.sixdof.SixDofParams`, its
    ``vehicle`` the same as ``params``) to step the 6-DOF vehicle instead of the surge
    model, or None (the surge model).
    """

    water: WaterField = field(default_factory=still_water_field)
    params: VehicleParams = field(default_factory=VehicleParams)
    initial_state: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    heading_deg: float = 0.0
    north_m: float = 0.0
    east_m: float = 0.0
    depth_m: float = 10.0
    water_depth_m: float = 45.0
    faults: tuple[Any, ...] = ()
    temperature_c: float = 14.0
    salinity_ppt: float = 33.5
    battery_v: float = 24.0
    yaw: plant_yaw.ThrusterYawParams | None = None
    targets: tuple[Any, ...] = ()
    sixdof: SixDofParams | None = None

    def __post_init__(self) -> None:
        for i, r in enumerate(self.targets):
            if not 0.0 <= r.depth_m < self.water_depth_m:
                raise ValueError(f"targets[{i}].depth_m: {r.depth_m} m must lie in [0, "
                                 f"water_depth_m {self.water_depth_m} m)")
        if not 0.0 <= self.depth_m < self.water_depth_m:
            raise ValueError(f"depth_m: {self.depth_m} m must lie in [0, water_depth_m "
                             f"{self.water_depth_m} m)")
        if len(self.initial_state) != vehicle.STATE_SIZE:
            raise ValueError(f"initial_state: need {vehicle.STATE_SIZE} values "
                             f"[X, u_r, F, n_port, n_stbd]")
        if self.sixdof is not None and self.sixdof.vehicle != self.params:
            raise ValueError("sixdof.vehicle: must be World.params (one hull, one set of "
                             "shafts for the 6-DOF model and the motor controllers)")
