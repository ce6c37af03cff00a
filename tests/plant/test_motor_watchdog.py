"""The drives' command watchdog (plant.command_watchdog, in plant.motor_node and
plant.thruster_node): commands that stop coming cut the drive to 0 V after watchdog_s of
plant time; the next command restores it."""

from __future__ import annotations

import can
import numpy as np
import pytest

from drivers.motor_can import MotorCodec
from plant import propulsion
from plant.motor_node import COMMAND_WATCHDOG_S, MotorNode
from plant.thruster_node import ThrusterNode

SHAFTS = (propulsion.PORT, propulsion.STARBOARD)


def _pair(bus: can.BusABC, volts: tuple[float, float], counter: int) -> None:
    codec = MotorCodec()
    for shaft, v in zip(("port", "stbd"), volts, strict=True):
        bus.send(codec.encode_command(shaft, v, counter=counter))


def test_watchdog_cuts_a_silent_shaft_and_the_next_command_restores_it() -> None:
    clock = {"t": 0.0}
    with can.Bus(interface="virtual", channel="wd", receive_own_messages=False) as exe, \
            can.Bus(interface="virtual", channel="wd") as node_bus:
        node = MotorNode(node_bus, SHAFTS, clock=lambda: clock["t"], watchdog_s=1.0)
        assert node.voltages().tolist() == [0.0, 0.0]  # nothing commanded yet
        _pair(exe, (12.0, -6.0), 0)
        node.poll(1.0)
        node.poll(0.1)
        np.testing.assert_allclose(node.voltages(), [12.0, -6.0], atol=1e-3)
        for t in (0.5, 1.0):  # within the watchdog: the last command holds
            clock["t"] = t
            np.testing.assert_allclose(node.voltages(), [12.0, -6.0], atol=1e-3)
        clock["t"] = 1.125  # one period past it: both drives cut, counted once each
        assert node.voltages().tolist() == [0.0, 0.0]
        assert node.voltages().tolist() == [0.0, 0.0]
        assert node.counters()["watchdog_trips"] == 2
        # the current follows the drive actually applied (0 V: only the back-EMF)
        amps = node.currents([5.0, 0.0])
        assert amps[0] < 0.0 and amps[1] == pytest.approx(0.0)
        _pair(exe, (3.0, 3.0), 1)  # the link returns
        node.poll(1.0)
        node.poll(0.1)
        np.testing.assert_allclose(node.voltages(), [3.0, 3.0], atol=1e-3)
        # a direct voltage command (the plant's ``voltage`` message) also feeds the watchdog
        clock["t"] = 5.0
        node.set_voltages([1.0, 2.0])
        clock["t"] = 5.9
        np.testing.assert_allclose(node.voltages(), [1.0, 2.0])
        assert node.counters()["watchdog_trips"] == 2


def test_without_a_clock_the_last_command_is_kept_and_bad_timeouts_refused() -> None:
    with can.Bus(interface="virtual", channel="wd2") as bus:
        node = MotorNode(bus, SHAFTS)
        node.set_voltages([4.0, 4.0])
        assert node.voltages().tolist() == [4.0, 4.0]
        assert COMMAND_WATCHDOG_S == 1.0
        with pytest.raises(ValueError, match="watchdog_s"):
            MotorNode(bus, SHAFTS, watchdog_s=0.0)


def test_thruster_drive_cuts_both_thrusters_when_thruster_cmd_stops() -> None:
    clock = {"t": 0.0}
    codec = MotorCodec()
    th = ThrusterNode(clock=lambda: clock["t"])
    assert th.voltages().tolist() == [0.0, 0.0] and th.counters()["watchdog_trips"] == 0
    th.apply(codec.encode_thruster([6.0, -6.0], 0))
    clock["t"] = COMMAND_WATCHDOG_S  # the last command still holds at the limit
    assert th.voltages().tolist() == [6.0, -6.0]
    clock["t"] = COMMAND_WATCHDOG_S + 0.125  # one period past it: both cut, one trip
    assert th.voltages().tolist() == [0.0, 0.0] and th.voltages().tolist() == [0.0, 0.0]
    assert th.counters()["watchdog_trips"] == 1
    th.apply(codec.encode_thruster([2.0, -2.0], 9))  # the link returns
    assert th.voltages().tolist() == [2.0, -2.0]
    assert th.counters() == {"received": 2, "lost": 8, "duplicates": 0, "watchdog_trips": 1}
    with pytest.raises(ValueError, match="watchdog_s"):
        ThrusterNode(watchdog_s=-1.0)
