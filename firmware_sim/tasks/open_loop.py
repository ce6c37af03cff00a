"""The open-loop controller task (chapter IV.D.2: "the propeller RPMs were commanded through
the use of an input file"): in the slot of the DCC, it writes the scheduled propeller speed
``n_cmd`` (rev/s, one equivalent shaft) of each tick and nothing else; the motor task maps it
to shaft voltages as for the DCC. Heading and depth are the plant's (held).

Parameters: ``schedule_rps`` - one value per tick (the HIL side computes it from the
scenario's ``controller.excite``, :func:`hil.excite.firmware_params`); past its end the
last value is held. A non-finite entry is refused at construction.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from firmware_sim.bus import Sample
from firmware_sim.task import Task, Tick


class OpenLoopTask(Task):
    """n_cmd = schedule_rps[tick] (module docstring)."""

    consumes = ()
    produces = ("n_cmd",)

    def __init__(self, schedule_rps: Sequence[float]) -> None:
        sched = [float(x) for x in schedule_rps]
        if not sched:
            raise ValueError("schedule_rps: empty")
        bad = [i for i, x in enumerate(sched) if not math.isfinite(x)]
        if bad:
            raise ValueError(f"schedule_rps: non-finite entry at index {bad[0]}")
        self.schedule = sched

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        return {"n_cmd": self.schedule[min(tick.number, len(self.schedule) - 1)]}

    def on_stop(self) -> dict[str, Any]:
        return {"n_cmd": 0.0}
