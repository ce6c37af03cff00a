"""heading-shortest-turn through the full stack (lockstep): plant yaw on the tunnel
thrusters, TCM2 bytes, compass and heading tasks, THRUSTER_CMD on CAN. The turns go the
short way and the drill fails with the wrap patched out of the firmware; the compass bias
through the device bridge shows the gyro-offset sign error doubling the heading error."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from hil import drills
from hil.drills import heading as hd

HERE = Path(__file__).resolve().parent


def _checks(r):
    return {c.expectation: c for c in r.checks}


def test_turns_across_north_go_the_short_way() -> None:
    r = drills.run_drill("heading-shortest-turn", parts=("turn",))
    assert r.mode == "lockstep"
    assert r.passed, [c for c in r.checks if not c.passed]
    m = r.measured
    for tag, short in (("350->10", 20.0), ("10->350", -20.0)):
        assert m[f"long_arc_excursion_deg_{tag}"] < 0.5  # no backing off, no overshoot
        # a 20 deg turn: within 2 deg after 5-12 s (PD at wn 0.5 rad/s, zeta 0.9, rate
        # from differenced headings), far inside the 15 s the 340 deg long way needs at full moment
        assert 5.0 < m[f"t_reach_s_{tag}"] < 12.0
        assert m[f"firmware_error_at_command_deg_{tag}"] == pytest.approx(short, abs=1.0)
    assert 10.0 < m["thruster_peak_v_first_turn"] <= 24.0
    assert m["max_rate_deg_s"] == pytest.approx(23.4, abs=0.1)  # plant.yaw at full moment


def test_turn_fails_with_the_wrap_patched_out(monkeypatch) -> None:
    # the supervisor checks the class here, the spawner's children load it from PYTHONPATH
    monkeypatch.syspath_prepend(str(HERE))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [str(HERE), *filter(None, [os.environ.get("PYTHONPATH")])]))
    r = drills.run_drill("heading-shortest-turn", parts=("turn",), turn_s=25.0, overrides={
        "heading.autopilot": "_heading_mutants:NoWrapHeadingTask"})  # the first turn only
    c = _checks(r)
    assert not r.passed
    assert c["run completed"].passed  # the stack ran; the autopilot turned the long way
    long_arc = [v for k, v in c.items() if k.startswith("350->10: excursion")][0]
    assert not long_arc.passed and long_arc.measured > 90.0
    assert not [v for k, v in c.items() if k.startswith("350->10: firmware's error")][0].passed
    assert r.measured["firmware_error_at_command_deg_350->10"] == pytest.approx(-340.0, abs=2)


def test_gyro_offset_sign_error_doubles_the_error() -> None:
    r = drills.run_drill("heading-shortest-turn", parts=("gyro",), bias_deg=5.0)
    assert r.passed, [c for c in r.checks if not c.passed]
    m = r.measured
    assert m["steady_error_deg_uncorrected"] == pytest.approx(-5.0, abs=0.3)
    assert m["steady_error_deg_sign_error"] == pytest.approx(-10.0, abs=0.3)
    assert abs(m["steady_error_deg_corrected"]) < 0.3
    assert (r.faults[0]["kind"], r.faults[0]["target"]) == ("wrong", "compass")


def test_schedule_overrides_fly_the_schedule() -> None:
    from hil.heading_hold import heading_params
    from hil.scenario import load

    base = load("heading-hold")
    s = base.with_overrides(hd.schedule_overrides(((0.0, 170.0), (3.0, -170.0))))
    assert s.heading.schedule(s.vehicle.heading_deg) == [(0.0, 170.0), (3.0, -170.0)]
    assert s.vehicle.heading_deg == 170.0 and s.heading.yaw
    assert heading_params(s)["schedule"] == [[0.0, 170.0], [3.0, -170.0]]
    assert (s.sea, s.current, s.controller, s.run) == (base.sea, base.current,
                                                       base.controller, base.run)


@pytest.mark.slow
def test_full_drill_passes_and_is_deterministic() -> None:
    r = drills.run_drill("heading-shortest-turn")
    assert r.passed and r.mode == "lockstep"
    r2 = drills.run_drill("heading-shortest-turn")
    assert r2.measured == r.measured  # lockstep: one seed, the same bytes and numbers


@pytest.mark.slow
def test_turn_realtime() -> None:
    r = drills.run_drill("heading-shortest-turn", mode="realtime", parts=("turn",))
    assert r.mode == "realtime"
    assert r.passed, [c for c in r.checks if not c.passed]
