"""The plant's lockstep barrier counts CAN command frames (wire ``step_request.command_frames``)
instead of comparing 8-bit counters - on the full lockstep stack:

* ``garbage`` on the CAN link at a high rate (30 % of frames get a bit flipped, both
  directions): flipped Counter bytes leave the shafts on different counters, which no
  counter-equality barrier could satisfy; the run completes, the plant's counter statistics
  show the corruption, and the run is the same per seed;
* ``off`` on the CAN link for 20 s (160 ticks, more than half the 8-bit counter range) on
  the heading-hold scenario with the plant's yaw on: THRUSTER_CMD goes through the motor
  task's fault layer with the motor pair, so the thrusters get no frame in the window (their
  drive's command watchdog cuts them), and the barrier does not stall when the link comes
  back.
"""

from __future__ import annotations

from hil.drills.core import hil_run

RUN_S = 40.0
TICKS = int(RUN_S * 8)
SAME_PER_SEED = ("commands_digest", "position_std_m", "drr", "rpm_std_norm", "can",
                 "safety_events", "exit_code", "ticks")
"""Summary entries that depend on nothing but the seed (no wall-clock timings)."""


def test_can_garbage_at_30_percent_completes_and_is_deterministic_per_seed():
    spec = ["garbage:target=can,rate=0.3"]
    runs = []
    for _ in range(2):
        with hil_run(2, RUN_S, faults=spec) as (s, _run, _):
            runs.append({k: s[k] for k in SAME_PER_SEED})
    s = runs[0]
    assert runs[1] == s
    assert s["exit_code"] == 0 and s["ticks"] == TICKS
    can = s["can"]
    faults = can["faults"]
    # both directions: the task's commands and the plant's status frames, 30 % flipped
    frames = can["frames_sent"] + can["status_received"]
    assert faults["frames_dropped"] == 0 and 0.25 < faults["bits_flipped"] / frames < 0.35
    plant = can["plant"]
    # a received frame is a received frame: every command frame arrived and was counted
    # (the last tick's pair and the stop pair are sent after the plant's last step)
    assert plant["command_frames"] == can["frames_sent"] - 2 == 2 * (TICKS - 1)
    cmds = plant["commands"]
    assert cmds["port"]["received"] == cmds["stbd"]["received"] == TICKS - 1
    # the corruption shows in the plant's view of the counters: gaps and repeats
    assert all(cmds[s]["lost"] > 0 for s in cmds)
    assert sum(cmds[s]["duplicates"] for s in cmds) > 0
    assert can["status_lost"] > 0  # and in the executive's view of the status counters


def test_can_off_20_s_with_yaw_cuts_the_thrusters_and_never_stalls():
    spec = ["off:target=can,start_s=10,duration_s=20"]
    with hil_run(1, RUN_S, faults=spec, scenario="heading-hold") as (s, run, _):
        heading = dict(run.series.heading)
    assert s["exit_code"] == 0 and s["ticks"] == TICKS  # no barrier stall after 160 ticks
    window = 160  # ticks 80..239: t in [10, 30) s
    can = s["can"]
    # per tick one transmission of three command frames (motor pair + THRUSTER_CMD), and
    # both shafts' status frames of the steps in the window
    assert can["faults"]["frames_dropped"] == 3 * window + 2 * window
    plant = can["plant"]
    thr = plant["thruster_commands"]
    # no THRUSTER_CMD in the window: one gap of exactly the window's ticks, and the thruster
    # drive's command watchdog cut both thrusters once (as the motor controllers' did)
    assert thr == {"received": TICKS - 1 - window, "lost": window, "duplicates": 0,
                   "watchdog_trips": 1}
    assert plant["commands"]["port"]["lost"] == plant["commands"]["stbd"]["lost"] == window
    assert plant["watchdog_trips"] == 2
    assert plant["command_frames"] == 3 * (TICKS - 1 - window)
    assert sorted(heading) == list(range(1, TICKS))  # the plant stepped (yawing) throughout
    aborts = [e for e in s["safety_events"] if e["action"] == "abort"]
    assert [e["cause"] for e in aborts] == ["motor_link"]
