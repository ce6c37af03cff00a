"""Physical faults through plant.vehicle.step: a stopped starboard shaft halves the thrust
and the vehicle goes where one shaft takes it; thrust loss, current step, buoyancy change,
low battery and leak change the plant's inputs as documented."""

from __future__ import annotations

import numpy as np
import pytest

from hil.faults import parse_cli
from plant import faults as pf
from plant import surge, vehicle
from plant.propulsion import ShaftFailure

DT = 0.125


def _run(volts, seconds, faults=(), u_c=0.0, params=None):
    """Integrate the vehicle for ``seconds`` with the plant faults applied each tick."""
    y = vehicle.initial_state()
    base = vehicle.VehicleParams() if params is None else params
    dist = pf.disturbance(surge.steady_current(u_c), faults)
    for k in range(int(round(seconds / DT))):
        t = k * DT
        y = vehicle.step(y, volts, t, DT, dist, **pf.at(t, faults).step_kwargs(base))
    return y


def test_no_faults_is_nominal_and_changes_nothing() -> None:
    m = pf.at(10.0, [parse_cli("garbage:target=adv")])  # not a plant kind
    assert m.nominal and np.array_equal(m.thrust_factors(), [1.0, 1.0])
    base = vehicle.VehicleParams()
    assert m.vehicle_params(base) is base


def test_stopped_starboard_shaft_stops_it_and_halves_steady_thrust() -> None:
    f = [parse_cli("shaft_stopped:target=shaft_stbd,start_s=5")]
    assert pf.at(4.9, f).failures == (ShaftFailure.NONE, ShaftFailure.NONE)
    assert pf.at(5.0, f).failures == (ShaftFailure.NONE, ShaftFailure.STOPPED)
    healthy = _run((12.0, 12.0), 30.0)
    failed = _run((12.0, 12.0), 30.0, f)
    assert abs(failed[vehicle.N_STBD]) < 1e-6 and failed[vehicle.N_PORT] > 4.0
    # thrust F settles at what the port shaft alone gives (the stbd shaft's share is gone)
    p = vehicle.VehicleParams()
    one = surge.shaft_thrust([failed[vehicle.N_PORT], 0.0], failed[vehicle.U_R], p.surge).sum()
    assert failed[vehicle.F] == pytest.approx(one, rel=2e-2)
    n = failed[vehicle.N_PORT]
    both = surge.shaft_thrust([n, n], failed[vehicle.U_R], p.surge).sum()
    assert failed[vehicle.F] == pytest.approx(0.5 * both, rel=2e-2)  # one share missing
    assert failed[vehicle.U_R] < 0.95 * healthy[vehicle.U_R]  # drag ~ u^2: u ~ sqrt(F)


def test_freewheel_spins_faster_without_thrust() -> None:
    f = [parse_cli("shaft_freewheel:target=shaft_port")]
    y = _run((12.0, 12.0), 30.0, f)
    assert y[vehicle.N_PORT] > y[vehicle.N_STBD] > 0  # unloaded: faster than the loaded one
    assert pf.at(0.0, f).thrust_factors().tolist() == [0.0, 1.0]


def test_thrust_losses_combine_multiplicatively() -> None:
    f = [parse_cli("thrust_loss:target=shaft_port,fraction=0.5"),
         parse_cli("thrust_loss:target=shaft_port,fraction=0.5,start_s=10")]
    assert pf.at(5.0, f).thrust_factors().tolist() == [0.5, 1.0]
    assert pf.at(10.0, f).thrust_factors() == pytest.approx([0.25, 1.0])
    y = _run((12.0, 12.0), 30.0, f[:1])
    p = vehicle.VehicleParams()
    half = np.array([0.5, 1.0])
    ideal = surge.shaft_thrust(y[vehicle.N_PORT:], y[vehicle.U_R], p.surge, half).sum()
    full = surge.shaft_thrust(y[vehicle.N_PORT:], y[vehicle.U_R], p.surge).sum()
    assert y[vehicle.F] == pytest.approx(ideal, rel=2e-2)
    assert y[vehicle.F] < 0.8 * full


def test_current_step_moves_the_drifting_vehicle() -> None:
    f = [parse_cli("current_step:start_s=2,duration_s=4,delta_mps=0.2")]
    d = pf.disturbance(surge.still_water, f)
    assert d(1.9)[0] == 0.0 and d(2.0)[0] == pytest.approx(0.2) and d(6.0)[0] == 0.0
    y = _run((0.0, 0.0), 10.0, f)
    assert 0.3 < y[vehicle.X] < 0.8  # 0.2 m/s for 4 s, less the drag-limited response


def test_buoyancy_change_changes_the_mismatch_gain() -> None:
    f = [parse_cli("buoyancy_change:delta_n=-8.9")]
    base = vehicle.VehicleParams()
    p = pf.at(0.0, f).vehicle_params(base)
    assert base.surge.mismatch_gain > 0 and p.surge.mismatch_gain == pytest.approx(0.0, abs=1e-12)


def test_low_battery_limits_the_drive_voltage_and_shaft_speed() -> None:
    f = [parse_cli("low_battery:voltage_v=12")]
    m = pf.at(0.0, f)
    assert m.battery_v == 12.0 and m.truth_overrides() == {"leak": False, "battery_v": 12.0}
    full = _run((24.0, 24.0), 5.0)
    low = _run((24.0, 24.0), 5.0, f)
    assert low[vehicle.N_PORT] == pytest.approx(m.max_shaft_speeds()[0], rel=1e-3)
    assert low[vehicle.N_PORT] < 0.6 * full[vehicle.N_PORT]


def test_leak_is_a_truth_flag() -> None:
    m = pf.at(31.0, [parse_cli("leak:start_s=30")])
    assert m.leak and m.truth_overrides()["leak"] is True
    assert np.array_equal(m.thrust_factors(), [1.0, 1.0])
