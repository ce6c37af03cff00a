"""A scenario (hil.scenario) turned into the plant process's :class:`plant.server.World`.

The sea is the same object the in-process study builds for the same seed
(:func:`hil.study.build_seaway` with SeedSequence(seed) child 0), so a lockstep HIL run and
``phoenix-hil sim`` see the same waves.  Differences from the study, by design:

* the plant evaluates the wave kinematics exactly at each RK4 stage time at the vehicle's
  position at the start of the period (the study evaluates at the fixed scenario point
  and interpolates a Hermite grid: differences are of order 1e-5 of the wave amplitude
  plus the few centimetres the hull moves);
* the propulsion is always the flown voltage chain (plant.vehicle: voltage -> motor lag
  -> shaft speed -> thrust), since the HIL link carries motor voltages;
* recorded seas (``sea.kind = "record"``) are not served yet (ValueError).

The steady current is ``current.speed_mps`` toward ``current.direction_to_deg`` (NED).
"""

from __future__ import annotations

import math

import numpy as np

from hil.scenario import Scenario
from plant import vehicle
from plant.server import WaterField, World, still_water_field


def current_ned(s: Scenario) -> np.ndarray:
    """The steady current (m/s, NED) of the scenario."""
    d = math.radians(s.current.direction_to_deg)
    return np.array([s.current.speed_mps * math.cos(d), s.current.speed_mps * math.sin(d), 0.0])


def seaway_field(seaway, current: np.ndarray) -> WaterField:
    """Water field of a :class:`plant.seaway.synthesis.Seaway` plus a steady current.

    The last evaluation is memoised (RK4 asks twice for the mid-step time)."""
    last: dict[tuple[float, float, float, float], tuple[np.ndarray, np.ndarray]] = {}

    def water(t: float, north: float, east: float, depth: float):
        key = (t, north, east, depth)
        hit = last.get(key)
        if hit is None:
            kin = seaway.kinematics(t, north, east, depth)
            hit = (np.asarray(kin.velocity, float).reshape(3) + current,
                   np.asarray(kin.acceleration, float).reshape(3))
            last.clear()
            last[key] = hit
        return hit[0].copy(), hit[1].copy()

    return water


def world_from_scenario(s: Scenario, seed: int | None = None) -> World:
    """The plant's world for scenario ``s`` (seed default ``s.run.seed``)."""
    from hil import study

    seed = s.run.seed if seed is None else int(seed)
    cur = current_ned(s)
    if s.sea.kind == "none":
        water = still_water_field(cur)
    elif s.sea.kind in ("regular", "spectrum"):
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[0])
        water = seaway_field(study.build_seaway(s, rng), cur)
    else:
        raise ValueError(f"sea.kind: {s.sea.kind!r} is not served by the plant process yet "
                         f"(supported: none, regular, spectrum)")
    params = vehicle.VehicleParams(surge=study.surge_params(s))
    v = s.vehicle
    x0 = s.run.initial_position_m
    if s.controller.name != "none":  # start holding station in the mean current, as sim does
        h = math.radians(v.heading_deg)
        u_c = float(cur[0] * math.cos(h) + cur[1] * math.sin(h))
        state, _ = vehicle.holding_state(u_c, params, x=x0)
    else:
        state = vehicle.initial_state(x=x0)
    return World(water=water, params=params, initial_state=tuple(map(float, state)),
                 heading_deg=v.heading_deg, north_m=v.north_m, east_m=v.east_m,
                 depth_m=v.depth_m, water_depth_m=s.sea.water_depth_m)
