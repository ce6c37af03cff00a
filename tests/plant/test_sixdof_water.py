"""The 6-DOF vehicle meets a synthesised sea where it is (plant.world.SeawayWater through
plant.sixdof_plant's stage sampling): the phase of a regular wave follows the hull's
position, and a hull running along the wave sees the encounter frequency."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq
from scipy.signal import hilbert

from plant.seaway.synthesis import Seaway
from plant.server import PlantCore
from plant.sixdof import SixDofParams
from plant.surge import SurgeParams
from plant.vehicle import NO_FAILURES, VehicleParams, shaft_targets
from plant.world import GridWater, SeawayWater, World

NEUTRAL = VehicleParams(surge=SurgeParams(net_buoyancy_n=0.0))
DEPTH, WATER_DEPTH, PERIOD = 10.0, 45.0, 6.0
T = 0.125
# a regular wave from the south: it travels north (beta = 0 in NED)
SEA = Seaway.regular(0.4, PERIOD, WATER_DEPTH, direction_from_deg=180.0)
OMEGA, K = float(SEA.omega[0]), float(SEA.k[0])


def _core(north: float, water=None) -> PlantCore:
    world = World(water=water or SeawayWater(SEA, np.zeros(3)), params=NEUTRAL,
                  heading_deg=0.0, north_m=north, east_m=0.0, depth_m=DEPTH,
                  water_depth_m=WATER_DEPTH, sixdof=SixDofParams(vehicle=NEUTRAL))
    return PlantCore(world, T, 10)


def _seen(core: PlantCore) -> np.ndarray:
    """The water velocity NED (3,) the plant integrates at the start of the next period."""
    return core.six.stage_water(core.t, core.six.state)[1][0, :3]


def test_half_a_wavelength_apart_the_hulls_see_opposite_water():
    half = math.pi / K  # m
    a, b = _core(0.0), _core(half)
    amp = 0.2 * OMEGA * math.cosh(K * (WATER_DEPTH - DEPTH)) / math.sinh(K * WATER_DEPTH)
    va, vb = [], []
    for _ in range(int(2 * PERIOD / T)):  # two wave periods, idle shafts
        va.append(_seen(a))
        vb.append(_seen(b))
        a.advance([0.0, 0.0])
        b.advance([0.0, 0.0])
    va, vb = np.array(va), np.array(vb)
    assert np.max(np.abs(va[:, 0])) > 0.9 * amp  # the wave's orbital speed is there
    # opposite phase: v_b = -v_a up to the hulls' different drift (measured 3 % of the
    # orbital speed, in heave); in phase they would differ by 2 amp
    assert np.max(np.abs(va + vb)) < 0.05 * amp
    # and the fixed-point field (the surge plant's) cannot tell them apart
    grid = GridWater(SEA, np.zeros(3), (0.0, 0.0, DEPTH), T / 20)
    ga, gb = _core(0.0, grid), _core(half, grid)
    np.testing.assert_array_equal(_seen(ga), _seen(gb))


def _balanced_volts() -> np.ndarray:
    """[port, stbd] V: starboard at 24 V, port at the voltage of the same steady shaft
    speed (the flown chain's shafts differ: equal volts would circle the hull)."""
    def mismatch(v: float) -> float:
        n = shaft_targets(np.array([v, 24.0]), NEUTRAL, NO_FAILURES)
        return float(n[0] - n[1])

    return np.array([brentq(mismatch, 1.0, 24.0), 24.0])


def _run_north(core: PlantCore, volts: np.ndarray) -> None:
    """One period on ``volts``, heading north held by both rudders (PD on psi, r)."""
    y = core.six.state
    rudder = -1.0 * float(y[5]) - 2.0 * float(y[11])
    core.advance(volts, fins_rad=[rudder, rudder, 0.0, 0.0])


def _encounter(water) -> tuple[float, float]:
    """(measured frequency rad/s of the north water velocity the hull sees, mean speed
    north m/s) of a hull running north at full speed, after 60 s to reach speed, over 200 s."""
    core = _core(0.0, water)
    volts = _balanced_volts()
    for _ in range(int(60 / T)):
        _run_north(core, volts)
    n0, u = core.t, []
    north0 = float(core.six.state[0])
    for _ in range(int(200 / T)):
        u.append(_seen(core)[0])
        _run_north(core, volts)
    speed = (float(core.six.state[0]) - north0) / (core.t - n0)
    phase = np.unwrap(np.angle(hilbert(np.array(u) - np.mean(u))))
    tt = np.arange(len(u)) * T
    keep = slice(len(u) // 10, -len(u) // 10)  # the Hilbert transform's end effects
    return float(np.polyfit(tt[keep], phase[keep], 1)[0]), speed


def test_running_along_the_wave_the_hull_sees_the_encounter_frequency():
    omega_e, speed = _encounter(SeawayWater(SEA, np.zeros(3)))
    assert speed > 0.5  # m/s: the Doppler shift k U is ~ 10 % of omega
    expected = OMEGA - K * speed * math.cos(0.0)
    # measured: omega 1.0472, U 0.754 m/s, omega_e 0.9629 vs 0.9630 rad/s
    assert abs(omega_e - expected) < 0.005 * OMEGA, (omega_e, expected, OMEGA)
    assert abs(omega_e - OMEGA) > 5 * 0.005 * OMEGA  # the test tells the shift from none
