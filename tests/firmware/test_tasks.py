"""The Phoenix tasks (firmware_sim.tasks) one by one, without the full stack: dead-reckoning
navigation, the DCC against the in-process study's DCC, the motor map and CAN output, and
the serial sensors' lockstep byte contract on a real pty."""

from __future__ import annotations

import math

import can
import numpy as np
import pytest

from firmware_sim.bus import Sample
from firmware_sim.task import Tick
from firmware_sim.tasks.serial_sensor import LINK_EXPECT, LINK_NAMES, LinkFault

T = 0.125


def tick(k: int) -> Tick:
    return Tick(k, k * T, T, 0)


def sample(value, k: int, valid: bool = True) -> Sample:
    """A bus sample last written at tick ``k`` (-1: never)."""
    return Sample(value, k + 1, k, k * T, valid and k >= 0)


# ------------------------------------------------------------------ navigation

def test_navigation_dead_reckons_the_dvl_along_the_axis():
    from firmware_sim.tasks.navigation import NavigationTask

    nav = NavigationTask(x0_m=1.0, axis_heading_deg=30.0)
    x = 1.0
    for k in range(40):
        fresh_dvl = k % 4 == 0  # 2 Hz at 8 Hz ticks
        kk = k if fresh_dvl else 4 * (k // 4)
        inputs = {"dvl_vel_body": sample(np.array([0.2, 0.1, 0.0]), kk),
                  "dvl_valid": sample(True, kk),
                  "compass_heading_deg": sample(120.0, k)}  # 90 deg off the axis
        out = nav.iterate(tick(k), inputs)
        # u cos(90) - v sin(90) = -v
        x += T * -0.1
        assert out["nav_u_g"] == pytest.approx(-0.1)
        assert out["nav_x"] == pytest.approx(x)
        assert out["nav_dvl_ok"]


def test_navigation_holds_the_velocity_through_loss_of_bottom_lock():
    from firmware_sim.tasks.navigation import NavigationTask

    nav = NavigationTask()
    nav.iterate(tick(0), {"dvl_vel_body": sample(np.array([0.05, 0.0, 0.0]), 0),
                          "dvl_valid": sample(True, 0), "compass_heading_deg": sample(0.0, -1)})
    out = nav.iterate(tick(1), {"dvl_vel_body": sample(np.full(3, np.nan), 1),
                                "dvl_valid": sample(False, 1),
                                "compass_heading_deg": sample(0.0, -1)})
    assert not out["nav_dvl_ok"]
    assert out["nav_u_g"] == 0.05 and out["nav_x"] == pytest.approx(2 * T * 0.05)


@pytest.mark.parametrize("hold_s", [0.5, 1.0, 2.0])
def test_navigation_drops_the_held_velocity_after_hold_s(hold_s: float):
    """The DVL goes silent after tick 0: the sample is integrated for hold_s (to the
    tick), then X is held and nav_dvl_ok drops; a valid ping resumes dead reckoning."""
    from firmware_sim.tasks.navigation import NavigationTask

    nav = NavigationTask(hold_s=hold_s)
    heading = sample(0.0, -1)
    nav.iterate(tick(0), {"dvl_vel_body": sample(np.array([0.2, 0.0, 0.0]), 0),
                          "dvl_valid": sample(True, 0), "compass_heading_deg": heading})
    held = int(round(hold_s / T))  # ticks 1..held still integrate the sample
    xs, oks = [], []
    for k in range(1, held + 9):
        out = nav.iterate(tick(k), {"dvl_vel_body": sample(np.array([0.2, 0.0, 0.0]), 0),
                                    "dvl_valid": sample(True, 0), "compass_heading_deg": heading})
        xs.append(out["nav_x"])
        oks.append(out["nav_dvl_ok"])
    assert xs[held - 1] == pytest.approx((held + 1) * T * 0.2)
    assert all(oks[:held]) and not any(oks[held:])
    assert xs[-1] == xs[held - 1]  # held once the sample is older than hold_s
    k = held + 9
    out = nav.iterate(tick(k), {"dvl_vel_body": sample(np.array([-0.1, 0.0, 0.0]), k),
                                "dvl_valid": sample(True, k), "compass_heading_deg": heading})
    assert out["nav_dvl_ok"] and out["nav_x"] == pytest.approx(xs[-1] - T * 0.1)


# ------------------------------------------------------------------ DCC

def test_dcc_task_equals_the_study_dcc_on_the_same_measurements():
    """The firmware task and hil.study.controllers.DCC (filterpy bank) give the same
    commands for the same asynchronous measurement stream."""
    from firmware_sim.tasks.dcc import DccTask
    from hil.firmware_params import dcc_params
    from hil.scenario import load
    from hil.study import controllers as sc

    s = load("station-keep")
    task = DccTask(**dcc_params(s))
    ref = sc.DCC(s, 1, {})
    rng = np.random.default_rng(3)
    for k in range(120):
        t = k * T
        x, u_r, u_g = 0.05 * math.sin(0.6 * t), -0.1 + 0.04 * math.sin(1.1 * t), 0.02 * math.cos(t)
        meas = {"x": np.array([x + 0.01 * rng.standard_normal()])}
        inputs = {"nav_x": sample(float(meas["x"][0]), k)}
        adv_k = k if k % 4 != 3 else k - 1  # ADV ~6 Hz: every fourth tick nothing new
        ur = u_r + 0.003 * rng.standard_normal()
        if adv_k == k:
            meas["u_r"] = np.array([ur])
        inputs["adv_vel_body"] = sample(np.array([-ur, 0.0, 0.0]), adv_k)
        dvl_k = 4 * (k // 4)
        ug = u_g + 0.003 * rng.standard_normal()
        if dvl_k == k:
            meas["u_g"] = np.array([ug])
        inputs["dvl_vel_body"] = sample(np.array([ug, 0.0, 0.0]), dvl_k)
        inputs["dvl_valid"] = sample(True, dvl_k)
        n_ref = float(ref.step({}, meas)[0])
        out = task.iterate(tick(k), inputs)
        assert out["n_cmd"] == pytest.approx(n_ref, abs=1e-12, rel=1e-12), k
        assert out["est_u_f"] == pytest.approx(float(ref.estimates["u_f"][0]), abs=1e-12)
        assert out["dcc_fused"] == 1 + 2 * ("u_r" in meas) + 4 * ("u_g" in meas)


# ------------------------------------------------------------------ motor

def _maps():
    from hil.firmware_params import motor_maps
    from hil.scenario import load

    return motor_maps(load("station-keep"))


def test_motor_map_inverts_the_shafts_steady_speed():
    from firmware_sim.tasks.motor import MotorOutputTask
    from plant import propulsion

    task = MotorOutputTask(_maps())
    for n in np.linspace(-8.0, 8.0, 33):
        v, sat = task.volts(float(n))
        assert not any(sat)
        for volts, shaft in zip(v, (propulsion.PORT, propulsion.STARBOARD), strict=True):
            assert float(propulsion.steady_shaft_speed(volts, shaft)) == pytest.approx(
                n, abs=0.02)
    v, sat = task.volts(12.0)  # beyond either shaft at 24 V
    assert sat == [True, True] and v == [24.0, 24.0]


def test_motor_task_sends_can_frames_and_reads_status():
    """Lockstep: tick k sends counter k; tick k+1 waits for the status echoing k."""
    from drivers.motor_can import MotorCodec
    from firmware_sim.tasks.motor import MotorOutputTask
    from plant.motor_node import MotorNode
    from plant.propulsion import PORT, STARBOARD

    ch = f"test-motor-{id(object())}"
    task = MotorOutputTask(_maps(), can={"interface": "virtual", "channel": ch},
                           mode="lockstep", status_timeout_s=1.0)
    node_bus = can.Bus(interface="virtual", channel=ch)
    try:
        task.setup()
        node = MotorNode(node_bus, (PORT, STARBOARD))
        out = task.iterate(tick(0), {"n_cmd": sample(5.0, 0)})
        assert out["motor_cmd_seq"] == 0 and out["can_sent"] == out["can_cmd_frames"] == 2
        assert node.poll(1.0) == 2 and node.has_received(2) and node.last_command_counter() == 0
        assert np.allclose(node.voltages(), out["prop_voltage"], atol=1e-3)  # 1 mV LSB
        node.report([4.9, 4.8])
        out = task.iterate(tick(1), {"n_cmd": sample(-3.0, 1)})
        assert out["shaft_speed_rps"] == pytest.approx([4.9, 4.8], abs=1e-3)
        assert out["can_status_rx"] == 2 and out["can_status_lost"] == 0
        assert out["prop_voltage"][0] < 0 and out["prop_voltage"][1] < 0
        # no status for command 1: lockstep refuses to go on silently
        with pytest.raises(TimeoutError, match="command 1"):
            task.iterate(tick(2), {"n_cmd": sample(0.0, 2)})
        stop = task.on_stop()
        assert stop["prop_voltage"] == [0.0, 0.0]
        node.poll(1.0)
        assert node.voltages().tolist() == [0.0, 0.0]
        assert MotorCodec().decode_command is not None
    finally:
        task.teardown()
        node_bus.shutdown()


# ------------------------------------------------------------------ serial sensors

class _FakeBus:
    def __init__(self) -> None:
        self.expect = Sample(np.zeros(len(LINK_NAMES), np.int32), 0, -1, math.nan, False)

    def read_one(self, name: str) -> Sample:
        assert name == LINK_EXPECT
        return self.expect

    def set(self, k: int, **counts: int) -> None:
        v = np.zeros(len(LINK_NAMES), np.int32)
        for n, c in counts.items():
            v[LINK_NAMES.index(n)] = c
        self.expect = Sample(v, k + 1, k, k * T, True)


@pytest.fixture
def adv_on_pty():
    from drivers.adv_device import AdvEmulator
    from drivers.pty import PtyPort
    from drivers.truth import InstrumentTruth
    from firmware_sim.tasks.sensors import AdvTask

    port = PtyPort()
    dev = AdvEmulator({"velocity_range_cm_s": 200}, np.random.default_rng(0))
    dev.set_truth(InstrumentTruth(0.0, water_velocity_body=(0.3, -0.1, 0.05)))
    task = AdvTask(port.path, mode="lockstep", configure=False, velocity_range_cm_s=200,
                   read_timeout_s=0.3)
    task.name, task.bus = "adv", _FakeBus()
    task.setup()
    yield port, dev, task
    task.teardown()
    port.close()


def test_sensor_task_reads_exactly_the_announced_bytes(adv_on_pty):
    port, dev, task = adv_on_pty
    frames = b"".join(dev.poll(t) for t in (0.0, 0.2, 0.4))  # first poll schedules
    one = dev.poll(0.6)
    assert frames and one
    port.write(frames + one)
    task.bus.set(5, adv=len(frames))
    out = task.iterate(tick(5), {})
    assert out["adv_raw_n"] == len(frames)
    assert bytes(out["adv_raw"][:len(frames)]) == frames and not out["adv_raw"][len(frames):].any()
    assert out["adv_frames_ok"] == 2 and out["adv_frames_bad"] == 0
    assert np.allclose(out["adv_vel_body"], [0.3, -0.1, 0.05], atol=0.02)
    task.bus.set(6, adv=len(one))  # the rest is still there for the next tick
    out = task.iterate(tick(6), {})
    assert out["adv_frames_ok"] == 3 and out["adv_bytes"] == len(frames) + len(one)


def test_sensor_task_short_read_and_overflow_are_faults(adv_on_pty):
    port, dev, task = adv_on_pty
    task.bus.set(1, adv=10)  # announced, never written
    with pytest.raises(LinkFault, match="read 0 of 10 bytes"):
        task.iterate(tick(1), {})
    task.bus.set(2, adv=10_000)
    with pytest.raises(LinkFault, match="raw capacity"):
        task.iterate(tick(2), {})
    task.bus.set(2, adv=0)  # counts of another tick
    with pytest.raises(LinkFault, match="tick 3"):
        task.iterate(tick(3), {})


# ------------------------------------------------------------------ safety wiring

def test_safety_abort_commands_zero_volts_and_degraded_channels_are_not_fused():
    from firmware_sim.tasks.dcc import DccTask
    from firmware_sim.tasks.motor import MotorOutputTask
    from hil.firmware_params import dcc_params
    from hil.scenario import load

    motor = MotorOutputTask(_maps())
    v, _ = motor.volts(5.0)
    assert min(v) > 5.0
    ch = f"test-safety-{id(object())}"
    motor = MotorOutputTask(_maps(), can={"interface": "virtual", "channel": ch})
    try:
        motor.setup()
        out = motor.iterate(tick(0), {"n_cmd": sample(5.0, 0),
                                      "safety_thrust_ok": sample(False, 0)})
        assert out["prop_voltage"] == [0.0, 0.0]
        out = motor.iterate(tick(1), {"n_cmd": sample(5.0, 1),
                                      "safety_thrust_ok": sample(True, 1)})
        assert out["prop_voltage"] == pytest.approx(v)
    finally:
        motor.teardown()
    dcc = DccTask(**dcc_params(load("station-keep")))
    inputs = {"nav_x": sample(0.0, 0), "adv_vel_body": sample(np.array([0.1, 0, 0]), 0),
              "dvl_vel_body": sample(np.zeros(3), 0), "dvl_valid": sample(True, 0),
              "safety_use": sample(np.array([False, True, True, True]), 0)}
    assert set(dcc.measurements(tick(0), inputs)) == {"x", "u_r"}
    inputs["safety_use"] = sample(np.array([True, False, True, True]), 0)
    assert set(dcc.measurements(tick(0), inputs)) == {"x", "u_g"}
