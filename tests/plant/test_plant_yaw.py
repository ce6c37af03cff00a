"""The plant's optional yaw (plant.server PlantCore with World.yaw) and the thruster node on
the motor CAN bus: heading from the thruster moment, truth wrapped to [0, 360), body
velocities rotated into the yawed hull, yaw off = the surge-only truth exactly, the
barrier waiting for the thrusters, and frame routing/counters (virtual CAN bus)."""

from __future__ import annotations

import math

import can
import numpy as np
import pytest

from drivers.motor_can import MotorCodec, MotorCommander
from plant import yaw
from plant.motor_node import MotorNode
from plant.server import PlantCore
from plant.thruster_node import ThrusterNode
from plant.vehicle import VehicleParams
from plant.world import World, still_water_field

CURRENT = (-0.1, 0.05, 0.0)


def _core(yaw_on: bool, heading_deg: float = 0.0) -> PlantCore:
    return PlantCore(World(water=still_water_field(CURRENT), heading_deg=heading_deg,
                           yaw=yaw.thrusters() if yaw_on else None), 0.125, substeps=4)


def test_yaw_on_without_thrust_is_the_surge_only_truth_exactly() -> None:
    a, b = _core(False, 30.0), _core(True, 30.0)
    for _ in range(16):
        a.advance([10.0, 10.0])
        b.advance([10.0, 10.0], [0.0, 0.0])
    ta, tb = a.truth(), b.truth()
    assert ta == tb  # psi stays 0: same floats, heading and body frames untouched
    assert b.yaw_state.tolist() == [0.0, 0.0]


def test_thruster_moment_turns_the_heading_like_plant_yaw() -> None:
    core = _core(True, 350.0)
    p = yaw.thrusters()
    ref = np.zeros(2)
    volts = [12.0, -12.0]  # bow to starboard, stern to port: a turn to starboard
    for _ in range(40):  # 5 s
        u = float(core.state[1])
        core.advance([0.0, 0.0], volts)
        ref = yaw.thruster_step(ref, volts, u, 0.125, p, substeps=4)
    np.testing.assert_array_equal(core.yaw_state, ref)
    psi = math.degrees(ref[0])
    assert psi > 10.0  # across north
    tr = core.truth()
    assert tr["heading_deg"] == pytest.approx((350.0 + psi) % 360.0)
    assert 0.0 <= tr["heading_deg"] < 30.0  # wrapped into [0, 360)
    assert core.heading_deg() == pytest.approx(350.0 + psi)  # unwrapped inside
    lo, hi = core.heading_range_deg
    assert lo == 350.0 and hi == pytest.approx(350.0 + psi)


def test_body_velocities_rotate_with_the_hull_and_dead_reckon_on_the_axis() -> None:
    core = _core(True, 0.0)
    core.yaw_state = np.array([math.radians(20.0), 0.0])
    ref = _core(False, 0.0)
    core.state = ref.state = np.array([0.0, 0.3, 0.0, 0.0, 0.0])
    t, t0 = core.truth(), ref.truth()
    g, g0 = np.array(t["ground_velocity_body"]), np.array(t0["ground_velocity_body"])
    c, s = math.cos(math.radians(20.0)), math.sin(math.radians(20.0))
    np.testing.assert_allclose(g, [c * g0[0], -s * g0[0], 0.0], atol=1e-15)
    # the navigation task's projection onto the station axis gives back u_g
    d = math.radians(t["heading_deg"])
    assert g[0] * math.cos(d) - g[1] * math.sin(d) == pytest.approx(g0[0], abs=1e-12)
    w, w0 = np.array(t["water_velocity_body"]), np.array(t0["water_velocity_body"])
    assert np.linalg.norm(w) == pytest.approx(np.linalg.norm(w0))  # a rotation
    assert t["state"] == t0["state"] and t["position_ned"] == t0["position_ned"]


def test_no_yaw_and_the_default_world_keep_heading() -> None:
    core = PlantCore(World(heading_deg=370.0), 0.125)
    core.advance([5.0, 5.0], [24.0, -24.0])  # thruster volts ignored without yaw
    assert core.truth()["heading_deg"] == 10.0 and not core.yaw_enabled


def _bus_pair(channel: str):
    return (can.Bus(interface="virtual", channel=channel),
            can.Bus(interface="virtual", channel=channel))


def test_barrier_counts_the_pair_and_the_thruster_frame() -> None:
    exec_bus, plant_bus = _bus_pair("yaw-barrier-1")
    codec = MotorCodec()
    node = MotorNode(plant_bus, VehicleParams().shafts, thrusters=ThrusterNode())
    try:
        cmd = MotorCommander(exec_bus)
        seq = cmd.send([3.0, 3.0])  # counter 0
        node.poll(0.5)
        assert node.has_received(2) and not node.has_received(3)  # thrusters' frame missing
        assert cmd.send_thrusters([5.0, -5.0]) == seq
        node.poll(0.5)
        assert node.has_received(3) and node.thrusters.voltages().tolist() == [5.0, -5.0]
        # 200 periods of thruster frames alone: the count knows no counter window
        for k in range(200):
            exec_bus.send(codec.encode_thruster([1.0, -1.0], (seq + 1 + k) % 256))
        while node.poll(0.2):
            pass
        assert node.command_frames == 203 and node.has_received(203)
        assert not node.has_received(204)
        # a disabled frame is 0 V
        exec_bus.send(codec.encode_thruster([9.0, 9.0], 201, enable=False))
        node.poll(0.5)
        assert node.thrusters.voltages().tolist() == [0.0, 0.0]
        c = node.counters()
        assert c["thruster_commands"] == {"received": 202, "lost": 0, "duplicates": 0,
                                          "watchdog_trips": 0}  # no clock: no watchdog
        assert c["frames_ignored"] == 0 and c["command_frames"] == 204
    finally:
        exec_bus.shutdown()
        plant_bus.shutdown()


def test_without_thrusters_the_frame_is_ignored_as_before() -> None:
    exec_bus, plant_bus = _bus_pair("yaw-barrier-2")
    node = MotorNode(plant_bus, VehicleParams().shafts)
    try:
        exec_bus.send(MotorCodec().encode_thruster([5.0, -5.0], 0))
        MotorCommander(exec_bus).send([1.0, 1.0])
        node.poll(0.5)
        # the frame is still a command frame of the execution side: counted for the barrier
        assert node.has_received(3) and node.frames_ignored == 1
        assert node.last_command_counter() == 0
        assert "thruster_commands" not in node.counters()
    finally:
        exec_bus.shutdown()
        plant_bus.shutdown()
