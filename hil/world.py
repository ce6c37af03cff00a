"""A scenario (hil.scenario) turned into the world the vehicle meets: the sea, the current,
the hull and where the run starts - for the plant process and the in-process study alike.

Both sides draw the same sea from the same seed: :func:`hil.seeds.sea_rng` draws the random
phases of a synthesised sea (:func:`build_seaway`) or the start offset inside a recorded
sea (:func:`record_offset`), so a lockstep HIL run and ``phoenix-hil sim`` see the same waves.

* The plant process gets a :class:`plant.world.World` (:func:`world_from_scenario`): the
  water field in NED (:class:`plant.world.GridWater` at the fixed point for the surge
  model, :class:`plant.world.SeawayWater` at the hull for the 6-DOF model,
  :class:`plant.world.RecordWater` or a still current), the flown voltage chain's
  :func:`vehicle_params` (the HIL link carries motor voltages), the initial state, the
  placement and the yaw model.
* The study gets the along-hull disturbance u_f, du_f/dt of each seed on its grid of RK4
  stage times (:func:`disturbance_for_seeds`, a :class:`GridDisturbance`) and the hull's
  :func:`surge_params`.

Differences between the two, by design: the plant evaluates the wave kinematics exactly at
every RK4 stage time, the study interpolates a Hermite grid between the ticks
(:func:`hermite_fill`: differences of order 1e-5 of the wave amplitude); both evaluate at
the fixed scenario point, not following the hull's centimetres of surge.  The 6-DOF
vehicle (``vehicle.model = "6dof"``), which flies missions hundreds of metres long, meets
a synthesised sea where it is (:class:`plant.world.SeawayWater`, evaluated at the hull at
every RK4 stage time); a recorded sea stays the single point of the buoy record for it too.
A recorded sea (``sea.kind = "record"``, e.g. harbor-buoy) is the record's NED velocity
and acceleration at the vehicle depth (:func:`record_kinematics`: the FFT depth transfer
of the scaled buoy displacements, chapter III.E).

The steady current is ``current.speed_mps`` toward ``current.direction_to_deg`` (NED).
``heading.yaw`` turns the plant's yaw on (plant.yaw's hovering model, hil.heading_hold).
The fixed objects ``[[world.targets]]`` are the world's :class:`drivers.truth.Reflector` s
(:func:`world_targets`; the device bridge's sonar emulator gets the same objects from it).
``vehicle.model = "6dof"`` makes the plant step the 6-DOF vehicle (plant.sixdof, the same
hull and shafts; the yaw is then its own, the firmware's heading hold unchanged).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hil.scenario import Scenario
from hil.seeds import sea_rng
from plant import vehicle
from plant.world import GridWater, RecordWater, SeawayWater, World, still_water_field

# ---------------------------------------------------------------- seeds, current, hull


def current_ned(s: Scenario) -> np.ndarray:
    """The steady current (m/s, NED) of the scenario (the plant's
    :meth:`plant.seaway.current.SteadyCurrent.velocity_ned`)."""
    from plant.seaway.current import SteadyCurrent

    return SteadyCurrent(s.current.speed_mps, s.current.direction_to_deg).velocity_ned()


def hull_axis(heading_deg: float) -> np.ndarray:
    """Unit vector of the surge axis in NED for a heading in degrees true."""
    psi = math.radians(heading_deg)
    return np.array([math.cos(psi), math.sin(psi), 0.0])


def current_along_hull(s: Scenario) -> float:
    """The steady current's component along the hull (m/s, positive ahead)."""
    from plant.seaway.current import SteadyCurrent

    c = SteadyCurrent(s.current.speed_mps, s.current.direction_to_deg)
    return float(c.along_track(s.vehicle.heading_deg))


def surge_params(s: Scenario):
    """plant.surge.SurgeParams of the scenario's hull (``vehicle.hull``)."""
    from plant.surge import SurgeParams

    if s.vehicle.hull == "eq2.94":
        return SurgeParams(net_buoyancy_n=0.0, astern_efficiency=1.0)
    return SurgeParams()


