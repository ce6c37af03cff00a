"""Heading hold at hover, firmware side: the moment PD and thruster allocation of
firmware_sim.control.heading, the schedule / autopilot tasks (wrap across north, gyro-offset
sign, compass degraded -> 0), the motor task's THRUSTER_CMD frames on a virtual CAN bus (one
transmission with the motor pair, same counter, counted for the plant's barrier), and
phoenix_config wiring them only when asked."""

from __future__ import annotations

import math

import can
import numpy as np
import pytest

from drivers.motor_can import MotorCodec
from firmware_sim.bus import Sample
from firmware_sim.control import heading as ap
from firmware_sim.task import Tick
from firmware_sim.tasks.heading import HeadingMissionTask, HeadingTask, commanded_heading_deg
from firmware_sim.tasks.motor import MotorOutputTask

DESIGN = {"inertia_kg_m2": 73.84, "damping_n_m_s": 2.61}
TH = ap.TunnelThrusters(arms_m=(0.585, 0.585), force_ref_n=8.9, ref_v=24.0, limit_v=24.0)


def _s(value, k: int, t: float | None = None, valid: bool = True) -> Sample:
    return Sample(value, k + 1, k, k * 0.125 if t is None else t, valid)


def test_moment_gains_place_the_poles() -> None:
    g = ap.moment_pd_gains(73.84, 2.61, 0.5, 0.9, TH.max_moment_nm())
    assert g.kp == pytest.approx(73.84 * 0.25)
    # closed loop I s^2 + (d + kd) s + kp: wn and zeta as asked
    wn = math.sqrt(g.kp / 73.84)
    assert wn == pytest.approx(0.5) and (2.61 + g.kd) / (2 * wn * 73.84) == pytest.approx(0.9)
    with pytest.raises(ValueError, match="kd < 0"):
        ap.moment_pd_gains(73.84, 200.0, 0.5, 0.9, 10.0)


def test_thruster_allocation_inverts_the_force_law() -> None:
    assert TH.max_moment_nm() == pytest.approx(8.9 * 2 * 0.585)
    (bow, stern), sat = ap.thruster_volts(3.0, TH)
    assert bow > 0 > stern and bow == -stern and not sat  # bow to starboard, stern to port
    f = 8.9 * bow * abs(bow) / 24.0 ** 2
    assert 0.585 * f - 0.585 * (-f) == pytest.approx(3.0)  # the plant's x_bow F + x_stern F
    (bow, stern), sat = ap.thruster_volts(-50.0, TH)
    assert (bow, stern) == (-24.0, 24.0) and sat


def test_rate_from_headings_wraps() -> None:
    assert ap.heading_rate_deg_s(359.0, 1.0, 0.5) == pytest.approx(4.0)
    assert ap.heading_rate_deg_s(1.0, 359.0, 0.5) == pytest.approx(-4.0)


def test_schedule() -> None:
    sched = ((0.0, 350.0), (20.0, 10.0))
    assert [commanded_heading_deg(sched, t) for t in (0.0, 19.875, 20.0, 99.0)] == [
        350.0, 350.0, 10.0, 10.0]
    m = HeadingMissionTask([[0.0, 350.0], [20.0, 10.0]])
    assert m.iterate(Tick(160, 20.0, 0.125, 0), {}) == {"heading_cmd_deg": 10.0}
    with pytest.raises(ValueError, match="increase"):
        HeadingMissionTask([[5.0, 1.0], [5.0, 2.0]])
    with pytest.raises(ValueError, match="at least one"):
        HeadingMissionTask([])


def _tick(task: HeadingTask, k: int, heading: float, cmd: float, use_compass: bool = True):
    return task.iterate(Tick(k, k * 0.125, 0.125, 0), {
        "compass_heading_deg": _s(heading, k), "heading_cmd_deg": _s(cmd, k),
        "safety_use": _s(np.array([True, True, use_compass, True]), k)})


def test_autopilot_turns_the_short_way_across_north() -> None:
    task = HeadingTask(DESIGN, {"arms_m": [0.585, 0.585], "force_ref_n": 8.9})
    out = _tick(task, 0, 350.0, 10.0)
    assert out["heading_error_deg"] == pytest.approx(20.0)  # not -340
    assert out["yaw_moment_cmd_nm"] > 0  # to starboard
    bow, stern = out["thruster_cmd_v"]
    assert bow > 0 > stern
    out = _tick(HeadingTask(DESIGN), 0, 10.0, 350.0)
    assert out["heading_error_deg"] == pytest.approx(-20.0) and out["yaw_moment_cmd_nm"] < 0


