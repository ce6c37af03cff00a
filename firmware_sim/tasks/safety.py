"""The safety-monitor task: :class:`firmware_sim.safety.SafetyMonitor` on the executive.

Every tick it reads the watched sensor fields, the motor status counter, the leak and
battery fields and the operator override, and writes the verdict (:data:`SAFETY_FIELDS`):

* ``safety_mode`` (0 nominal, 1 degraded, 2 abort, 3 drive home);
* ``safety_thrust_ok`` - False during an abort: the motor task must command 0 V
  (safe value False, so a dead monitor stops the motors too);
* ``safety_surface`` - abort: surface (the vertical thrusters' business);
* ``safety_use`` [dvl, adv, compass, depth] - the estimator may fuse the channel (False:
  degrade, e.g. the DCC dead-reckons on its EKF without the DVL);
* ``safety_causes`` - bit mask of :data:`firmware_sim.safety.CAUSE_BIT`;
* ``safety_events`` - number of events so far.

Every event (time, cause, action, detail) is appended as one JSON line to ``events_path``
(flushed at once, so the list survives a crash of anything else) and kept in
:attr:`SafetyTask.monitor`; the HIL runner reads the file into the summary's
``safety_events``. The operator override is the bus field ``safety_override`` (written by
the HIL runner - the operator - like ``link_expect``, and read directly from the bus since
no task writes it; absent from the schema or never written = off).

Parameters: ``policy`` (keyword overrides of :class:`~firmware_sim.safety.SafetyPolicy`
scalars), ``events_path`` (None: events kept in memory only).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from firmware_sim.bus import Sample
from firmware_sim.safety import SafetyMonitor, SafetyPolicy
from firmware_sim.schema import Field
from firmware_sim.task import Task, Tick

USE_CHANNELS = ("dvl", "adv", "compass", "depth")
OVERRIDE_FIELD = "safety_override"

SAFETY_FIELDS: tuple[Field, ...] = (
    Field("safety_mode", "i4", (), "", "safety",
          "0 nominal, 1 degraded, 2 abort (zero thrust, surface), 3 drive home (override)"),
    Field("safety_thrust_ok", "b1", (), "", "safety",
          "False: the motor task commands 0 V (abort)", safe=0.0),
    Field("safety_surface", "b1", (), "", "safety", "abort: surface"),
    Field("safety_use", "b1", (len(USE_CHANNELS),), "", "safety",
          "estimator may fuse [dvl, adv, compass, depth] (False: degraded channel)"),
    Field("safety_causes", "i8", (), "", "safety",
          "bit mask of active causes (firmware_sim.safety.CAUSES order)"),
    Field("safety_events", "i8", (), "event", "safety", "safety events so far (cumulative)"),
)
"""Bus fields the task writes (add them to the executive's field list)."""

OVERRIDE: Field = Field(OVERRIDE_FIELD, "b1", (), "", "hil",
                        "operator override of a leak/low-battery abort (drive home); "
                        "written by the HIL runner")
"""The operator's override field (writer: the HIL runner)."""


class SafetyTask(Task):
    """The safety monitor as a task (module docstring)."""

    consumes = SafetyPolicy().fields()
    produces = tuple(f.name for f in SAFETY_FIELDS)

    def __init__(self, policy: Mapping[str, Any] | None = None,
                 events_path: str | None = None) -> None:
        self.monitor = SafetyMonitor(SafetyPolicy(**dict(policy or {})))
        self.events_path = events_path
        self._file = None
        self._written = 0
        self._has_override = False

    def setup(self) -> None:
        self._has_override = self.bus is not None and OVERRIDE_FIELD in self.bus.schema.names
        if self.events_path:
            self._file = open(self.events_path, "a", buffering=1)

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        ov = self.bus.read_one(OVERRIDE_FIELD) if self._has_override else None
        if ov is not None and ov.valid:
            self.monitor.set_override(tick.time, bool(ov.value))
        out = self.monitor.update(tick.time, inputs, tick.number)
        self._flush()
        return {
            "safety_mode": out.mode,
            "safety_thrust_ok": out.thrust_ok,
            "safety_surface": out.surface,
            "safety_use": [bool(out.use.get(c, True)) for c in USE_CHANNELS],
            "safety_causes": out.causes,
            "safety_events": len(self.monitor.events),
        }

    def _flush(self) -> None:
        new = self.monitor.events[self._written:]
        if self._file is not None:
            for e in new:
                self._file.write(json.dumps(e.as_dict()) + "\n")
        self._written += len(new)

    def teardown(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def read_events(path: str) -> list[dict[str, Any]]:
    """The events a SafetyTask wrote to ``path`` (for the run summary)."""
    try:
        with open(path) as f:
            return [json.loads(line) for line in f if line.strip()]
    except FileNotFoundError:
        return []