def vehicle_params(s: Scenario) -> vehicle.VehicleParams:
    """plant.vehicle.VehicleParams of the scenario: its hull behind the flown voltage chain
    (voltage -> motor lag -> shaft speed -> thrust)."""
    return vehicle.VehicleParams(surge=surge_params(s))


def shaft_bench(shafts, step_v: float = 0.5) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per shaft of ``shafts`` (plant.propulsion.ShaftParams), the (voltage V, steady shaft
    speed rev/s) pairs "measured" on the plant's propulsion model
    (plant.propulsion.steady_shaft_speed) every ``step_v`` volts up to 24 V, outside the
    breakaway band: the bench data the firmware's cubic speed -> voltage maps are fitted
    to (chapter IV.E), by the HIL firmware and the study's motor plant alike."""
    from plant.propulsion import steady_shaft_speed

    volts = np.arange(step_v, 24.0 + 1e-9, step_v)
    out = []
    for shaft in shafts:
        speeds = np.asarray(steady_shaft_speed(volts, shaft))
        turning = speeds > 0
        out.append((volts[turning], speeds[turning]))
    return out


def plant_yaw_params(s: Scenario):
    """plant.yaw.ThrusterYawParams for the plant, or None without ``heading.yaw``."""
    from plant import yaw

    return yaw.thrusters() if s.heading.yaw else None


# ---------------------------------------------------------------- the sea


def build_seaway(s: Scenario, rng: np.random.Generator):
    """The :mod:`plant.seaway` object of a ``regular`` or ``spectrum`` scenario (``rng``:
    :func:`hil.seeds.sea_rng` of the run's seed draws a spectrum's random phases)."""
    from plant.seaway.synthesis import Seaway

    sea = s.sea
    if sea.kind == "regular":
        return Seaway.regular(sea.height_m, sea.period_s, sea.water_depth_m,
                              direction_from_deg=sea.direction_from_deg)
    kw: dict[str, Any] = {"hs": sea.hs_m}
    if sea.tp_s > 0:
        kw["tp"] = sea.tp_s
    if sea.n_dir > 1:
        kw["spreading_s"] = sea.spreading_s
    return Seaway.from_spectrum(sea.spectrum, sea.water_depth_m, rng, n_freq=sea.n_freq,
                                n_dir=sea.n_dir, direction_from_deg=sea.direction_from_deg,
                                **kw)


def _record(s: Scenario):
    """(t_s, x_east, y_north, z_up) of the scenario's displacement record."""
    from hil.scenario import record_path
    from plant.seaway.record import load_spotter_csv

    return load_spotter_csv(record_path(s.sea))


def record_scale(s: Scenario) -> float:
    """The factor on the record's displacements: ``record_hs_m / (4 std(z))`` when
    ``record_hs_m`` > 0, else ``record_scale`` (1 for other sea kinds)."""
    if s.sea.kind != "record":
        return 1.0
    if s.sea.record_hs_m > 0:
        return s.sea.record_hs_m / (4.0 * float(np.std(_record(s)[3])))
    return s.sea.record_scale


def record_kinematics(s: Scenario):
    """(t (N,), velocity (N, 3), acceleration (N, 3)) NED at the vehicle depth of the scaled
    record, by the plant's FFT depth transfer (chapter III.E)."""
    from plant.seaway.record import sample_rate, velocity_from_displacements

    t, x, y, z = _record(s)
    fs = sample_rate(t)
    k = record_scale(s)
    args = (k * x, k * y, k * z, fs, s.vehicle.depth_m, s.sea.water_depth_m)
    vel = velocity_from_displacements(*args, cutoff_hz=s.sea.record_cutoff_hz)
    acc = velocity_from_displacements(*args, cutoff_hz=s.sea.record_cutoff_hz, derivative=1)
    return np.arange(len(t)) / fs, vel, acc


def record_offset(record_s: float, duration_s: float, rng: np.random.Generator) -> float:
    """The run's start (s) inside a record ``record_s`` s long: uniform over the starts that
    leave ``duration_s`` of record, drawn from ``rng`` (:func:`hil.seeds.sea_rng`)."""
    span = record_s - duration_s
    if span < 0:
        raise ValueError(f"run.duration_s: {duration_s:.0f} s is longer than the recorded sea "
                         f"({record_s:.0f} s)")
    return float(rng.uniform(0.0, span))