def test_rate_damps_and_estimate_sees_across_north() -> None:
    task = HeadingTask(DESIGN, rate_tau_s=0.0)  # raw differences
    _tick(task, 0, 359.5, 0.0)
    out = _tick(task, 1, 0.5, 0.0)  # 1 deg in 0.125 s across north: +8 deg/s
    assert out["heading_rate_deg_s"] == pytest.approx(8.0)
    # on course (+0.5 deg past) but yawing on to starboard: the moment opposes the rate
    assert out["yaw_moment_cmd_nm"] < 0


@pytest.mark.parametrize("sign,expected", [(-1, 0.0), (1, 10.0)])
def test_gyro_offset_sign(sign: int, expected: float) -> None:
    # the gyro reads true + 5; the command is the true heading 90
    task = HeadingTask(DESIGN, offset_deg=5.0, offset_sign=sign)
    out = _tick(task, 0, 95.0, 90.0)
    assert out["heading_deg_corrected"] == pytest.approx(95.0 - 5.0 if sign < 0 else 100.0)
    assert abs(out["heading_error_deg"]) == pytest.approx(expected)


def test_no_compass_or_degraded_compass_gives_zero() -> None:
    task = HeadingTask(DESIGN)
    out = task.iterate(Tick(0, 0.0, 0.125, 0), {
        "compass_heading_deg": _s(0.0, 0, valid=False), "heading_cmd_deg": _s(90.0, 0),
        "safety_use": _s(np.ones(4, bool), 0)})
    assert out["thruster_cmd_v"] == [0.0, 0.0] and out["yaw_moment_cmd_nm"] == 0.0
    out = _tick(task, 1, 0.0, 90.0, use_compass=False)
    assert out["thruster_cmd_v"] == [0.0, 0.0]
    assert _tick(task, 2, 0.0, 90.0)["thruster_cmd_v"][0] > 0  # back when it recovers


def test_bad_params_name_them() -> None:
    with pytest.raises(ValueError, match="offset_sign"):
        HeadingTask(DESIGN, offset_sign=0)
    with pytest.raises(ValueError, match="TunnelThrusters"):
        HeadingTask(DESIGN, {"force_ref_n": -1.0})
    with pytest.raises(KeyError):
        HeadingTask({"inertia_kg_m2": 1.0})


def _motor_maps():
    from hil.firmware_params import motor_maps
    from hil.scenario import load

    return motor_maps(load("station-keep"))


def _task_on_virtual_bus(channel: str, **kw) -> tuple[MotorOutputTask, can.BusABC]:
    task = MotorOutputTask(_motor_maps(), can={"interface": "virtual", "channel": channel},
                           thrusters=True, **kw)
    task.setup()
    return task, can.Bus(interface="virtual", channel=channel)


def _frames(node: can.BusABC, n: int) -> list[can.Message]:
    return [node.recv(1.0) for _ in range(n)]


def test_motor_task_sends_thruster_frame_with_the_pair_counter_and_abort() -> None:
    task, node = _task_on_virtual_bus("thr-test-1")
    codec = MotorCodec()
    try:
        ok = _s(True, 0)
        for k, volts in enumerate(([3.0, -3.0], [-24.0, 24.0], [1.0, -1.0])):
            out = task.iterate(Tick(k, k * 0.125, 0.125, 0), {
                "n_cmd": _s(4.0, k), "thruster_cmd_v": _s(volts, k), "safety_thrust_ok": ok})
            port, stbd, thr = _frames(node, 3)  # one transmission: pair, then thrusters
            assert [codec.decode_command(m).counter for m in (port, stbd)] == [k, k]
            cmd = codec.decode_thruster(thr)
            assert cmd.voltages_v == tuple(volts) and cmd.counter == k and cmd.enable
            assert out["motor_cmd_seq"] == k and out["thruster_voltage"] == volts
            assert out["can_cmd_frames"] == out["can_sent"] == 3 * (k + 1)
        out = task.iterate(Tick(3, 0.375, 0.125, 0), {
            "n_cmd": _s(4.0, 3), "thruster_cmd_v": _s([5.0, -5.0], 3),
            "safety_thrust_ok": _s(False, 3)})
        got = _frames(node, 3)
        assert codec.decode_thruster(got[2]).voltages_v == (0.0, 0.0)
        assert [codec.decode_command(m).voltage_v for m in got[:2]] == [0.0, 0.0]
        out = task.iterate(Tick(4, 0.5, 0.125, 0), {
            "n_cmd": _s(4.0, 4), "thruster_cmd_v": _s([math.nan, 1.0], 4),
            "safety_thrust_ok": ok})
        assert out["thruster_voltage"] == [0.0, 0.0]
        _frames(node, 3)
        with pytest.raises(ValueError, match="limit"):
            task.iterate(Tick(5, 0.625, 0.125, 0), {
                "n_cmd": _s(4.0, 5), "thruster_cmd_v": _s([25.0, 0.0], 5),
                "safety_thrust_ok": ok})
        stop = task.on_stop()
        assert stop["thruster_voltage"] == [0.0, 0.0]
        thr = [codec.decode_thruster(m) for m in _frames(node, 3)][2]
        assert thr.voltages_v == (0.0, 0.0) and thr.counter == 5
        assert task.frames_sent == task.frames_out == 3 * 6
    finally:
        task.teardown()
        node.shutdown()


