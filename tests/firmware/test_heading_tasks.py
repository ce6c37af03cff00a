"""Heading hold at hover, firmware side: the moment PD and thruster allocation of
firmware_sim.control.heading, the schedule / autopilot tasks (wrap across north, gyro-offset
sign, compass degraded -> 0), the thruster output task's frames on a virtual CAN bus, and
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
from firmware_sim.tasks.thrusters import ThrusterOutputTask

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


def _task_on_virtual_bus(channel: str) -> tuple[ThrusterOutputTask, can.BusABC]:
    task = ThrusterOutputTask(can={"interface": "virtual", "channel": channel})
    task.setup()
    return task, can.Bus(interface="virtual", channel=channel)


def test_thruster_task_frames_counter_and_abort() -> None:
    task, node = _task_on_virtual_bus("thr-test-1")
    codec = MotorCodec()
    try:
        ok = _s(True, 0)
        for k, volts in ((0, [3.0, -3.0]), (1, [-24.0, 24.0]), (257, [1.0, -1.0])):
            out = task.iterate(Tick(k, k * 0.125, 0.125, 0),
                               {"thruster_cmd_v": _s(volts, k), "safety_thrust_ok": ok})
            cmd = codec.decode_thruster(node.recv(1.0))
            assert cmd.voltages_v == tuple(volts) and cmd.counter == k % 256 and cmd.enable
            assert out["thruster_cmd_seq"] == k % 256 and out["thruster_voltage"] == volts
        out = task.iterate(Tick(258, 0.0, 0.125, 0), {"thruster_cmd_v": _s([5.0, -5.0], 258),
                                                      "safety_thrust_ok": _s(False, 258)})
        assert codec.decode_thruster(node.recv(1.0)).voltages_v == (0.0, 0.0)
        out = task.iterate(Tick(259, 0.0, 0.125, 0), {
            "thruster_cmd_v": _s([math.nan, 1.0], 259), "safety_thrust_ok": ok})
        assert out["thruster_voltage"] == [0.0, 0.0]
        with pytest.raises(ValueError, match="limit"):
            task.iterate(Tick(260, 0.0, 0.125, 0), {"thruster_cmd_v": _s([25.0, 0.0], 260),
                                                    "safety_thrust_ok": ok})
        task.on_stop()
        assert codec.decode_thruster(node.recv(1.0)).voltages_v == (0.0, 0.0)
        assert task.frames_sent == 6
    finally:
        task.teardown()
        node.shutdown()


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
    assert names["execution"] == ["motor", "thrusters"]
    assert cfg.fields == PHOENIX_FIELDS + HEADING_FIELDS
    thr = next(t for c in cfg.computers for t in c.tasks if t.name == "thrusters")
    assert thr.params["can"] == {"x": 1}  # rides the motor link's bus
    p = plan(cfg)  # data flow: compass -> heading -> thrusters, checked at start-up
    st = {t.name: t.stage for t in p.tasks}
    assert st["compass"] < st["heading"] < st["thrusters"]
    assert st["heading_mission"] < st["heading"]
    with pytest.raises(ValueError, match="unknown key"):
        phoenix_config(**base, heading={"schedule": [[0, 1]], "design": DESIGN, "kp": 1})
    with pytest.raises(ValueError, match="'design' is required"):
        phoenix_config(**base, heading={"schedule": [[0, 1]]})