# ---------------------------------------------------------------- the plant process's world


def water_field(s: Scenario, seed: int, substeps: int):
    """The plant's water field (NED, :mod:`plant.world`) of scenario ``s`` for ``seed``,
    gridded for ``substeps`` RK4 steps per control period."""
    cur = current_ned(s)
    if s.sea.kind == "none":
        return still_water_field(cur)
    if s.sea.kind in ("regular", "spectrum"):
        if s.vehicle.model == "6dof":  # met where the vehicle is (plant.sixdof_plant)
            return SeawayWater(build_seaway(s, sea_rng(seed)), cur)
        grid = 1.0 / (s.run.control_rate_hz * 2 * substeps)
        return GridWater(build_seaway(s, sea_rng(seed)), cur,
                         (s.vehicle.north_m, s.vehicle.east_m, s.vehicle.depth_m), grid)
    if s.sea.kind == "record":
        tr, vel, acc = record_kinematics(s)
        t0 = record_offset(tr[-1], s.run.duration_s, sea_rng(seed))
        return RecordWater(tr, vel, acc, t0, cur)
    raise ValueError(f"sea.kind: {s.sea.kind!r} is not served by the plant process "
                     f"(supported: none, regular, spectrum, record)")


def world_targets(s: Scenario) -> tuple:
    """The world's fixed reflectors (``[[world.targets]]``) as
    :class:`drivers.truth.Reflector` s, NED m; a target without ``depth_m`` lies at the
    vehicle's depth."""
    from drivers.truth import Reflector

    return tuple(Reflector(t.north_m, t.east_m,
                           s.vehicle.depth_m if math.isnan(t.depth_m) else t.depth_m,
                           t.radius_m, t.reflectivity) for t in s.world.targets)


def world_from_scenario(s: Scenario, seed: int | None = None,
                        substeps: int | None = None, faults: tuple = ()) -> World:
    """The plant's world for scenario ``s`` (seed default ``s.run.seed``; ``substeps``:
    RK4 steps per control period the plant will use, default ``run.plant_substeps``;
    ``faults``: scheduled physical faults, see :class:`plant.world.World`).  A controlled
    run starts holding station in the mean current, as ``sim`` does; free drift at rest."""
    seed = s.run.seed if seed is None else int(seed)
    water = water_field(s, seed, substeps or s.run.plant_substeps)
    params = vehicle_params(s)
    v = s.vehicle
    x0 = s.run.initial_position_m
    if s.controller.name != "none":
        cur = current_ned(s)
        h = math.radians(v.heading_deg)
        u_c = float(cur[0] * math.cos(h) + cur[1] * math.sin(h))
        state, _ = vehicle.holding_state(u_c, params, x=x0)
    else:
        state = vehicle.initial_state(x=x0)
    six = None
    if v.model == "6dof":
        from plant.sixdof import SixDofParams

        six = SixDofParams(vehicle=params)
    return World(water=water, params=params, initial_state=tuple(map(float, state)),
                 heading_deg=v.heading_deg, north_m=v.north_m, east_m=v.east_m,
                 depth_m=v.depth_m, water_depth_m=s.sea.water_depth_m,
                 faults=tuple(faults), yaw=None if six else plant_yaw_params(s),
                 sixdof=six, targets=world_targets(s))


# ---------------------------------------------------------------- the study's disturbance


