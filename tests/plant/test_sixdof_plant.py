"""The 6-DOF vehicle in the plant process (World.sixdof, plant.sixdof_plant): the truth it
publishes, station holding with the surge model's holding point, and FIN_CMD / THRUSTER_CMD
frames on the plant's CAN bus steering it."""

from __future__ import annotations

import math

import can
import numpy as np
import pytest

from drivers import plant_link as wire
from drivers.motor_can import MotorCommander
from drivers.zenoh_config import loopback_endpoint
from hil.plant_client import instrument_truth
from plant import sixdof, vehicle
from plant.server import PlantCore, PlantServer
from plant.sixdof import SixDofParams
from plant.surge import SurgeParams
from plant.vehicle import VehicleParams
from plant.world import World, still_water_field

NEUTRAL = VehicleParams(surge=SurgeParams(net_buoyancy_n=0.0))


def _world(u_c: float = -0.1, heading_deg: float = 30.0) -> World:
    """Holding station at (100, 50) m, 8 m deep, in a current u_c along the axis."""
    h = math.radians(heading_deg)
    state, _ = vehicle.holding_state(u_c, NEUTRAL)
    cur = (u_c * math.cos(h), u_c * math.sin(h), 0.0)
    return World(water=still_water_field(cur), params=NEUTRAL, initial_state=tuple(state),
                 heading_deg=heading_deg, north_m=100.0, east_m=50.0, depth_m=8.0,
                 water_depth_m=20.0, sixdof=SixDofParams(vehicle=NEUTRAL))


def test_truth_is_the_sixdof_vehicles_and_encodes():
    core = PlantCore(_world(), 0.125, 10)
    t = core.truth()
    msg = wire.decode(wire.encode("truth", t), "truth")
    assert msg["position_ned"] == pytest.approx([100.0, 50.0, 8.0])
    assert msg["heading_deg"] == pytest.approx(30.0) and msg["pitch_deg"] == pytest.approx(0.0)
    assert msg["roll_deg"] == pytest.approx(13.19, abs=0.01)  # the static trim
    assert msg["depth_m"] == 8.0 and msg["altitude_m"] == 12.0
    assert msg["rates_body"] == [0.0, 0.0, 0.0]
    # holding station: over ground at rest, through the water at the current's speed
    assert msg["ground_velocity_body"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    assert msg["state"][1] == pytest.approx(0.1) and msg["u_f"] == pytest.approx(-0.1)
    assert instrument_truth(msg).heading_deg == pytest.approx(30.0)


def test_surge_holding_point_holds_the_sixdof_vehicle():
    """The surge model's holding state and voltages (plant.vehicle.holding_state) hold the
    6-DOF vehicle on station too: the surge model is its reduction."""
    world = _world()
    core = PlantCore(world, 0.125, 10)
    _, volts = vehicle.holding_state(-0.1, NEUTRAL)
    for _ in range(480):
        core.advance(volts)
    t = core.truth()
    assert abs(t["state"][0]) < 0.01 and core.step_count == 480
    assert t["position_ned"][2] == pytest.approx(8.0, abs=0.01)
    assert t["heading_deg"] == pytest.approx(30.0, abs=0.5)
    assert core.state == pytest.approx(np.array(t["state"]))


def test_fin_and_thruster_frames_steer_the_plant():
    """FIN_CMD (rudders) at speed and THRUSTER_CMD (lateral pair) at hover reach the 6-DOF
    plant over its CAN bus and turn it to starboard; VTHRUSTER_CMD pushes it down."""
    ep = loopback_endpoint()
    chan = f"sixdof-{ep.rsplit(':', 1)[1]}"
    core = PlantCore(_world(u_c=0.0, heading_deg=0.0), 0.125, 10)
    exec_bus = can.Bus(interface="virtual", channel=chan, receive_own_messages=False)
    server = PlantServer(core, listen=(ep,), can_bus={"interface": "virtual", "channel": chan})
    server.open()
    try:
        assert server.motor.fins is not None and server.motor.thrusters is not None
        cmd = MotorCommander(exec_bus)
        for _ in range(80):  # 10 s: lateral pair turning, vertical pair pushing down
            cmd.send([0.0, 0.0])
            cmd.send_thrusters([15.0, -15.0])
            cmd.send_thrusters([12.0, 12.0], pair="vertical")
            server.motor.poll(0.2)
            server.period_step()
        t = core.truth()
        assert 10.0 < t["heading_deg"] < 180.0 and t["rates_body"][2] > 0.05
        assert t["depth_m"] > 8.5
        psi0 = core.heading_deg()
        for _ in range(160):  # 20 s ahead with both rudders +0.2 rad
            cmd.send([20.0, 20.0])
            cmd.send_thrusters([0.0, 0.0])
            cmd.send_thrusters([0.0, 0.0], pair="vertical")
            cmd.send_fins([0.2, 0.2, 0.0, 0.0])
            server.motor.poll(0.2)
            server.period_step()
        assert core.heading_deg() - psi0 > 20.0
        summary = server.summary()
        assert summary["sixdof"]["fins_rad"] == pytest.approx([0.2, 0.2, 0.0, 0.0], abs=1e-3)
        assert summary["can"]["fin_commands"]["received"] == 160
    finally:
        server.close()
        exec_bus.shutdown()
    assert sixdof.STATE_SIZE == 16
