"""Executive-task faults applied by the tasks themselves (firmware_sim.task_faults):
task_crash, task_hang, slow - on the demo wiring, lockstep unless stated."""

import dataclasses
import time

import pytest

from drivers.fault_injection import FaultSpec
from firmware_sim.computers import ConfigError, Plan, plan
from firmware_sim.demo import demo_config
from firmware_sim.supervisor import Executive, ExecutiveFault

PERIOD = 0.125


def _cfg(*faults, mode="lockstep", sink=None, **kw):
    cfg = demo_config(mode=mode, priority=None, task_priority=None, sink=sink)
    return dataclasses.replace(cfg.with_task_faults(faults), **kw)


def _history(cfg, ticks, fields=("rpm_cmd", "volt_cmd")):
    """Run ``ticks`` lockstep ticks; per tick the (tick, seq) of each field; the summary."""
    ex = Executive(cfg)
    ex.start()
    rows = []
    try:
        for _ in range(ticks):
            ex.step()
            b = ex.bus.read(fields)
            rows.append({f: (b[f].tick, b[f].seq, float(b[f].value[0])) for f in fields})
    finally:
        s = ex.stop("end of run")
    return rows, s, ex.prefix


def test_faults_travel_with_the_plan_and_bad_ones_are_refused():
    f = FaultSpec("slow", "task.dcc", 1.0, 2.0, {"delay_s": 0.3})
    p = plan(_cfg(f))
    back = Plan.from_json(p.to_json())
    assert back.task("dcc").faults == (f.as_dict(),)
    assert back.task("navigation").faults == ()
    with pytest.raises(ConfigError, match=r"task\.nope: not an executive task"):
        _cfg(FaultSpec("task_crash", "task.nope"))
    with pytest.raises(ConfigError, match=r"task 'nope': no such task"):
        _cfg().with_task("nope", faults=())
    bad = [({"kind": "garbage", "target": "task.dcc"}, "not a task fault"),
           ({"kind": "delayed", "target": "task.dcc", "params": {}}, "latency_s > 0"),
           ({"kind": "off", "target": "task.dcc", "params": {"p": 1}}, "takes no param"),
           ({"kind": "slow", "target": "task.dcc", "params": {}}, "delay_s > 0"),
           ({"kind": "slow", "target": "task.dcc", "params": {"delay_s": -1}}, "delay_s > 0"),
           ({"kind": "task_crash", "target": "task.navigation"}, "is not this task"),
           ({"kind": "task_crash", "target": "task.dcc", "start_s": -1}, "start_s must be"),
           ({"target": "task.dcc"}, "not a fault")]
    for d, match in bad:
        cfg = _cfg().with_task("dcc", faults=(d,))
        with pytest.raises(ConfigError, match=rf"task 'dcc' faults\[0\].*{match}"):
            Executive(cfg)


def test_task_crash_takes_the_crash_path_named(nothing_left):
    ex = Executive(_cfg(FaultSpec("task_crash", "task.dcc", 1.0)))
    ex.start()
    with pytest.raises(ExecutiveFault, match=r"dcc .*exited with code 1: InjectedFault: "
                       r"injected fault task_crash@task\.dcc at t=1\.000 s"):
        ex.step(40)
    s = ex.summary
    assert s["ticks_done"] == 8  # ticks 0..7 done; the crash came at tick 8 (t = 1.0 s)
    assert s["children"]["dcc"]["exit"] == 1 and s["timing"]["dcc"]["state"] == "fault"
    assert s["safe_state"]["prop_voltage"] == {"value": 0.0, "by": "motor_output"}
    nothing_left(s, ex.prefix)


def test_task_fault_acts_only_from_its_start():
    rows, s, _ = _history(_cfg(FaultSpec("task_crash", "task.dcc", 10.0)), 16)
    assert not s["fault"] and s["ticks_done"] == 16
    assert [r["rpm_cmd"][0] for r in rows] == list(range(16))


def test_task_hang_blocks_until_the_supervisor_stops_it(nothing_left):
    cfg = _cfg(FaultSpec("task_hang", "task.dcc", 0.5), lockstep_timeout=0.5)
    ex = Executive(cfg)
    ex.start()
    t0 = time.monotonic()
    with pytest.raises(ExecutiveFault,
                       match=r"lockstep tick 4 not done within 0\.5 s: task 'dcc' not ticking"):
        ex.step(40)
    assert time.monotonic() - t0 < 5.0  # timeout + grace + SIGTERM, nothing waited for long
    s = ex.summary
    assert s["ticks_done"] == 4
    assert s["children"]["dcc"]["exit"] == 1  # left through the crash path once signalled
    assert "task_hang@task.dcc" in s["timing"]["dcc"]["msg"]
    # the motor task was alive and zeroed itself
    assert s["safe_state"]["prop_voltage"] == {"value": 0.0, "by": "motor_output"}
    nothing_left(s, ex.prefix)


