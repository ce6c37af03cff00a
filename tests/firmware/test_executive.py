"""The executive end to end: lockstep determinism and ordering, realtime deadlines, bus dump."""

import math
import subprocess
import sys

import numpy as np
import pytest

from firmware_sim.demo import RPM_PER_VOLT, demo_config
from firmware_sim.logger import read_log
from firmware_sim.supervisor import Executive

# the installed entry point (``python -m hil.cli`` would duplicate hil.cli.UsageError)
CLI = [sys.executable, "-c", "import sys; from hil.cli import main; sys.exit(main())"]

TICKS = 60


def _lockstep_log(path):
    ex = Executive(demo_config(mode="lockstep", log=str(path)))
    ex.start()
    s = ex.run(ticks=TICKS)
    return ex, s


def test_lockstep_same_inputs_identical_log_twice(tmp_path, nothing_left):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    ex1, s1 = _lockstep_log(a)
    ex2, s2 = _lockstep_log(b)
    for ex, s in ((ex1, s1), (ex2, s2)):
        assert s["exit_code"] == 0 and s["ticks_done"] == TICKS
        nothing_left(s, ex.prefix)
    assert ex1.prefix != ex2.prefix
    assert a.read_bytes() == b.read_bytes()  # byte-identical MCAP
    log = read_log(a)
    assert log.complete and len(log.ticks) == TICKS
    # the values are the demo's functions of the tick, in dataflow order within a tick
    for k, row in enumerate(log.ticks):
        assert row["water_u"]["value"] == pytest.approx(0.2 * math.sin(2 * math.pi * 0.1 *
                                                                        k * 0.125))
        rpm = np.array(row["rpm_cmd"]["value"])
        nav_x, nav_u = row["nav_x"]["value"], row["nav_u"]["value"]
        assert rpm == pytest.approx(-500 * nav_x - 250 * nav_u)  # dcc ran after navigation
        assert np.array(row["volt_cmd"]["value"]) == pytest.approx(rpm / RPM_PER_VOLT)
        assert row["prop_voltage"]["value"] == row["volt_cmd"]["value"]
        assert row["prop_voltage"]["tick"] == k and row["prop_voltage"]["seq"] == k + 1
        assert row["mission_mode"]["seq"] == k // 4 + 1  # 2 Hz task: every 4th tick


def own_misses(timing: dict) -> dict:
    """Roles whose missed deadlines or overruns are not the host's: every miss the clock
    counted must coincide with hypervisor steal (``missed_host``); a task misses only in a
    tick the clock missed too (it waits for the task until the deadline)."""
    clock = timing["clock"]
    if clock["missed"] and clock["missed"] == clock["missed_host"]:
        return {}
    return {r: t for r, t in timing.items() if t["missed"] or t["overruns"]}


@pytest.mark.parametrize("seconds", [5.0, pytest.param(20.0, marks=pytest.mark.slow)],
                         ids=["5s", "20s"])
def test_realtime_8hz_no_missed_deadlines(seconds, nothing_left, capsys):
    """Realtime 8 Hz: no missed deadline or overrun in any task that is not the host's (the
    issue's 20 s version is slow; the default runs 5 s with the same assertions)."""
    ex = Executive(demo_config(mode="realtime"))
    ex.start()
    s = ex.run(duration=seconds)
    nothing_left(s, ex.prefix)
    assert s["exit_code"] == 0, s["reason"]
    clock = s["timing"]["clock"]
    assert clock["runs"] >= int(seconds * 8) - 2  # 8 Hz for the whole run
    with capsys.disabled():
        print(f"\n{seconds:g} s realtime 8 Hz: clock lateness p50 {clock['late_p50_ms']:.3f} "
              f"ms, p99 {clock['late_p99_ms']:.3f} ms, max {clock['late_max_ms']:.3f} ms "
              f"({clock['msg']}); tick exec p99 {clock['exec_p99_ms']:.3f} ms; gc max "
              f"{max(t['gc_max_ms'] for t in s['timing'].values()):.3f} ms")
        if clock["missed"]:
            print(f"{clock['missed']} missed ticks, the host's: {clock['missed_host']} "
                  f"({clock['steal_in_missed_ms']:.1f} ms stolen in them)")
    assert own_misses(s["timing"]) == {}
    # generous bound on a shared 2-core machine; bench/bench_deadline.py measures properly
    assert clock["late_p99_ms"] < 5.0


def test_bus_dump_shows_live_fields(tmp_path):
    ex = Executive(demo_config(mode="lockstep"))
    ex.start()
    try:
        ex.step(5)
        r = subprocess.run([*CLI, "bus", "dump", "--once", "--bus",
                            ex.prefix], capture_output=True, text=True, timeout=30)
    finally:
        s = ex.stop("end of test")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "tick 4" in out and "mode lockstep" in out
    for name, unit, writer in (("prop_voltage", "V", "motor_output"),
                               ("water_u", "m/s", "sensors")):
        line = next(ln for ln in out.splitlines() if ln.startswith(name))
        assert unit in line.split() and writer in line.split()
    assert any(ln.startswith("clock") and "SCHED" in ln for ln in out.splitlines())
    assert s["exit_code"] == 0


def test_host_steal_is_read_and_reported(nothing_left):
    from firmware_sim import rt

    a = rt.host_steal_ns()
    assert a is None or a >= 0
    ex = Executive(demo_config(mode="lockstep"))
    ex.start()
    ex.step(3)
    s = ex.stop("end of test")
    nothing_left(s, ex.prefix)
    if a is None:  # not Linux: reported as unknown, never made up
        assert s["host_steal_ms"] is None
    else:
        assert s["host_steal_ms"] >= 0.0 and rt.host_steal_ns() >= a