def test_can_faults_drop_the_thruster_frame_with_its_pair() -> None:
    """off from 0.25 s to 0.5 s: ticks 2 and 3 send nothing - neither pair nor thrusters -
    and the frame count that left the layer stops with them."""
    from hil.faults import make

    off = make({"kind": "off", "target": "can", "start_s": 0.25, "duration_s": 0.25})
    task, node = _task_on_virtual_bus("thr-test-2", can_faults=[off.as_dict()])
    codec = MotorCodec()
    try:
        left = []
        for k in range(6):
            out = task.iterate(Tick(k, k * 0.125, 0.125, 0), {
                "n_cmd": _s(4.0, k), "thruster_cmd_v": _s([2.0, -2.0], k),
                "safety_thrust_ok": _s(True, k)})
            left.append(out["can_cmd_frames"])
        assert left == [3, 6, 6, 6, 9, 12] and task.frames_sent == 18
        got = []
        while (m := node.recv(0.2)) is not None:
            got.append(m)
        ids = [m.arbitration_id for m in got]
        assert ids == [0x101, 0x102, 0x103] * 4
        counters = [(codec.decode_command(m) or codec.decode_thruster(m)).counter for m in got]
        assert counters == [0] * 3 + [1] * 3 + [4] * 3 + [5] * 3
        assert task.stats()["faults"]["frames_dropped"] == 6
    finally:
        task.teardown()
        node.shutdown()


def test_motor_task_thruster_params_are_checked() -> None:
    with pytest.raises(ValueError, match="thruster_limit_v"):
        MotorOutputTask(_motor_maps(), thrusters=True, thruster_limit_v=31.0)
    with pytest.raises(ValueError, match="thrusters"):
        MotorOutputTask(_motor_maps(), thrusters="yes")


def test_phoenix_config_wires_heading_only_when_asked() -> None:
    from firmware_sim.computers import plan
    from firmware_sim.phoenix import HEADING_FIELDS, PHOENIX_FIELDS, phoenix_config
    from firmware_sim.tasks.serial_sensor import LINK_NAMES

    ports = {n: f"/dev/null-{n}" for n in LINK_NAMES}
    base = dict(mode="lockstep", ports=ports, dcc={}, motor={"maps": {}, "can": {"x": 1}})
    plain = phoenix_config(**base)
    assert plain.fields == PHOENIX_FIELDS
    assert [t.name for c in plain.computers for t in c.tasks] == [
        "dvl", "adv", "compass", "aux", "navigation", "safety", "dcc", "motor"]
    cfg = phoenix_config(**base, log="/tmp/x.mcap", heading={
        "schedule": [[0, 350], [20, 10]], "design": DESIGN, "offset_sign": 1})
    names = {c.name: [t.name for t in c.tasks] for c in cfg.computers}
    assert names["mission"][-3:] == ["heading_mission", "heading", "logger"]
    assert names["execution"] == ["motor"]  # one CAN node drives every actuator
    assert cfg.fields == PHOENIX_FIELDS + HEADING_FIELDS
    motor = next(t for c in cfg.computers for t in c.tasks if t.name == "motor")
    assert motor.params["can"] == {"x": 1} and motor.params["thrusters"] is True
    assert "thruster_cmd_v" in motor.consumes and "thruster_voltage" in motor.produces
    plain_motor = plain.computers[1].tasks[0]
    assert "thrusters" not in plain_motor.params and plain_motor.consumes is None
    p = plan(cfg)  # data flow: compass -> heading -> motor, checked at start-up
    st = {t.name: t.stage for t in p.tasks}
    assert st["compass"] < st["heading"] < st["motor"]
    assert st["heading_mission"] < st["heading"]
    with pytest.raises(ValueError, match="unknown key"):
        phoenix_config(**base, heading={"schedule": [[0, 1]], "design": DESIGN, "kp": 1})
    with pytest.raises(ValueError, match="'design' is required"):
        phoenix_config(**base, heading={"schedule": [[0, 1]]})
