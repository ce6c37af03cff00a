"""The link drills (hil.drills.links) on the full lockstep stack: CAN motor link off ->
motor link lost abort, 0 V, the plant gets no command and its motor controllers' command
watchdog stops the shafts inside the loss; plant link off -> every line silent,
plant link lost abort; plant link delayed -> position std vs the clean run. A fault with
no effect fails its drill; faulted runs are deterministic per seed."""

from __future__ import annotations

import pytest

from hil.drills import DRILLS
from hil.drills.links import can_loss, plant_link_off


def _by_text(result, text: str):
    return next(c for c in result.checks if text in c.expectation)


def test_links_drills_are_registered():
    assert {"can-loss", "plant-link-off", "plant-link-delayed"} <= set(DRILLS)
    assert DRILLS["can-loss"].modes == ("lockstep",)


def test_can_loss_drill_on_the_stack():
    r = can_loss(seed=1)
    assert r.passed, [c for c in r.checks if not c.passed]
    m = r.measured
    assert 0.0 <= m["abort_after_s"] <= 0.5  # SafetyPolicy.motor_timeout_s
    assert m["plant_command_gaps_port"] == m["plant_command_gaps_stbd"] == 80
    assert m["status_lost"] == 160  # both shafts' status of the 80 steps
    assert m["applied_volts_change_before_watchdog"] == 0.0  # the last command held 1 s
    assert m["applied_volts_after_watchdog"] == 0.0 and m["plant_watchdog_trips"] == 2
    assert m["shaft_rps_loss_start"] > 0.5 > 0.05 > m["shaft_rps_after_watchdog"]
    assert m["shaft_rps_last_2s"] < 0.01
    aborts = [e for e in r.safety_events if e["action"] == "abort"]
    assert [e["cause"] for e in aborts] == ["motor_link"]


def test_plant_link_off_drill_on_the_stack():
    r = plant_link_off(seed=1)
    assert r.passed, [c for c in r.checks if not c.passed]
    m = r.measured
    assert 0.0 <= m["abort_after_s"] <= 1.125  # plant_link_s + one tick
    assert m["bytes_in_window"] == 0 and m["bytes_window_before"] > 1000
    assert m["truths_dropped"] == 80
    assert "plant_link" in [e["cause"] for e in r.safety_events if e["action"] == "abort"]


@pytest.mark.slow
def test_link_drills_fail_when_the_fault_has_no_effect():
    r = can_loss(seed=1, start_s=50.0, run_s=24.0)  # scheduled after the run's end
    assert not r.passed
    assert not _by_text(r, "missed exactly").passed
    r = plant_link_off(seed=1, start_s=50.0, run_s=24.0)
    assert not r.passed and not _by_text(r, "device bridge dropped").passed


@pytest.mark.slow
def test_can_faulted_run_is_deterministic_per_seed():
    from hil.drills.core import hil_run

    spec = ["intermittent:target=can,start_s=5,duration_s=10,p=0.3"]
    out = []
    for _ in range(2):
        with hil_run(3, 20.0, faults=spec) as (s, _run, _):
            out.append((s["commands_digest"], s["can"]["status_lost"],
                        s["can"]["plant"]["commands"]["port"]["lost"], s["exit_code"]))
    assert out[0] == out[1] and out[0][3] == 0
    assert out[0][1] > 0 and out[0][2] > 0  # the fault dropped frames both ways


@pytest.mark.slow
def test_plant_link_delayed_drill_on_the_stack():
    r = DRILLS["plant-link-delayed"].run(seed=1)
    assert r.passed, [c for c in r.checks if not c.passed]
    assert r.measured["position_std_delayed_m"] > r.measured["position_std_clean_m"]
