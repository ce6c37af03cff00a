"""Lockstep with tasks sharing a process (``lockstep_processes`` "firmware", the default:
every task of both computers in one; "computer": a computer's tasks in one;
firmware_sim.computers): which tasks share, that the bus history is the one a process per
task gives, and that a fault inside a shared process is named and still ends in the safe
state."""

import dataclasses

import pytest

from firmware_sim.computers import ClockSpec, Computer, ConfigError, ExecutiveConfig, TaskSpec
from firmware_sim.demo import DEMO_FIELDS, DemoFault, NoOp, demo_config
from firmware_sim.logger import read_log
from firmware_sim.schema import Field
from firmware_sim.supervisor import Executive, ExecutiveFault, plan


def _units(cfg: ExecutiveConfig) -> dict[str, tuple[str, ...]]:
    return plan(cfg).units


def test_tasks_share_processes_in_lockstep_only(tmp_path):
    log = str(tmp_path / "x.mcap")
    mission = ("sensors", "navigation", "dcc", "mission", "safety")
    execution = ("voltage_map", "motor_output")
    assert _units(demo_config(mode="lockstep", log=log)) == {
        "firmware.all": (*mission, *execution),
        "logger": ("logger",)}  # an observer overlaps the next tick: alone
    by_computer = dataclasses.replace(demo_config(mode="lockstep", log=log),
                                      lockstep_processes="computer")
    assert _units(by_computer) == {"computer.mission": mission, "logger": ("logger",),
                                   "computer.execution": execution}
    assert plan(by_computer).computers_of(execution) == "execution"
    assert plan(by_computer).computers_of((*mission, *execution)) == "mission+execution"
    per_task = {n: (n,) for n in ("sensors", "navigation", "dcc", "mission", "safety",
                                  "voltage_map", "motor_output", "logger")}
    assert _units(demo_config(mode="realtime", log=log)) == per_task
    cfg = dataclasses.replace(demo_config(mode="lockstep", log=log), lockstep_processes="task")
    assert _units(cfg) == per_task


@pytest.mark.parametrize("kind", ["task_crash", "task_hang"])
def test_a_task_with_a_process_fault_keeps_its_own_process(kind):
    fault = {"kind": kind, "target": "task.dcc", "start_s": 1.0, "duration_s": None,
             "params": {}}
    cfg = demo_config(mode="lockstep").with_task_faults([fault])
    units = _units(cfg)
    assert units["dcc"] == ("dcc",)
    assert units["firmware.all"] == ("sensors", "navigation", "mission", "safety",
                                     "voltage_map", "motor_output")
    slow = {**fault, "kind": "slow", "params": {"delay_s": 0.2}}  # a fault of the run
    assert "dcc" in _units(demo_config(mode="lockstep").with_task_faults([slow]))[
        "firmware.all"]


def test_a_computer_of_one_task_is_that_task_s_process():
    cfg = ExecutiveConfig(fields=(Field("f_a", "f8", (), "", "a"),),
                          computers=(Computer("mission", (TaskSpec("a", NoOp),)),
                                     Computer("execution", ())),
                          clock=ClockSpec(priority=None), mode="lockstep")
    assert _units(cfg) == {"a": ("a",)}


def test_unknown_process_layout_is_refused_naming_it():
    cfg = dataclasses.replace(demo_config(mode="lockstep"), lockstep_processes="thread")
    with pytest.raises(ConfigError, match="lockstep_processes: must be one of .*'thread'"):
        plan(cfg)


def _log_run(tmp_path, processes: str, ticks: int = 40):
    path = tmp_path / f"{processes}.mcap"
    cfg = dataclasses.replace(demo_config(mode="lockstep", log=str(path)),
                              lockstep_processes=processes)
    ex = Executive(cfg)
    ex.start()
    s = ex.run(ticks=ticks)
    assert s["exit_code"] == 0, s["reason"]
    return s, path, ex.prefix


def test_shared_processes_log_the_bytes_a_process_per_task_logs(tmp_path, nothing_left):
    """Stages run in order inside a shared process; tasks of one stage share no field: the
    same values, the same log, byte for byte (the log leaves out the process layout)."""
    s_task, p_task, _ = _log_run(tmp_path, "task")
    s_comp, p_comp, _ = _log_run(tmp_path, "computer")
    s_fw, p_fw, prefix = _log_run(tmp_path, "firmware")
    assert sorted(s_task["children"]) == ["clock", "dcc", "logger", "mission", "motor_output",
                                          "navigation", "safety", "sensors", "spawner",
                                          "voltage_map"]
    assert sorted(s_comp["children"]) == ["clock", "computer.execution", "computer.mission",
                                          "logger", "spawner"]
    assert s_comp["children"]["computer.mission"]["tasks"] == [
        "sensors", "navigation", "dcc", "mission", "safety"]
    assert sorted(s_fw["children"]) == ["clock", "firmware.all", "logger", "spawner"]
    assert s_fw["children"]["firmware.all"]["computer"] == "mission+execution"
    assert p_task.read_bytes() == p_comp.read_bytes() == p_fw.read_bytes()
    log = read_log(p_comp)
    assert [row["prop_voltage"]["tick"] for row in log.ticks] == list(range(40))
    for name in ("sensors", "dcc", "mission", "motor_output"):  # every task ran every due tick
        div = 4 if name == "mission" else 1
        assert s_comp["timing"][name]["runs"] == 40 // div, name
        assert s_comp["timing"][name]["state"] == "stopped", name
    nothing_left(s_comp, prefix)