@dataclass(frozen=True)
class GridDisturbance:
    """u_f(t), du_f/dt(t) of B runs on a uniform time grid: ``t -> ((B,), (B,))``.

    ``u`` and ``a`` are (B, M) on t_j = j * h (m/s, m/s^2); between grid points the value
    is interpolated linearly (the loop only asks for grid points).
    """

    h: float
    u: np.ndarray
    a: np.ndarray

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        s = t / self.h
        j = int(math.floor(s + 1e-9))
        w = s - j
        if j < 0 or j + 1 >= self.u.shape[1] and w > 1e-9:
            raise ValueError(f"t = {t} s outside the synthesised disturbance "
                             f"(0..{(self.u.shape[1] - 1) * self.h} s)")
        if abs(w) <= 1e-9:
            return self.u[:, j], self.a[:, j]
        return (self.u[:, j] + w * (self.u[:, j + 1] - self.u[:, j]),
                self.a[:, j] + w * (self.a[:, j + 1] - self.a[:, j]))

    def rows(self, index: np.ndarray) -> GridDisturbance:
        """The disturbance of runs ``index`` (e.g. one sea shared by several gains)."""
        return GridDisturbance(self.h, self.u[index], self.a[index])


def hermite_fill(u: np.ndarray, a: np.ndarray, dt: float, per_tick: int,
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Refine series sampled every ``dt`` (values ``u`` and exact derivatives ``a``, last
    axis) to ``per_tick`` points per interval by cubic Hermite interpolation; the refined
    derivative is the interpolant's own derivative. For a wave component of angular
    frequency omega the interpolation error is about (omega*dt)^4/384 of its amplitude
    (5e-5 at omega = 3 rad/s, dt = 0.125 s), far below the sensor noise."""
    s = np.arange(per_tick) / per_tick  # fractions inside one interval
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    d00, d10 = (6 * s**2 - 6 * s) / dt, 3 * s**2 - 4 * s + 1
    d01, d11 = (-6 * s**2 + 6 * s) / dt, 3 * s**2 - 2 * s
    u0, u1, a0, a1 = (x[..., :, None] for x in (u[..., :-1], u[..., 1:], a[..., :-1], a[..., 1:]))
    uu = h00 * u0 + dt * h10 * a0 + h01 * u1 + dt * h11 * a1
    aa = d00 * u0 + d10 * a0 + d01 * u1 + d11 * a1
    lead = u.shape[:-1]
    uu = np.concatenate([uu.reshape(lead + (-1,)), u[..., -1:]], axis=-1)
    aa = np.concatenate([aa.reshape(lead + (-1,)), a[..., -1:]], axis=-1)
    return uu, aa


def disturbance_for_seeds(s: Scenario, seeds: Sequence[int], dt: float, n_ticks: int,
                          per_tick: int) -> GridDisturbance:
    """u_f and du_f/dt along the hull (current included; m/s, m/s^2) for each seed on the
    grid t_j = j * dt / per_tick, 0 <= j <= n_ticks * per_tick.

    Synthesised seas are evaluated exactly (:meth:`Seaway.kinematics`) at the control
    ticks and refined by :func:`hermite_fill` (4x fewer trigonometric evaluations than
    the full grid; exact at the ticks). A recorded sea (2.5 Hz) is the cubic Hermite
    interpolant of the transformed velocity and acceleration records, started at a
    seed-drawn offset inside the record (:func:`record_offset`).
    """
    t = np.arange(n_ticks + 1) * dt
    axis = hull_axis(s.vehicle.heading_deg)
    u_c = current_along_hull(s) if s.current.speed_mps > 0 else 0.0
    u = np.zeros((len(seeds), n_ticks + 1))
    a = np.zeros((len(seeds), n_ticks + 1))
    v = s.vehicle
    if s.sea.kind == "record":
        from scipy.interpolate import CubicHermiteSpline

        tr, vel, acc = record_kinematics(s)
        spline = CubicHermiteSpline(tr, vel @ axis, acc @ axis)
    for i, seed in enumerate(seeds):
        if s.sea.kind == "none":
            continue
        if s.sea.kind == "record":
            t0 = record_offset(tr[-1], t[-1], sea_rng(seed))
            u[i] = spline(t0 + t)
            a[i] = spline(t0 + t, 1)
            continue
        kin = build_seaway(s, sea_rng(seed)).kinematics(t, v.north_m, v.east_m, v.depth_m)
        u[i] = np.asarray(kin.velocity) @ axis
        a[i] = np.asarray(kin.acceleration) @ axis
    uu, aa = hermite_fill(u, a, dt, per_tick)
    return GridDisturbance(dt / per_tick, uu + u_c, aa)
