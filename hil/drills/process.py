"""The process drills: a process of the stack dies or hangs mid-run (plant-link-loss,
task-crash, task-hang); the stack must reach the safe state (0 V) and stop cleanly, naming
the cause, with its log intact and every child reaped (:func:`hil.drills.core.stack_checks`).
"""

from __future__ import annotations

import math
import os
import signal

from hil.faults import plan

from .core import Check, Drill, DrillResult, hil_run, stack_checks


def plant_link_loss(seed: int = 1, at_s: float = 10.0, duration_s: float = 30.0,
                    out_dir=None, mode: str = "lockstep") -> DrillResult:
    """The plant process dies (SIGKILL) mid-run: the stack stops with the motors at 0 V."""

    fp = plan(cli=[f"off:target=plant_link,start_s={at_s:g}"])
    with hil_run(seed, duration_s, int(round(at_s * 8)),
                 lambda r: os.kill(r.plant.proc.pid, signal.SIGKILL), out_dir,
                 mode) as (summary, run, ns):
        checks, m = stack_checks(summary, run, ns, "plant killed")
    checks.insert(0, Check("fault took effect: run ended early (ticks)", m["ticks_before"],
                           m["ticks_before"] < duration_s * 8))
    return DrillResult("plant-link-loss", mode, checks, fp.as_list(), [],
                       f"exit_reason: {summary.get('exit_reason')}", m)


def task_crash(seed: int = 1, at_s: float = 10.0, duration_s: float = 30.0, task: str = "dcc",
               out_dir=None, mode: str = "lockstep") -> DrillResult:
    """An executive task process dies (SIGKILL: a crash from outside) mid-run: the
    supervisor notices, commands the safe state and stops the run."""

    fp = plan(cli=[f"task_crash:target=task.{task},start_s={at_s:g}"])

    def crash(r) -> None:
        pid = next(c.proc.pid for c in r.exe.children if c.role == task)
        os.kill(pid, signal.SIGKILL)

    with hil_run(seed, duration_s, int(round(at_s * 8)), crash, out_dir,
                 mode) as (summary, run, ns):
        checks, m = stack_checks(summary, run, ns, f"task {task} crashed")
    checks.insert(0, Check("fault took effect: run ended early (ticks)", m["ticks_before"],
                           m["ticks_before"] < duration_s * 8))
    checks.append(Check(f"exit reason names the task {task!r}", 0.0,
                        task in str(summary.get("exit_reason", ""))))
    return DrillResult("task-crash", mode, checks, fp.as_list(), [],
                       f"exit_reason: {summary.get('exit_reason')}", m)


def task_hang(seed: int = 1, at_s: float = 10.0, duration_s: float = 40.0, task: str = "dcc",
              out_dir=None, mode: str = "lockstep") -> DrillResult:
    """An executive task stops answering (SIGSTOP: hung, alive): the supervisor's lockstep
    timeout finds the stuck task, commands the safe state and stops the run."""

    fp = plan(cli=[f"task_hang:target=task.{task},start_s={at_s:g}"])
    box: dict[str, float] = {}

    def hang(r) -> None:
        box["timeout"] = float(r.exe.config.lockstep_timeout)
        pid = next(c.proc.pid for c in r.exe.children if c.role == task)
        os.kill(pid, signal.SIGSTOP)

    with hil_run(seed, duration_s, int(round(at_s * 8)), hang, out_dir, mode) as (summary, run, ns):
        limit = box.get("timeout", math.nan) + 1.0
        checks, m = stack_checks(summary, run, ns, f"task {task} hung", limit)
    checks.insert(0, Check("fault took effect: run ended early (ticks)", m["ticks_before"],
                           m["ticks_before"] < duration_s * 8))
    checks.append(Check(f"exit reason names the task {task!r}", 0.0,
                        task in str(summary.get("exit_reason", ""))))
    return DrillResult("task-hang", mode, checks, fp.as_list(), [],
                       f"exit_reason: {summary.get('exit_reason')}; limit = the executive's "
                       f"lockstep timeout + 1 s (sim time stands still meanwhile)", m)



ORDER = 30
"""Position of these drills in the registry (hil.drills)."""
DRILLS = {
    "plant-link-loss": Drill("plant process killed mid-run", plant_link_loss),
    "task-crash": Drill("the dcc task process dies mid-run", task_crash),
    "task-hang": Drill("the dcc task stops answering mid-run", task_hang),
}
