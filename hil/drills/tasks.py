"""Executive-task drills: a task of the firmware crashes, hangs or runs slow mid-run.

The faults are scheduled like every other (``--fault task_crash:target=task.dcc,start_s=10``
through ``RunConfig.faults``) and applied by the task process itself
(:mod:`firmware_sim.task_faults`): nothing is done to the processes from outside.

* task-crash - the task raises at ``at_s``; its process exits 1 through the crash path and
  the supervisor stops the run naming it; motors to 0 V within 0.5 s, log intact, every
  child reaped (:func:`hil.drills.core.stack_checks`).
* task-hang - the task blocks at ``at_s`` without answering the clock; the supervisor's
  lockstep timeout names it (limit: that timeout + 1 s of wall time; sim time stands
  still meanwhile), then the same checks.
* task-slow - every run of the task takes ``delay_s`` longer during a window. Lockstep (the
  design of :mod:`firmware_sim.task_faults`): a run longer than the task's period is an
  overrun - counted ``missed``, its hooks (and outputs) complete m ticks after its release
  on that release's inputs, the releases while it is busy skipped - so the task runs at
  8/m Hz with m = ceil(delay_s / period) and its outputs appear m ticks late; the other
  tasks (the safety monitor) keep 8 Hz; station is still held; afterwards the task is back
  at 8 Hz. Realtime: the clock's frame policy starves the later stages, no tick completes
  and the watchdog stops the run naming the task (the process-drill checks).
* controller-off - the DCC runs but publishes nothing for a window (injected ``off`` on
  task.dcc): its ``n_cmd`` goes stale, the motor task would keep flying the last command;
  the safety monitor's controller watchdog aborts within ``command_timeout_s`` (+ 1 tick)
  and 0 V is commanded from then on (latched).
* safety-overrun - the same slow fault on the safety monitor: its loop-overrun detector
  (tick numbers that jump) logs each missed tick and aborts - zero thrust - at the time the
  lockstep model fixes (lockstep only: in realtime the watchdog stops the run first).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from hil.faults import plan

from .core import (
    Check,
    Drill,
    DrillResult,
    completed,
    hil_run,
    log_seq,
    lt,
    new_samples,
    stack_checks,
    window_x,
)

RATE_HZ = 8.0
"""The executive's tick rate in the drills' scenario (station-keep), Hz."""
OUTPUT_OF = {"dcc": "n_cmd", "navigation": "nav_x", "motor": "prop_voltage",
             "safety": "safety_mode"}
"""task -> a bus field it writes every run (the drills count its new samples)."""


def _names_task(reason: str, task: str) -> bool:
    """Does an exit reason name executive task ``task``?"""
    return f"'{task}'" in reason or f"{task} (pid" in reason or f"@task.{task}" in reason


def _process_drill(name: str, kind: str, seed: int, at_s: float, duration_s: float,
                   task: str, out_dir, mode: str, what: str,
                   limit: Callable[[Any], float], note: str) -> DrillResult:
    """A run with ``kind`` on ``task.<task>`` from ``at_s`` that must end in the safe state.
    The reaction is timed from the end of the tick before the fault's (an upper bound: the
    fault strikes during the next tick); ``limit(run)``: the allowed reaction, s."""
    spec = f"{kind}:target=task.{task},start_s={at_s:g}"
    fp = plan(cli=[spec])
    box: dict[str, float] = {}
    with hil_run(seed, duration_s, int(round(at_s * RATE_HZ)) - 1,
                 lambda r: box.setdefault("limit", limit(r)), out_dir, mode,
                 faults=[spec]) as (summary, run, ns):
        checks, m = stack_checks(summary, run, ns, what, box.get("limit", math.nan))
    reason = str(summary.get("exit_reason", ""))
    checks.insert(0, Check("fault took effect: run ended early (ticks)", m["ticks_before"],
                           m["ticks_before"] < duration_s * RATE_HZ))
    checks.append(Check(f"exit reason names the task {task!r}", 0.0, _names_task(reason, task)))
    return DrillResult(name, mode, checks, fp.as_list(), summary.get("safety_events", []),
                       f"exit_reason: {reason}{note}", m)


def task_crash(seed: int = 1, at_s: float = 10.0, duration_s: float = 30.0, task: str = "dcc",
               out_dir=None, mode: str = "lockstep") -> DrillResult:
    """The task raises at ``at_s`` (injected task_crash): the supervisor notices its exit,
    commands the safe state and stops the run naming it."""
    return _process_drill("task-crash", "task_crash", seed, at_s, duration_s, task, out_dir,
                          mode, f"task {task} crashed", lambda r: 0.5, "")


def task_hang(seed: int = 1, at_s: float = 10.0, duration_s: float = 40.0, task: str = "dcc",
              out_dir=None, mode: str = "lockstep") -> DrillResult:
    """The task stops answering the clock at ``at_s`` (injected task_hang): the supervisor's
    watchdog (lockstep: its timeout) names it, commands the safe state, stops the run and
    terminates the hung process."""

    def limit(r) -> float:
        if mode == "lockstep":
            return float(r.stack.exe.config.lockstep_timeout) + 1.0
        return float(r.stack.exe.config.watchdog_periods) / RATE_HZ + 0.5

    return _process_drill("task-hang", "task_hang", seed, at_s, duration_s, task, out_dir,
                          mode, f"task {task} hung", limit,
                          "; limit = the executive's lockstep timeout + 1 s (sim time stands "
                          "still meanwhile)" if mode == "lockstep" else "")


def overrun_ticks(delay_s: float, period_s: float) -> int:
    """Ticks one run occupies under ``slow`` in lockstep: 1 if it fits its period (no
    overrun), else ceil(delay_s / period_s) (firmware_sim.task_faults)."""
    if delay_s <= period_s + 1e-12:
        return 1
    return math.ceil(delay_s / period_s - 1e-9)


def expected_overruns(start_s: float, window_s: float, delay_s: float,
                      period_s: float) -> int:
    """Runs released in [start_s, start_s + window_s) that overrun (lockstep design)."""
    m = overrun_ticks(delay_s, period_s)
    if m == 1:
        return 0
    k0 = math.ceil(start_s / period_s - 1e-9)
    k1 = math.ceil((start_s + window_s) / period_s - 1e-9)
    return math.ceil((k1 - k0) / m)


def task_slow(seed: int = 1, start_s: float = 10.0, window_s: float = 10.0,
              delay_s: float = 0.2, run_s: float = 30.0, task: str = "dcc", out_dir=None,
              mode: str = "lockstep") -> DrillResult:
    """Every run of ``task`` takes ``delay_s`` longer for ``window_s`` from ``start_s``
    (injected slow). Lockstep: the task overruns and runs at 8/m Hz, outputs m ticks late,
    the rest of the executive at 8 Hz, station held, back to 8 Hz afterwards. Realtime: the
    watchdog stops the run naming the task (module docstring)."""
    spec = (f"slow:target=task.{task},start_s={start_s:g},duration_s={window_s:g},"
            f"delay_s={delay_s:g}")
    if mode == "realtime":
        return _process_drill_slow_realtime(seed, spec, start_s, run_s, task, out_dir)
    if task not in OUTPUT_OF:
        raise ValueError(f"task: the task-slow drill watches one of {', '.join(OUTPUT_OF)}, "
                         f"got {task!r}")
    fp = plan(cli=[spec])
    period = 1.0 / RATE_HZ
    m_ticks = overrun_ticks(delay_s, period)
    want = expected_overruns(start_s, window_s, delay_s, period)
    end_s = start_s + window_s
    with hil_run(seed, run_s, out_dir=out_dir, mode=mode, faults=[spec]) as (summary, run, _):
        t, seq, _ = log_seq(run, OUTPUT_OF[task])
        rate_in = new_samples(t, seq, start_s, end_s) / window_s
        after0 = end_s + m_ticks * period  # the last held output is out by then
        rate_after = new_samples(t, seq, after0, run_s) / (run_s - after0)
        x = window_x(run, start_s, end_s) - float(run.s.run.setpoint_m)
    timing = summary.get("task_timing", {})
    mine = timing.get(task, {})
    safety = timing.get("safety", {})
    ticks = int(summary.get("ticks", 0))
    m = {"missed": float(mine.get("missed") or 0), "expected_overruns": float(want),
         "rate_in_window_hz": rate_in, "rate_after_hz": rate_after,
         "overrun_ticks": float(m_ticks), "safety_runs": float(safety.get("runs") or 0),
         "max_abs_x_window_m": float(max(abs(x), default=math.nan)) if len(x) else math.nan,
         "exec_p99_ms": float(mine.get("exec_p99_ms") or math.nan)}
    checks = [
        Check(f"fault took effect: {task} runs overran their period = the {want} released "
              f"in the window (delay {delay_s:g} s > {period:g} s)", m["missed"],
              want > 0 and m["missed"] == want),
        Check(f"{task} output rate in the window = {RATE_HZ:g}/{m_ticks} Hz", rate_in,
              m_ticks > 1 and abs(rate_in - RATE_HZ / m_ticks) <= 0.2, "Hz"),
        Check(f"back to {RATE_HZ:g} Hz after the window", rate_after,
              abs(rate_after - RATE_HZ) <= 0.2, "Hz"),
        Check("the rest of the executive keeps every tick (safety monitor runs = ticks)",
              m["safety_runs"], m["safety_runs"] == ticks and not safety.get("missed")),
        lt("station held while slowed: max |X - setpoint| in the window",
           m["max_abs_x_window_m"], 1.0, "m"),
        completed(summary, run_s),
    ]
    return DrillResult("task-slow", mode, checks, fp.as_list(), summary.get("safety_events", []),
                       f"{task} at {RATE_HZ / m_ticks:g} Hz, outputs {m_ticks} ticks late "
                       f"during the window (lockstep overrun model, firmware_sim.task_faults)",
                       m)


def _process_drill_slow_realtime(seed: int, spec: str, start_s: float, run_s: float, task: str,
                                 out_dir) -> DrillResult:
    """task-slow in realtime: the overruns starve the later stages; the watchdog stops the
    run (within watchdog_periods + 0.5 s), naming the task, in the safe state."""
    fp = plan(cli=[spec])
    box: dict[str, float] = {}
    with hil_run(seed, run_s, int(round(start_s * RATE_HZ)) - 1,
                 lambda r: box.setdefault("limit", r.stack.exe.config.watchdog_periods / RATE_HZ
                                          + 0.5), out_dir, "realtime",
                 faults=[spec]) as (summary, run, ns):
        checks, m = stack_checks(summary, run, ns, f"task {task} slow",
                                 box.get("limit", math.nan))
    reason = str(summary.get("exit_reason", ""))
    checks.insert(0, Check("fault took effect: run ended early (ticks)", m["ticks_before"],
                           m["ticks_before"] < run_s * RATE_HZ))
    checks.append(Check(f"exit reason names the task {task!r}", 0.0, _names_task(reason, task)))
    return DrillResult("task-slow", "realtime", checks, fp.as_list(),
                       summary.get("safety_events", []), f"exit_reason: {reason}", m)


def expected_overrun_abort_s(start_s: float, delay_s: float, period_s: float,
                             overrun_abort: int, window_s: float) -> float:
    """When the safety monitor, itself slowed by ``delay_s`` from ``start_s``, aborts on its
    own loop overruns (lockstep design): each overrun run is followed by a jump of m - 1
    missed ticks seen at the next run, m ticks later; the abort comes with the jump that
    takes the count past ``overrun_abort`` within ``window_s``. NaN if it never does."""
    m = overrun_ticks(delay_s, period_s)
    if m == 1:
        return math.nan
    n = overrun_abort // (m - 1) + 1  # jumps needed to exceed overrun_abort
    if (n - 1) * m * period_s > window_s:
        return math.nan
    return math.ceil(start_s / period_s - 1e-9) * period_s + n * m * period_s


def safety_overrun(seed: int = 1, start_s: float = 4.0, window_s: float = 6.0,
                   delay_s: float = 0.2, run_s: float = 12.0, out_dir=None,
                   mode: str = "lockstep") -> DrillResult:
    """The safety monitor itself runs slow (injected ``slow`` on task.safety): its
    loop-overrun detector sees its own tick numbers jump, logs every missed tick and aborts
    (zero thrust) once more than ``overrun_abort`` ticks were missed within
    ``overrun_window_s`` - at a time fixed by the lockstep overrun model."""
    from firmware_sim.safety import SafetyPolicy

    from .core import first_event, log_series

    spec = (f"slow:target=task.safety,start_s={start_s:g},duration_s={window_s:g},"
            f"delay_s={delay_s:g}")
    fp = plan(cli=[spec])
    period = 1.0 / RATE_HZ
    pol = SafetyPolicy()
    m_ticks = overrun_ticks(delay_s, period)
    want_t = expected_overrun_abort_s(start_s, delay_s, period, pol.overrun_abort,
                                      pol.overrun_window_s)
    with hil_run(seed, run_s, out_dir=out_dir, mode=mode, faults=[spec]) as (summary, run, _):
        events = summary.get("safety_events", [])
        abort = first_event(events, "overrun", "abort", start_s)
        t_abort = float(abort["t"]) if abort else math.nan
        tv, volts = log_series(run, "prop_voltage")
    logged = [e for e in events if e["cause"] == "overrun" and e["action"] == "log"]
    late = tv >= t_abort + (m_ticks + 1) * period  # the held verdict is out, motor ran
    v_after = float(abs(volts[late]).max()) if late.any() else math.nan
    m = {"missed": float(summary.get("task_timing", {}).get("safety", {}).get("missed") or 0),
         "overrun_events": float(len(logged)), "t_abort_s": t_abort,
         "expected_t_abort_s": want_t, "max_volts_after_abort": v_after}
    checks = [
        Check("fault took effect: the safety task's runs overran (missed)", m["missed"],
              m["missed"] > 0),
        Check(f"overrun events logged: one per jump, > {pol.overrun_abort} (m = {m_ticks})",
              m["overrun_events"], m["overrun_events"] > pol.overrun_abort),
        Check(f"overrun abort at the model's time {want_t:g} s", t_abort,
              math.isfinite(want_t) and abs(t_abort - want_t) < 1e-6, "s"),
        Check("zero thrust after the abort (max |V|)", v_after, v_after == 0.0, "V"),
        completed(summary, run_s),
    ]
    return DrillResult("safety-overrun", mode, checks, fp.as_list(), events,
                       f"safety monitor at {RATE_HZ / m_ticks:g} Hz detects its own loop "
                       f"overruns", m)


def controller_off(seed: int = 1, start_s: float = 10.0, window_s: float = 10.0,
                   run_s: float = 30.0, out_dir=None, mode: str = "lockstep") -> DrillResult:
    """The DCC publishes nothing for ``window_s`` from ``start_s`` (injected ``off`` on
    task.dcc): controller-silent abort within ``command_timeout_s`` + 1 tick, 0 V after."""
    from firmware_sim.safety import SafetyPolicy

    from .core import first_event, log_series

    spec = f"off:target=task.dcc,start_s={start_s:g},duration_s={window_s:g}"
    fp = plan(cli=[spec])
    period = 1.0 / RATE_HZ
    limit = SafetyPolicy().command_timeout_s + period
    with hil_run(seed, run_s, out_dir=out_dir, mode=mode, faults=[spec]) as (summary, run, _):
        t, seq, _ = log_seq(run, "n_cmd")
        n_in = new_samples(t, seq, start_s + period, start_s + window_s)
        n_before = new_samples(t, seq, start_s - window_s, start_s)
        tv, volts = log_series(run, "prop_voltage")
    events = summary.get("safety_events", [])
    early = [e for e in events if e["t"] < start_s]
    ab = first_event(events, "controller", "abort", start_s)
    delay = ab["t"] - start_s if ab else math.nan
    after = tv >= (ab["t"] + period if ab else math.inf) - 1e-9
    v_after = float(abs(volts[after]).max()) if after.any() else math.nan
    m = {"abort_after_s": delay, "n_cmd_samples_in_window": float(n_in),
         "n_cmd_samples_before": float(n_before), "max_volts_after_abort": v_after}
    checks = [
        Check(f"fault took effect: no new n_cmd in the window (before: {n_before})",
              float(n_in), n_in == 0 and n_before >= window_s * RATE_HZ - 1),
        Check("no safety event before the fault", float(len(early)), not early),
        Check(f"controller-silent abort within {limit:g} s", delay,
              ab is not None and 0.0 < delay <= limit + 1e-9, "s"),
        Check("0 V commanded from the tick after the abort on (max |V|, latched)", v_after,
              v_after == 0.0, "V"),
        completed(summary, run_s),
    ]
    return DrillResult("controller-off", mode, checks, fp.as_list(), events,
                       "the DCC computes but publishes nothing: the motor task would fly its "
                       "last command; the safety monitor's controller watchdog stops it", m)


ORDER = 31
"""Position of these drills in the registry (hil.drills): after the process drills."""
DRILLS = {
    "task-crash": Drill("the dcc task raises mid-run (injected task_crash)", task_crash),
    "task-hang": Drill("the dcc task stops answering mid-run (injected task_hang)", task_hang),
    "task-slow": Drill("every dcc run 0.2 s longer for 10 s (injected slow): overruns",
                       task_slow),
    "controller-off": Drill("the dcc publishes nothing for 10 s (injected off): the "
                            "controller watchdog aborts", controller_off),
    "safety-overrun": Drill("the safety monitor itself slowed: its loop-overrun detector "
                            "aborts", safety_overrun, ("lockstep",)),
}
