"""The mission manager's leg sequencing, the dead reckoning with the directional-gyro offset
(and its sea-trial sign error), and the mission task's heading and shaft-speed commands."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_sim.bus import Sample
from firmware_sim.mission import MODE_CODES, Leg, MissionManager, bearing_deg
from firmware_sim.task import Tick
from firmware_sim.tasks.mission import MissionNavigationTask, MissionTask, steady_shaft_speed

T = 0.125


def _sample(value, k: int) -> Sample:
    return Sample(value, 2 * (k + 1), k, k * T, True)


def _legs():
    return [Leg("time", heading_deg=30.0, duration_s=10.0, rpm=600.0),
            Leg("waypoint", x_m=20.0, y_m=0.0, watch_circle_m=6.0, timeout_s=30.0,
                speed_mps=1.0),
            Leg("station", x_m=20.0, y_m=0.0, heading_deg=90.0, duration_s=5.0)]


def test_legs_run_in_order_time_then_watch_circle_then_station():
    m = MissionManager(_legs())
    seen = []
    x = 0.0
    for k in range(int(40 / T)):
        t = k * T
        g = m.step(t, x, 0.0)
        seen.append((t, g.mode, g.leg))
        if g.mode == "waypoint":
            x += T * 1.0  # 1 m/s straight at the waypoint
    modes = [s[1] for s in seen]
    assert modes[0] == "time" and "waypoint" in modes and "station" in modes
    assert modes[-1] == "done"
    ev = [(e.leg, e.what) for e in m.events]
    assert ev == [(0, "started"), (0, "elapsed"), (1, "started"), (1, "arrived"),
                  (2, "started"), (2, "elapsed"), (3, "done")]
    arrived = next(e for e in m.events if e.what == "arrived")
    # the watch circle is a DIAMETER (Table D.1): arrival inside 3 m of (20, 0), not 6 m
    assert 2.9 <= arrived.distance_m <= 3.0
    assert arrived.t_s == pytest.approx(10.0 + 17.0, abs=T)
    station = next(e for e in m.events if e.leg == 2 and e.what == "elapsed")
    assert station.t_s - arrived.t_s == pytest.approx(5.0, abs=T)


def test_waypoint_timeout_goes_on_or_aborts():
    legs = [Leg("waypoint", x_m=100.0, y_m=0.0, watch_circle_m=6.0, timeout_s=20.0, rpm=500),
            Leg("time", heading_deg=0.0, duration_s=5.0, rpm=500)]
    for policy, last in (("next", "done"), ("abort", "aborted")):
        m = MissionManager(legs, on_timeout=policy)
        for k in range(int(40 / T)):
            g = m.step(k * T, 0.0, 0.0)  # never gets there
        assert g.mode == last
        to = next(e for e in m.events if e.what == "timeout")
        assert to.leg == 0 and to.t_s == pytest.approx(20.0, abs=T)
        assert to.distance_m == pytest.approx(100.0)
        assert any(e.leg == 1 and e.what == "started" for e in m.events) == (policy == "next")


def test_line_of_sight_bearing_is_atan2_range():
    assert bearing_deg(0, 0, 50, 0) == pytest.approx(0.0)
    assert bearing_deg(0, 0, 0, 10) == pytest.approx(90.0)
    # Table D.1's leg (140, -90) -> (100, -85): +172.9, after -166 on the leg before
    assert bearing_deg(140, -90, 100, -85) == pytest.approx(172.87, abs=0.01)
    assert bearing_deg(180, -80, 140, -90) == pytest.approx(-165.96, abs=0.01)


def test_leg_validation_names_the_field():
    with pytest.raises(ValueError, match="duration_s"):
        Leg("time", heading_deg=0.0, duration_s=-1.0, rpm=100)
    with pytest.raises(ValueError, match="leg type"):
        Leg("loiter")
    with pytest.raises(ValueError, match="exactly one of speed_mps and rpm"):
        Leg("time", heading_deg=0.0, duration_s=1.0)


def _dead_reckon(bias_deg: float, offset_deg: float, sign: int, ref: float = 85.0,
                 true_heading: float = 130.0, seconds: float = 100.0):
    """Fly 1 m/s straight at ``true_heading`` for ``seconds``; the gyro reads true + bias."""
    nav = MissionNavigationTask(reference_deg=ref, offset_deg=offset_deg, offset_sign=sign)
    out = None
    for k in range(int(seconds / T)):
        tick = Tick(k, k * T, T, 0)
        inputs = {"compass_heading_deg": _sample((true_heading + bias_deg) % 360.0, k),
                  "dvl_vel_body": _sample(np.array([1.0, 0.0, 0.0]), k),
                  "dvl_valid": _sample(True, k)}
        out = nav.iterate(tick, inputs)
    return out


def test_dead_reckoning_in_the_reference_frame():
    out = _dead_reckon(0.0, 0.0, -1)
    x, y = out["nav_xy"]
    # 100 m along 130 true = 45 deg to starboard of the 85 deg reference
    assert x == pytest.approx(100 * math.cos(math.radians(45)), rel=1e-9)
    assert y == pytest.approx(100 * math.sin(math.radians(45)), rel=1e-9)
    assert out["nav_heading_deg"] == pytest.approx(130.0)


def test_gyro_offset_sign_error_doubles_the_heading_error():
    """The gyro reads true - 100 (zeroed on a ship's head of 100 deg); the firmware's
    offset is -100. Subtracted (sign -1) the track is true; added (+1, the sea-trial bug)
    the heading is off by twice the ship's heading, 200 deg ("ended up with twice the
    ship's heading ... error", 1104_02) and so is the dead-reckoned track."""
    bias = -100.0
    good = _dead_reckon(bias, bias, -1)
    bad = _dead_reckon(bias, bias, +1)
    assert good["nav_heading_deg"] == pytest.approx(130.0)
    err = (bad["nav_heading_deg"] - 130.0 + 180.0) % 360.0 - 180.0
    assert err == pytest.approx(2 * bias + 360.0 if 2 * bias < -180 else 2 * bias)
    gx, gy = good["nav_xy"]
    bx, by = bad["nav_xy"]
    track_err = math.degrees(math.atan2(by, bx) - math.atan2(gy, gx))
    assert ((track_err + 180) % 360) - 180 == pytest.approx(((2 * bias + 180) % 360) - 180,
                                                            abs=1e-6)
    assert math.hypot(bx - gx, by - gy) == pytest.approx(2 * 100 * math.sin(math.radians(100)),
                                                         rel=1e-6)


def test_dead_reckoning_holds_position_after_the_dvl_goes_silent():
    nav = MissionNavigationTask(reference_deg=0.0, hold_s=1.0)
    for k in range(80):
        fresh = k < 40 and k % 4 == 0  # 2 Hz pings for 5 s, then nothing
        inputs = {"compass_heading_deg": _sample(0.0, k),
                  "dvl_vel_body": Sample(np.array([0.5, 0.0, 0.0]), 1, (k // 4) * 4 if
                                         fresh else min(k, 36), 0.0, True),
                  "dvl_valid": Sample(True, 1, (k // 4) * 4 if fresh else min(k, 36), 0.0,
                                      True)}
        out = nav.iterate(Tick(k, k * T, T, 0), inputs)
    # 37 ticks of velocity up to the last ping (tick 36) plus hold_s = 1 s (8 ticks)
    x = out["nav_xy"][0]
    assert x == pytest.approx(0.5 * T * (36 + 1 + 8), abs=0.5 * T)
    assert out["nav_dvl_ok"] is False


def test_mission_task_commands_true_heading_and_model_shaft_speed():
    legs = [{"type": "time", "heading_deg": -90.0, "duration_s": 5.0, "speed_mps": 1.0},
            {"type": "station", "x_m": 0.0, "y_m": 0.0, "heading_deg": 0.0,
             "duration_s": 5.0}]
    task = MissionTask(legs, reference_deg=85.0)
    out = task.iterate(Tick(0, 0.0, T, 0), {"nav_xy": _sample([0.0, 0.0], 0)})
    assert out["heading_cmd_deg"] == pytest.approx(355.0)  # -90 relative to 085 true
    assert out["mission_mode"] == MODE_CODES["time"]
    n = out["mission_n_cmd"]
    # the firmware's surge model at rest: alpha u|u| + beta n|n| + gamma |n| u = 0
    from firmware_sim.model import SurgeModelParams

    p = SurgeModelParams()
    assert p.alpha * 1.0 + p.beta * n * n + p.gamma * n * 1.0 == pytest.approx(0.0, abs=1e-9)
    assert steady_shaft_speed(0.5) == pytest.approx(0.5 * n, rel=1e-9)  # quadratic: linear
    out = task.iterate(Tick(48, 6.0, T, 0), {"nav_xy": _sample([0.0, 0.0], 48)})
    assert out["mission_mode"] == MODE_CODES["station"] and math.isnan(out["mission_n_cmd"])
    assert out["heading_cmd_deg"] == pytest.approx(85.0)
