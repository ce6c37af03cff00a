"""The process drill plant-link-loss: the plant process dies mid-run; the stack must reach
the safe state (0 V) and stop cleanly, naming the cause, with its log intact and every child
reaped (:func:`hil.drills.core.stack_checks`). The executive-task drills (task-crash,
task-hang, task-slow) are in :mod:`hil.drills.tasks`.
"""

from __future__ import annotations

import os
import signal

from hil.faults import plan

from .core import Check, Drill, DrillResult, hil_run, stack_checks


def plant_link_loss(seed: int = 1, at_s: float = 10.0, duration_s: float = 30.0,
                    out_dir=None, mode: str = "lockstep") -> DrillResult:
    """The plant process dies (SIGKILL) mid-run: the stack stops with the motors at 0 V."""

    fp = plan(cli=[f"off:target=plant_link,start_s={at_s:g}"])
    with hil_run(seed, duration_s, int(round(at_s * 8)),
                 lambda r: os.kill(r.stack.plant.proc.pid, signal.SIGKILL), out_dir,
                 mode) as (summary, run, ns):
        checks, m = stack_checks(summary, run, ns, "plant killed")
    checks.insert(0, Check("fault took effect: run ended early (ticks)", m["ticks_before"],
                           m["ticks_before"] < duration_s * 8))
    return DrillResult("plant-link-loss", mode, checks, fp.as_list(), [],
                       f"exit_reason: {summary.get('exit_reason')}", m)


ORDER = 30
"""Position of these drills in the registry (hil.drills)."""
DRILLS = {
    "plant-link-loss": Drill("plant process killed mid-run", plant_link_loss),
}
