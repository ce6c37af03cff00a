"""FIN_CMD and VTHRUSTER_CMD (drivers/motor.dbc 0x105, 0x104): byte layouts, codec, the
plant's FinNode / ThrusterNode behind MotorNode, command-frame counting."""

from __future__ import annotations

import can
import numpy as np
import pytest

from drivers.motor_can import FINS, MotorCodec, MotorCommander
from plant.fin_node import FinNode
from plant.motor_node import MotorNode
from plant.thruster_node import ThrusterNode
from plant.vehicle import VehicleParams


def test_fin_cmd_bytes_are_four_int12_half_milliradians_then_enable_and_counter():
    m = MotorCodec().encode_fins([0.4, -0.4, 0.1234, 0.0], counter=7)
    assert m.arbitration_id == 0x105 and not m.is_extended_id and len(m.data) == 8
    raw = int.from_bytes(bytes(m.data), "little")
    fields = [(raw >> (12 * i)) & 0xFFF for i in range(4)]
    signed = [f - 4096 if f >= 2048 else f for f in fields]
    assert signed == [800, -800, 247, 0]  # 0.4 / 0.0005, round(0.1234 / 0.0005)
    assert (raw >> 48) & 1 == 1 and raw >> 56 == 7


def test_fin_cmd_round_trip_and_range_named():
    codec = MotorCodec()
    back = codec.decode_fins(codec.encode_fins([0.25, -0.1, 0.0, 0.3995], 255, False))
    assert back.angles_rad == pytest.approx((0.25, -0.1, 0.0, 0.3995), abs=2.5e-4)
    assert back.enable is False and back.counter == 255
    with pytest.raises(ValueError, match="FIN_CMD.*SternPlane"):
        codec.encode_fins([0.0, 0.0, 0.0, 1.5], 0)
    with pytest.raises(ValueError, match="angles_rad: need 4"):
        codec.encode_fins([0.0, 0.0], 0)
    assert codec.decode_fins(codec.encode_thruster([1.0, 2.0], 0)) is None


def test_vertical_pair_is_its_own_frame():
    codec = MotorCodec()
    m = codec.encode_thruster([12.5, -3.0], 9, pair="vertical")
    assert m.arbitration_id == 0x104
    assert bytes(m.data) == bytes.fromhex("d43048f40109")  # 12500, -3000 mV; enable; 9
    cmd = codec.decode_thruster(m)
    assert (cmd.pair, cmd.voltages_v, cmd.counter) == ("vertical", (12.5, -3.0), 9)
    assert codec.decode_thruster(codec.encode_thruster([1.0, 1.0], 1)).pair == "lateral"
    with pytest.raises(ValueError, match="pair: 'diagonal'"):
        codec.encode_thruster([0.0, 0.0], 0, pair="diagonal")
    assert {0x104, 0x105} <= codec.command_frame_ids


def test_the_plant_nodes_take_fins_and_both_pairs_off_one_bus():
    bus_exec = can.Bus(interface="virtual", channel="fins-test", receive_own_messages=False)
    bus_plant = can.Bus(interface="virtual", channel="fins-test", receive_own_messages=False)
    try:
        clock = {"t": 0.0}
        node = MotorNode(bus_plant, VehicleParams().shafts,
                         thrusters=ThrusterNode(clock=lambda: clock["t"]),
                         fins=FinNode(clock=lambda: clock["t"]), clock=lambda: clock["t"])
        cmd = MotorCommander(bus_exec)
        cmd.send([6.0, 6.0])
        cmd.send_thrusters([3.0, -3.0])
        cmd.send_thrusters([10.0, 11.0], pair="vertical")
        cmd.send_fins([0.1, 0.2, -0.3, 0.4])
        node.poll(0.5)
        while node.command_frames < 5:
            node.poll(0.1)
        assert node.command_frames == 5 and node.frames_ignored == 0
        assert node.thrusters.voltages().tolist() == [3.0, -3.0]
        assert node.thrusters.vertical_voltages().tolist() == [10.0, 11.0]
        assert node.fins.angles() == pytest.approx([0.1, 0.2, -0.3, 0.4], abs=2.5e-4)
        c = node.counters()
        assert c["fin_commands"]["received"] == 1
        assert c["thruster_commands"]["vertical"]["received"] == 1
        clock["t"] = 1.5  # the watchdog: surfaces back to 0 rad, thrusters to 0 V
        assert not np.any(node.fins.angles()) and not np.any(node.thrusters.vertical_voltages())
        assert node.fins.counters()["watchdog_trips"] == 1
        cmd.send_fins([0.0, 0.0, 0.0, 0.2], enable=False)
        while node.fins.cmd_seq.received < 2:
            node.poll(0.1)
        assert not np.any(node.fins.angles())  # disabled: surfaces neutral
        assert len(FINS) == 4
    finally:
        bus_exec.shutdown()
        bus_plant.shutdown()