def test_hung_actuator_is_zeroed_by_the_supervisor(nothing_left):
    ex = Executive(_cfg(FaultSpec("task_hang", "task.motor_output", 0.25),
                        lockstep_timeout=0.5))
    ex.start()
    with pytest.raises(ExecutiveFault, match="task 'motor_output' not ticking"):
        ex.step(40)
    assert ex.summary["safe_state"]["prop_voltage"]["by"] == "supervisor"
    nothing_left(ex.summary, ex.prefix)


def test_slow_in_lockstep_publishes_late_and_skips_runs_deterministically(nothing_left):
    """delay 0.3 s on the 8 Hz dcc from t = 1 s for 1 s: runs at ticks 8, 11, 14 overrun
    (busy until +0.3 s = 2.4 ticks); each output appears at the first tick at or after its
    completion (11, 14, 17); ticks 9, 10, 12, 13, 15, 16 are skipped activations."""
    f = FaultSpec("slow", "task.dcc", 1.0, 1.0, {"delay_s": 0.3})
    rows, s, prefix = _history(_cfg(f), 24)
    ticks = [r["rpm_cmd"][0] for r in rows]
    assert ticks[:8] == list(range(8))
    # the tick at which the value on the bus appeared: held while the dcc is busy
    assert ticks[8:18] == [7, 7, 7, 11, 11, 11, 14, 14, 14, 17]
    assert ticks[18:] == list(range(18, 24))
    # the value appearing at tick 11 is the one computed from tick 8's inputs
    ref, _, _ = _history(_cfg(), 24)
    assert rows[11]["rpm_cmd"][2] == ref[8]["rpm_cmd"][2]
    # downstream sees the stale command while the dcc is busy
    assert rows[9]["volt_cmd"][0] == 9 and rows[9]["volt_cmd"][2] == rows[7]["volt_cmd"][2]
    dcc = s["timing"]["dcc"]
    assert (dcc["runs"], dcc["overruns"], dcc["missed"]) == (24 - 6, 6, 3)
    assert dcc["exec_max_ms"] >= 300.0  # the injected execution time is reported
    assert s["timing"]["navigation"]["runs"] == 24 and s["timing"]["navigation"]["missed"] == 0
    assert [r["rpm_cmd"][:2] for r in ref] != [r["rpm_cmd"][:2] for r in rows]
    again, _, _ = _history(_cfg(f), 24)
    assert again == rows  # the same every run: sim time only
    nothing_left(s, prefix)


def test_slow_run_has_its_side_effects_at_completion_in_lockstep(tmp_path, nothing_left):
    """The motor driver line of a slowed run (written inside iterate) appears when the run
    completes, 3 ticks after its release (0.3 s at 8 Hz), with the release's tick and
    inputs; the releases in between send nothing."""
    sink = tmp_path / "motor.txt"
    cfg = _cfg(FaultSpec("slow", "task.motor_output", 1.0, 0.1, {"delay_s": 0.3}),
               sink=str(sink))
    ex = Executive(cfg)
    ex.start()
    seen = []
    try:
        for _ in range(14):
            ex.step()
            seen.append([ln.split()[0] for ln in sink.read_text().splitlines()])
    finally:
        s = ex.stop("end of run")
    assert seen[7][-1] == "7"
    assert seen[8] == seen[9] == seen[10] == seen[7]  # tick 8's run still busy: no line
    assert seen[11][-2:] == ["8", "11"]  # completes at 11 (its own tick), then 11 runs
    assert seen[13][-3:] == ["11", "12", "13"]
    assert s["timing"]["motor_output"]["missed"] == 1
    nothing_left(s, ex.prefix)


def test_slow_within_the_period_meets_its_deadline_in_lockstep():
    rows, s, _ = _history(_cfg(FaultSpec("slow", "task.dcc", 0.0, None, {"delay_s": 0.1})), 12)
    assert [r["rpm_cmd"][0] for r in rows] == list(range(12))
    assert s["timing"]["dcc"]["missed"] == 0 and s["timing"]["dcc"]["overruns"] == 0
    assert s["timing"]["dcc"]["exec_p50_ms"] >= 100.0


def test_slow_in_realtime_overruns_on_the_wall_clock(nothing_left):
    """realtime: a real sleep. delay 0.2 s > the 0.125 s tick: every tick the dcc runs in
    overruns its deadline, the stages after it never run, no tick completes and the
    watchdog stops the run within watchdog_periods, its reason naming the dcc."""
    ex = Executive(_cfg(FaultSpec("slow", "task.dcc", 0.5, None, {"delay_s": 0.2}),
                        mode="realtime"))
    ex.start()
    s = ex.run(duration=5.0)
    assert s["fault"] and "'dcc'" in s["reason"], s["reason"]
    assert "not ticking" in s["reason"]
    assert s["ticks_done"] <= 5  # ticks 0..3 (t < 0.5 s) completed, none after
    assert s["timing"]["dcc"]["missed"] >= 1 and s["timing"]["dcc"]["exec_max_ms"] >= 200.0
    assert s["timing"]["clock"]["missed"] >= 1
    assert s["safe_state"]["prop_voltage"]["value"] == 0.0
    nothing_left(s, ex.prefix)


