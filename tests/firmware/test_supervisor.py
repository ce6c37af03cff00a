"""Supervisor: start-up refusals, faults (killed / raising task), signals, clean shutdown."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from firmware_sim import rt
from firmware_sim.computers import (
    ClockSpec,
    Computer,
    ConfigError,
    ExecutiveConfig,
    TaskSpec,
    plan,
)
from firmware_sim.demo import DEMO_FIELDS, DemoFault, NoOp, demo_config
from firmware_sim.schema import Field
from firmware_sim.supervisor import Executive, ExecutiveFault

# the installed entry point (``python -m hil.cli`` would duplicate hil.cli.UsageError)
CLI = [sys.executable, "-c", "import sys; from hil.cli import main; sys.exit(main())"]

PERIOD = 0.125


def _cfg(tasks, fields, period=PERIOD, **kw):
    return ExecutiveConfig(fields=tuple(fields), computers=(Computer("mission", tuple(tasks)),
                                                            Computer("execution", ())),
                           clock=ClockSpec(period=period, priority=None), **kw)


F = [Field("x", writer="a"), Field("y", writer="b")]


@pytest.mark.parametrize("tasks, fields, period, match", [
    ([TaskSpec("a", NoOp, produces=("x",)), TaskSpec("b", NoOp, consumes=("nope",))], F,
     PERIOD, r"task 'b' consumes unknown field 'nope'"),
    ([TaskSpec("a", NoOp, produces=("x", "zz"))], F, PERIOD,
     r"task 'a' produces unknown field 'zz'"),
    ([TaskSpec("a", NoOp, produces=("x",)), TaskSpec("b", NoOp, produces=("x",))], F, PERIOD,
     r"field 'x' has two writers: tasks 'a' and 'b'"),
    ([TaskSpec("a", NoOp, produces=("y",))], F, PERIOD,
     r"task 'a' writes field 'y', whose declared writer is 'b'"),
    ([TaskSpec("a", NoOp, produces=("x",), consumes=("y",))], F, PERIOD,
     r"task 'a' reads field 'y', which nobody writes"),
    ([TaskSpec("a", NoOp)], F, 0.0, r"clock period: must be > 0"),
    ([TaskSpec("a", NoOp)], F, -0.1, r"clock period: must be > 0"),
    ([TaskSpec("a", NoOp)], F, float("nan"), r"clock period: must be > 0"),
    ([TaskSpec("a", NoOp, frequency=3.0)], F, PERIOD,
     r"task 'a': frequency 3 Hz is not the tick rate 8 Hz divided by a whole number"),
    ([TaskSpec("a", NoOp, frequency=0.0)], F, PERIOD, r"task 'a': frequency must be > 0"),
    ([TaskSpec("a", NoOp), TaskSpec("a", NoOp)], F, PERIOD, r"task name 'a' used twice"),
    ([TaskSpec("clock", NoOp)], F, PERIOD, r"task name 'clock' is reserved"),
    ([TaskSpec("a", "firmware_sim.demo:Nope")], F, PERIOD,
     r"task class 'firmware_sim.demo:Nope': cannot import"),
    ([TaskSpec("a", "firmware_sim.demo:demo_config")], F, PERIOD, r"not a Task subclass"),
])
def test_bad_configuration_refused_at_start_up(tasks, fields, period, match, children):
    with pytest.raises(ConfigError, match=match):
        Executive(_cfg(tasks, fields, period))
    assert children() == []  # refused before anything was started


def test_demo_plan_stages_follow_dataflow():
    p = plan(demo_config(log="/dev/null"))
    assert p.stages == [["sensors", "mission"], ["navigation", "safety"], ["dcc"],
                        ["voltage_map"], ["motor_output"], ["logger"]]
    assert p.task("mission").divisor == 4  # 2 Hz on the 8 Hz tick
    assert p.task("logger").consumes == tuple(f.name for f in DEMO_FIELDS)


def _run_signalling(ex, victim, sig, at_s, duration=6.0):
    """Run ``ex`` for ``duration`` s, sending ``sig`` to the ``victim`` task's process
    ``at_s`` s in; returns (summary, monotonic ns at which the signal was sent)."""
    sent = {}

    def send():
        pid = ex.pid_of(victim)
        sent["ns"] = rt.now_ns()
        os.kill(pid, sig)

    timer = threading.Timer(at_s, send)
    timer.start()
    try:
        summary = ex.run(duration=duration)
    finally:
        timer.cancel()
    return summary, sent["ns"]


def _run_and_kill(victim, tmp_path, duration=6.0):
    sink = tmp_path / "motor.txt"
    ex = Executive(demo_config(sink=str(sink)))
    ex.start()
    summary, killed_ns = _run_signalling(ex, victim, signal.SIGKILL, 1.5, duration)
    return ex, summary, sink.read_text().splitlines(), killed_ns


@pytest.mark.parametrize("victim", ["navigation", "motor_output",
                                    pytest.param("clock", marks=pytest.mark.slow)])
def test_killed_process_noticed_within_two_ticks_motors_zeroed(victim, tmp_path,
                                                               nothing_left):
    ex, s, sink, t_kill = _run_and_kill(victim, tmp_path)
    assert s["fault"] and s["exit_code"] == 1
    assert victim in s["reason"] and "SIGKILL" in s["reason"]
    noticed = (s["noticed_ns"] - t_kill) * 1e-9
    assert 0 <= noticed < 2 * PERIOD, f"noticed after {noticed:.3f} s"
    assert s["safe_state"]["prop_voltage"]["value"] == 0.0
    if victim == "motor_output":  # it cannot zero itself: the supervisor did
        assert s["safe_state"]["prop_voltage"]["by"] == "supervisor"
    else:
        assert s["safe_state"]["prop_voltage"]["by"] == "motor_output"
        assert sink[-1] == "stop 0.0 0.0"  # the motor driver got the zero last
    assert s["stop_ns"] - t_kill < 2 * PERIOD * 1e9  # shutdown began within 2 ticks too
    nothing_left(s, ex.prefix)


def test_raising_task_is_a_fault_with_its_message(nothing_left):
    cfg = _cfg([TaskSpec("bad", DemoFault, {"at_tick": 4})], [], mode="lockstep")
    ex = Executive(cfg)
    ex.start()
    with pytest.raises(ExecutiveFault, match="bad .*exited with code 1: RuntimeError: drill"):
        ex.step(10)
    s = ex.summary
    assert s["exit_code"] == 1 and s["ticks_done"] == 4
    nothing_left(s, ex.prefix)


def test_hung_task_in_lockstep_times_out(nothing_left):
    cfg = _cfg([TaskSpec("hang", DemoFault, {"at_tick": 2, "how": "hang"})], [],
               mode="lockstep", lockstep_timeout=0.5)
    ex = Executive(cfg)
    ex.start()
    t0 = time.monotonic()
    with pytest.raises(ExecutiveFault,
                       match="lockstep tick 2 not done within 0.5 s: task 'hang' not ticking"):
        ex.step(10)
    assert time.monotonic() - t0 < 5  # the hung process was SIGTERM/SIGKILLed, not waited on
    nothing_left(ex.summary, ex.prefix)


def test_sigterm_stops_cleanly(nothing_left):
    ex = Executive(demo_config())
    ex.start()
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    s = ex.run(duration=20)
    assert s["reason"] == "SIGTERM" and s["exit_code"] == 0 and not s["fault"]
    assert s["safe_state"]["prop_voltage"] == {"value": 0.0, "by": "motor_output"}
    assert all(t["state"] == "stopped" for t in s["timing"].values())
    nothing_left(s, ex.prefix)


def test_cli_fault_drill_exits_nonzero(tmp_path, children):
    out = tmp_path / "s.json"
    r = subprocess.run([*CLI, "bus", "demo", "--duration", "8",
                        "--kill", "dcc@1", "--json", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1, r.stdout + r.stderr
    s = json.loads(out.read_text())
    assert "dcc" in s["reason"] and s["leftover_names"] == []
    assert s["safe_state"]["prop_voltage"]["by"] == "motor_output"
    assert children() == []


@pytest.mark.parametrize("victim, what", [
    ("navigation", "task 'navigation' not ticking"),
    pytest.param("clock", "clock not ticking", marks=pytest.mark.slow)])
def test_stopped_process_is_noticed_by_the_watchdog(victim, what, nothing_left):
    """SIGSTOP (alive but hung): not a death, so the tick watchdog must catch it."""
    ex = Executive(demo_config())
    ex.start()
    s, stopped_ns = _run_signalling(ex, victim, signal.SIGSTOP, 1.0)
    assert s["fault"] and what in s["reason"], s["reason"]
    noticed = (s["noticed_ns"] - stopped_ns) * 1e-9
    assert noticed < 3.5 * PERIOD, f"noticed after {noticed:.3f} s"
    assert s["safe_state"]["prop_voltage"]["value"] == 0.0
    nothing_left(s, ex.prefix)


def test_task_stopped_inside_the_bus_lock_is_killed_at_shutdown(nothing_left):
    """A task stopped (SIGSTOP) while it holds the bus lock - here staged: the lock taken
    in its name, then the task stopped - blocks every other process, and the bus cannot
    recover the lock of a live holder. The shutdown kills the holder (``lock_breaks``), the
    bus recovers the lock, and the motors still reach their safe state."""
    ex = Executive(demo_config())
    ex.start()
    victim = ex.pid_of("navigation")
    ex.bus._lock.acquire()  # the victim's critical section, as it would have it
    ex.bus._h["lock_holder"][0] = victim
    os.kill(victim, signal.SIGSTOP)
    s = ex.run(duration=4.0)
    assert s["fault"], s["reason"]
    assert s["lock_breaks"] == ["navigation"]
    assert s["lock_recoveries"] >= 1
    assert s["children"]["navigation"]["exit"] == -signal.SIGKILL
    assert s["safe_state"]["prop_voltage"]["value"] == 0.0
    nothing_left(s, ex.prefix)


def _descendants(root: int) -> set[int]:
    kids: dict[int, list[int]] = {}
    for e in os.listdir("/proc"):
        if e.isdigit():
            try:
                with open(f"/proc/{e}/stat") as f:
                    kids.setdefault(int(f.read().rsplit(")", 1)[1].split()[1]), []).append(int(e))
            except (FileNotFoundError, ProcessLookupError):
                pass
    out, todo = set(), [root]
    while todo:
        for k in kids.get(todo.pop(), []):
            out.add(k)
            todo.append(k)
    return out


def test_sigkilled_supervisor_leaves_no_orphans_and_names_are_cleaned_next_run():
    from firmware_sim.bus import clean_leftovers, leftovers, pid_alive

    p = subprocess.Popen([*CLI, "bus", "demo", "--duration", "30"], stdout=subprocess.PIPE,
                         text=True)
    line = p.stdout.readline()
    assert line.startswith("executive running: bus "), line
    prefix = line.split()[3]
    time.sleep(0.5)
    family = _descendants(p.pid)
    p.kill()
    p.wait()
    p.stdout.close()
    end = time.monotonic() + 5
    while any(pid_alive(q) for q in family) and time.monotonic() < end:
        time.sleep(0.05)
    assert len(family) == 9  # spawner + 7 tasks + clock
    assert not any(pid_alive(q) for q in family)  # parent-death signals took them all down
    assert leftovers(prefix)  # a SIGKILLed supervisor cannot unlink...
    clean_leftovers()  # ...so the next run's start-up removes the dead run's names
    assert leftovers(prefix) == []


def test_safe_hook_called_when_the_actuator_task_is_dead(nothing_left):
    calls = []

    def hook(bus, values):  # e.g. send zero volts on the CAN bus straight from "main"
        calls.append((values, bus.read_one("prop_voltage").value.tolist()))

    cfg = dataclasses.replace(demo_config(mode="lockstep"), safe_hook=hook)
    ex = Executive(cfg)
    ex.start()
    ex.step(5)
    os.kill(ex.pid_of("motor_output"), signal.SIGKILL)
    with pytest.raises(ExecutiveFault, match="motor_output"):
        ex.step(5)
    s = ex.summary
    assert calls == [({"prop_voltage": 0.0}, [0.0, 0.0])]  # bus already zeroed, then hook
    assert s["safe_state"]["prop_voltage"]["by"] == "supervisor"
    assert "hook" in s["safe_state"]["prop_voltage"]
    nothing_left(s, ex.prefix)


def test_watchdog_setting_checked_at_start_up():
    cfg = dataclasses.replace(demo_config(), watchdog_periods=1.0)
    with pytest.raises(ConfigError, match="watchdog_periods"):
        Executive(cfg)
