"""A scenario (hil.scenario) turned into the plant process's :class:`plant.server.World`.

The sea is the same object the in-process study builds for the same seed
(:func:`hil.study.build_seaway` with SeedSequence(seed) child 0), so a lockstep HIL run and
``phoenix-hil sim`` see the same waves.  Differences from the study, by design:

* the plant evaluates the wave kinematics exactly at every RK4 stage time (the study
  interpolates a Hermite grid between the ticks: differences of order 1e-5 of the wave
  amplitude); both evaluate at the fixed scenario point, not following the hull's
  centimetres of surge;
* the propulsion is always the flown voltage chain (plant.vehicle: voltage -> motor lag
  -> shaft speed -> thrust), since the HIL link carries motor voltages;
* a recorded sea (``sea.kind = "record"``, e.g. harbor-buoy) is the record's NED velocity
  and acceleration at the vehicle depth (hil.study's FFT depth transfer of the scaled buoy
  displacements), as a cubic Hermite interpolant started at the same seed-drawn offset
  inside the record as the study's (:class:`RecordWater`).

The steady current is ``current.speed_mps`` toward ``current.direction_to_deg`` (NED).
``heading.yaw`` turns the plant's yaw on (plant.yaw's hovering model, hil.heading_hold).
``vehicle.model = "6dof"`` makes the plant step the 6-DOF vehicle (plant.sixdof, the same
hull and shafts; the yaw is then its own, the firmware's heading hold unchanged).
"""

from __future__ import annotations

import math

import numpy as np

from hil.scenario import Scenario
from plant import vehicle
from plant.server import World, still_water_field


def current_ned(s: Scenario) -> np.ndarray:
    """The steady current (m/s, NED) of the scenario."""
    d = math.radians(s.current.direction_to_deg)
    return np.array([s.current.speed_mps * math.cos(d), s.current.speed_mps * math.sin(d), 0.0])


class GridWater:
    """Water field of a :class:`plant.seaway.synthesis.Seaway` plus a steady current,
    evaluated exactly at the fixed scenario point (``north``, ``east``, ``depth``), as the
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


class RecordWater:
    """Water field of a recorded sea plus a steady current: the record's NED velocity
    (m/s) and acceleration (m/s^2) at the scenario point, interpolated in time (cubic
    Hermite, the acceleration record as the derivative), from ``t0`` s into the record.
    Position-independent, like the study's (the hull moves centimetres)."""

    def __init__(self, s: Scenario, current: np.ndarray, rng: np.random.Generator,
                 duration_s: float) -> None:
        from scipy.interpolate import CubicHermiteSpline

        from hil import study

        tr, vel, acc = study.record_kinematics(s)
        span = tr[-1] - duration_s
        if span < 0:
            raise ValueError(f"run.duration_s: {duration_s:.0f} s is longer than the "
                             f"recorded sea ({tr[-1]:.0f} s)")
        self.t0 = float(rng.uniform(0.0, span))  # the draw hil.study makes for this seed
        self.current = np.asarray(current, float)
        self._spline = CubicHermiteSpline(tr, vel, acc, axis=0)

    def __call__(self, t: float, north: float, east: float, depth: float):
        tt = self.t0 + t
        return self._spline(tt) + self.current, self._spline(tt, 1)


def world_from_scenario(s: Scenario, seed: int | None = None,
                        substeps: int | None = None, faults: tuple = ()) -> World:
    """The plant's world for scenario ``s`` (seed default ``s.run.seed``; ``substeps``:
    RK4 steps per control period the plant will use, default ``run.plant_substeps``;
    ``faults``: scheduled physical faults, see :class:`plant.server.World`)."""
    from hil import study
    from hil.study_plant import surge_params

    seed = s.run.seed if seed is None else int(seed)
    cur = current_ned(s)
    if s.sea.kind == "none":
        water = still_water_field(cur)
    elif s.sea.kind in ("regular", "spectrum"):
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[0])
        grid = 1.0 / (s.run.control_rate_hz * 2 * (substeps or s.run.plant_substeps))
        water = GridWater(study.build_seaway(s, rng), cur,
                          (s.vehicle.north_m, s.vehicle.east_m, s.vehicle.depth_m), grid)
    elif s.sea.kind == "record":
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[0])
        water = RecordWater(s, cur, rng, s.run.duration_s)
    else:
        raise ValueError(f"sea.kind: {s.sea.kind!r} is not served by the plant process "
                         f"(supported: none, regular, spectrum, record)")
    params = vehicle.VehicleParams(surge=surge_params(s))
    v = s.vehicle
    x0 = s.run.initial_position_m
    if s.controller.name != "none":  # start holding station in the mean current, as sim does
        h = math.radians(v.heading_deg)
        u_c = float(cur[0] * math.cos(h) + cur[1] * math.sin(h))
        state, _ = vehicle.holding_state(u_c, params, x=x0)
    else:
        state = vehicle.initial_state(x=x0)
    from hil.heading_hold import plant_yaw_params

    six = None
    if v.model == "6dof":
        from plant.sixdof import SixDofParams

        six = SixDofParams(vehicle=params)
    return World(water=water, params=params, initial_state=tuple(map(float, state)),
                 heading_deg=v.heading_deg, north_m=v.north_m, east_m=v.east_m,
                 depth_m=v.depth_m, water_depth_m=s.sea.water_depth_m,
                 faults=tuple(faults), yaw=None if six else plant_yaw_params(s), sixdof=six)