def test_realtime_miss_says_where_the_tick_went(nothing_left):
    """realtime: one dcc run slowed by 0.2 s (the fault is active for one tick) misses its
    tick; the clock's note names the task and gives the stages' durations, slowest first -
    the slowed dcc's stage lasting until the deadline - and, with the watchdog's patience
    above the two ticks the run spoils, the run then goes on."""
    ex = Executive(_cfg(FaultSpec("slow", "task.dcc", 0.5, 0.1, {"delay_s": 0.2}),
                        mode="realtime", watchdog_periods=8))
    ex.start()
    s = ex.run(duration=2.0)
    assert s["exit_code"] == 0, s["reason"]
    clock = s["timing"]["clock"]
    assert 1 <= clock["missed"] <= 3 and s["ticks_done"] >= 12
    note = clock["msg"]
    assert note.startswith("overrun: task 'dcc' not done by the deadline of tick 4; woke +"), \
        note
    stages = [p.rsplit(" ", 1) for p in note.split("; stages ")[1].split(", ")]
    assert stages[0][0] == "dcc" and 100.0 <= float(stages[0][1]) <= 130.0, note
    assert all(float(ms) < 50.0 for _, ms in stages[1:]), note
    nothing_left(s, ex.prefix)


def test_a_tick_the_stop_cuts_short_is_not_a_miss(nothing_left):
    """realtime: the stop lands while tick k's slowed dcc (90 ms of its 125) runs; the
    stages after it exit at the stop instead of running tick k, which is then left undone,
    not missed (the clock used to wait to its deadline and count it: the whole suite's
    test_realtime_10s_no_deadline_misses failed so once, "task 'motor' not done by the
    deadline of tick 79", the run's last)."""
    from firmware_sim import rt

    ex = Executive(_cfg(FaultSpec("slow", "task.dcc", 0.0, None, {"delay_s": 0.09}),
                        mode="realtime"))
    ex.start()
    try:
        while ex.bus.ticks_done < 4:
            time.sleep(0.01)
        h = ex.bus.header()
        k = (rt.now_ns() - h["t0_ns"]) // h["period_ns"] + 1  # the next tick
        rt.sleep_until(h["t0_ns"] + k * h["period_ns"] + 15_000_000)  # dcc runs it
        cut = ex.bus.tick
    finally:
        s = ex.stop("test")
    assert cut == k and s["ticks_done"] == k  # tick k was released and never completed
    clock = s["timing"]["clock"]
    assert clock["missed"] == 0, clock["msg"]
    assert s["timing"]["dcc"]["missed"] == 0
    nothing_left(s, ex.prefix)


def test_output_faults_off_stuck_delayed_on_the_bus(nothing_left):
    """From t = 1 s (tick 8) for 1 s: ``off`` - rpm_cmd not written (tick and value held
    from tick 7); ``stuck`` - written every tick with tick 8's value; ``delayed`` 0.25 s -
    each value appears 2 ticks after it was computed. After the window all is as clean."""
    ref, _, _ = _history(_cfg(), 24)
    off, s, prefix = _history(_cfg(FaultSpec("off", "task.dcc", 1.0, 1.0)), 24)
    assert [r["rpm_cmd"][0] for r in off[8:16]] == [7] * 8
    assert all(r["rpm_cmd"][2] == ref[7]["rpm_cmd"][2] for r in off[8:16])
    assert [r["rpm_cmd"][0] for r in off[16:]] == list(range(16, 24))
    assert s["timing"]["dcc"]["runs"] == 24 and s["timing"]["dcc"]["missed"] == 0
    nothing_left(s, prefix)

    stuck, _, _ = _history(_cfg(FaultSpec("stuck", "task.dcc", 1.0, 1.0)), 24)
    assert [r["rpm_cmd"][0] for r in stuck[8:16]] == list(range(8, 16))  # fresh stamps
    assert {r["rpm_cmd"][2] for r in stuck[8:16]} == {ref[8]["rpm_cmd"][2]}  # frozen value
    assert len({r["rpm_cmd"][2] for r in ref[8:16]}) > 1  # (the clean value moves)
    assert stuck[17]["rpm_cmd"][2] == ref[17]["rpm_cmd"][2]

    f = FaultSpec("delayed", "task.dcc", 1.0, 1.0, {"latency_s": 0.25})
    late, _, _ = _history(_cfg(f), 24)
    assert [r["rpm_cmd"][0] for r in late[8:10]] == [7, 7]  # nothing due yet
    for k in range(10, 17):  # tick k shows the value computed at tick k - 2
        assert late[k]["rpm_cmd"][0] == k and late[k]["rpm_cmd"][2] == ref[k - 2]["rpm_cmd"][2]
    # the fault ended at tick 16: its output queues behind the held ones (no overtaking);
    # at tick 17 the last held one is due and everything queued goes out, the newest winning
    assert late[17]["rpm_cmd"][2] == ref[17]["rpm_cmd"][2]
    assert late[18]["rpm_cmd"][2] == ref[18]["rpm_cmd"][2]
    again, _, _ = _history(_cfg(f), 24)
    assert again == late  # deterministic
