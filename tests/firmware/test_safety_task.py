"""SafetyTask on the real lockstep executive: a scripted sensor task loses the DVL at 3 s and
reads a leak at 6 s; the monitor degrades, then aborts (thrust_ok False), the events land in
the JSON-lines file, and the operator override (a bus field the harness writes) lifts it."""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from firmware_sim.computers import ClockSpec, Computer, ExecutiveConfig, TaskSpec
from firmware_sim.schema import Field
from firmware_sim.supervisor import Executive
from firmware_sim.task import Task, Tick
from firmware_sim.tasks.safety import OVERRIDE, SAFETY_FIELDS, read_events

SENSOR_FIELDS = (
    Field("dvl_vel_body", "f8", (3,), "m/s", "sensors"),
    Field("dvl_valid", "b1", (), "", "sensors"),
    Field("adv_vel_body", "f8", (3,), "m/s", "sensors"),
    Field("compass_heading_deg", "f8", (), "deg", "sensors"),
    Field("depth_m", "f8", (), "m", "sensors"),
    Field("battery_v", "f8", (), "V", "sensors"),
    Field("leak", "b1", (), "", "sensors"),
    Field("can_status_rx", "i8", (), "frame", "sensors"),
    Field("n_cmd", "f8", (), "rev/s", "sensors"),
)


class ScriptedSensors(Task):
    """Noisy sensor fields at their rates; DVL silent from 3 s, leak from 6 s."""

    produces = tuple(f.name for f in SENSOR_FIELDS)

    def __init__(self) -> None:
        self.rng = np.random.default_rng(0)

    def iterate(self, tick: Tick, inputs: Mapping[str, Any]) -> dict[str, Any]:
        t, k, r = tick.time, tick.number, self.rng
        out: dict[str, Any] = {"adv_vel_body": r.normal(0, 0.01, 3),
                               "compass_heading_deg": 90.0 + round(r.normal(0, 0.15), 1),
                               "depth_m": 10.0 + r.normal(0, 0.01), "can_status_rx": 2 * k,
                               "battery_v": 24.0, "leak": t >= 6.0, "n_cmd": 0.0}
        if k % 4 == 0 and t < 3.0:
            out.update(dvl_vel_body=r.normal(0, 0.01, 3), dvl_valid=True)
        return out


def test_safety_task_degrades_aborts_logs_and_takes_the_override(tmp_path, monkeypatch,
                                                                 nothing_left):
    here = str(Path(__file__).parent)  # the children import ScriptedSensors from here
    monkeypatch.syspath_prepend(here)
    monkeypatch.setenv("PYTHONPATH", ":".join([here, *filter(None, sys.path)]))
    events = tmp_path / "safety.jsonl"
    cfg = ExecutiveConfig(
        fields=SENSOR_FIELDS + SAFETY_FIELDS + (OVERRIDE,),
        computers=(Computer("mission", (
            TaskSpec("sensors", ScriptedSensors),
            TaskSpec("safety", "firmware_sim.tasks.safety:SafetyTask",
                     {"policy": {"startup_s": 1.0}, "events_path": str(events)}))),
                   Computer("execution", ())),
        clock=ClockSpec(period=0.125, priority=None), mode="lockstep")
    ex = Executive(cfg)
    ex.start()
    seen = []
    try:
        for k in range(80):
            # t = 8 s: the operator overrides the leak abort
            ex.step(writes={"safety_override": True} if k == 64 else None, owner="hil")
            s = ex.bus.read(["safety_mode", "safety_thrust_ok", "safety_use"])
            seen.append((k * 0.125, s["safety_mode"].value, s["safety_thrust_ok"].value,
                         [bool(x) for x in s["safety_use"].value]))
    finally:
        summary = ex.stop("end of test")
    nothing_left(summary, ex.prefix)
    by_t = {t: (m, ok, use) for t, m, ok, use in seen}
    assert by_t[2.0] == (0, True, [True] * 4)
    assert by_t[5.5] == (1, True, [False, True, True, True])  # DVL dropped: degraded
    assert by_t[6.5][:2] == (2, False)  # leak: abort, zero thrust
    assert by_t[9.0][:2] == (3, True)  # override: drive home
    ev = read_events(str(events))
    assert [(e["cause"], e["action"]) for e in ev] == [
        ("dvl", "degrade"), ("leak", "abort"), ("leak", "override"), ("leak", "drive_home")]
    assert math.isclose(ev[1]["t"], 6.0)