def _fault_cfg(at_tick: int) -> ExecutiveConfig:
    """The demo wiring with a task that raises at ``at_tick`` on the execution computer,
    beside the motor output (which must still command its safe state)."""
    cfg = demo_config(mode="lockstep")
    execution = cfg.computers[1]
    bad = TaskSpec("bad", DemoFault, {"at_tick": at_tick})
    comps = (cfg.computers[0], dataclasses.replace(execution, tasks=(*execution.tasks, bad)))
    return dataclasses.replace(cfg, computers=comps, fields=DEMO_FIELDS)


def test_a_raising_task_in_a_shared_process_is_named_and_its_mates_reach_safe_state(
        nothing_left):
    ex = Executive(_fault_cfg(at_tick=4))
    ex.start()
    assert ex.pid_of("bad") == ex.pid_of("motor_output")
    with pytest.raises(ExecutiveFault, match=r"firmware\.all \(pid \d+, mission\+execution: "
                       r"tasks sensors, .*, motor_output, bad\) exited with code 1: task "
                       r"'bad': RuntimeError: drill fault at tick 4"):
        ex.step(10)
    s = ex.summary
    assert s["ticks_done"] == 4
    assert s["timing"]["bad"]["state"] == "fault"
    # the motor output, in the same process, ran its on_stop: zero volts, by itself
    assert s["timing"]["motor_output"]["state"] == "stopped"
    assert s["safe_state"]["prop_voltage"] == {"value": 0.0, "by": "motor_output"}
    nothing_left(s, ex.prefix)


def test_a_hung_task_in_a_shared_process_is_the_one_named(nothing_left):
    cfg = demo_config(mode="lockstep")
    mission = cfg.computers[0]
    hang = TaskSpec("hang", DemoFault, {"at_tick": 2, "how": "hang"})
    cfg = dataclasses.replace(cfg, lockstep_timeout=0.5, computers=(
        dataclasses.replace(mission, tasks=(*mission.tasks, hang)), cfg.computers[1]))
    ex = Executive(cfg)
    ex.start()
    with pytest.raises(ExecutiveFault,
                       match="lockstep tick 2 not done within 0.5 s: task 'hang' not ticking"):
        ex.step(10)
    # the shared process was killed; the motors are zeroed by their own task all the same
    assert ex.summary["safe_state"]["prop_voltage"]["value"] == 0.0
    nothing_left(ex.summary, ex.prefix)


def test_what_the_caller_writes_between_ticks_is_logged_with_its_own_tick(tmp_path,
                                                                         nothing_left):
    """step() returns once the writers are done; the logger takes the tick's snapshot
    meanwhile (firmware_sim.chain, readers' tail). What the caller writes for the next tick
    (``step(writes=...)``) waits for that snapshot: every tick's log row holds the value
    written for that tick, never the next one's."""
    path = tmp_path / "w.mcap"
    base = demo_config(mode="lockstep", log=str(path))
    cfg = dataclasses.replace(base, fields=(*base.fields, Field("ext_in", "f8", (), "", "hil")))
    ex = Executive(cfg)
    ex.start()
    try:
        for k in range(60):
            assert ex.step(writes={"ext_in": float(k)}, owner="hil") == k
    finally:
        s = ex.stop("end of run")
    assert s["exit_code"] == 0 and s["ticks_done"] == 60, s["reason"]
    rows = read_log(path).ticks
    assert len(rows) == 60
    assert [(r["ext_in"]["tick"], r["ext_in"]["value"]) for r in rows] == \
        [(k, float(k)) for k in range(60)]


def test_what_the_caller_does_meanwhile_is_raised_once_the_tick_is_done(nothing_left):
    """step(meanwhile=...) runs the caller's work once, after releasing the first tick;
    what it raises comes out of step() only when that tick has completed, so the next
    step starts from a finished tick."""
    ex = Executive(demo_config(mode="lockstep"))
    ex.start()
    calls = []

    def fails() -> None:
        calls.append(ex.bus.tick)
        raise LookupError("the caller's own error")

    try:
        assert ex.step(meanwhile=lambda: calls.append(ex.bus.tick)) == 0
        with pytest.raises(LookupError, match="the caller's own error"):
            ex.step(3, meanwhile=fails)
        assert ex.bus.ticks_done == 1  # tick 1 completed; the error stopped the loop there
        assert ex.step() == 2
    finally:
        s = ex.stop("end of run")
    assert calls == [0, 1] and s["exit_code"] == 0 and s["ticks_done"] == 3, s["reason"]
    nothing_left(s, ex.prefix)
