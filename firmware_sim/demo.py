"""A demonstration configuration with trivial, deterministic tasks (no plant, no drivers).

It has the shape of the real Phoenix wiring so the executive can be exercised now:
mission computer (QNX PC-104): sensors -> navigation -> dcc -> mission, safety, logger;
execution computer (OS-9 GESPAC): clock, voltage_map (commanded rpm -> volts), motor_output
(volts -> "motor driver", here optionally a text file sink). The numbers mean nothing
physically; they are smooth functions of the tick so a log can be checked.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from firmware_sim.bus import Sample
from firmware_sim.computers import ClockSpec, Computer, ExecutiveConfig, TaskSpec
from firmware_sim.schema import Field
from firmware_sim.task import Task, Tick

RPM_PER_VOLT = 100.0  # demo voltage map gain, rpm/V

DEMO_FIELDS = (
    Field("water_u", "f8", (), "m/s", "sensors", "demo measured water velocity, body x"),
    Field("depth", "f8", (), "m", "sensors", "demo depth, positive down"),
    Field("nav_x", "f8", (), "m", "navigation", "demo surge position estimate, NED north"),
    Field("nav_u", "f8", (), "m/s", "navigation", "demo surge speed estimate, body x"),
    Field("rpm_cmd", "f8", (2,), "rpm", "dcc", "commanded propeller speed (port, stbd)"),
    Field("mission_mode", "i4", (), "", "mission", "0 idle, 1 station keeping"),
    Field("safety_ok", "b1", (), "", "safety", "False if a limit is exceeded"),
    Field("volt_cmd", "f8", (2,), "V", "voltage_map", "voltage from the rpm map"),
    Field("prop_voltage", "f8", (2,), "V", "motor_output", "voltage sent to the motors",
          safe=0.0),
)


class DemoSensors(Task):
    """Smooth deterministic 'measurements' of the tick time."""

    produces = ("water_u", "depth")

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        t = tick.time
        return {"water_u": 0.2 * math.sin(2 * math.pi * 0.1 * t), "depth": 2.0 + 0.1 * t % 1}


class DemoNavigation(Task):
    """Integrates the measured water velocity (a stand-in for the EKF)."""

    consumes = ("water_u", "rpm_cmd")
    produces = ("nav_x", "nav_u")

    def __init__(self) -> None:
        self.x = 0.0

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        u = inputs["water_u"].value
        self.x += u * tick.period
        return {"nav_x": self.x, "nav_u": u}


class DemoDcc(Task):
    """Proportional 'controller' on the position estimate (stand-in for the DCC)."""

    consumes = ("nav_x", "nav_u")
    produces = ("rpm_cmd",)

    def __init__(self, gain: float = 500.0) -> None:
        self.gain = gain

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        r = -self.gain * inputs["nav_x"].value - 0.5 * self.gain * inputs["nav_u"].value
        return {"rpm_cmd": [r, r]}


class DemoMission(Task):
    produces = ("mission_mode",)
    frequency = 2.0

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        return {"mission_mode": 1 if tick.time >= 1.0 else 0}


class DemoSafety(Task):
    consumes = ("depth",)
    produces = ("safety_ok",)

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        return {"safety_ok": bool(inputs["depth"].value < 10.0)}


class DemoVoltageMap(Task):
    """Commanded rpm -> motor voltage, linear (demo gain; no saturation: the demo stays
    far inside the supply)."""

    consumes = ("rpm_cmd",)
    produces = ("volt_cmd",)

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        rpm = inputs["rpm_cmd"].value
        return {"volt_cmd": [r / RPM_PER_VOLT for r in rpm]}


class DemoMotorOutput(Task):
    """Sends the voltage to the 'motor driver': a text file sink (one line per command:
    ``tick v_port v_stbd``; at shutdown ``stop 0.0 0.0``)."""

    consumes = ("volt_cmd",)
    produces = ("prop_voltage",)

    def __init__(self, sink: str | None = None) -> None:
        self.sink_path = sink
        self.sink = None

    def setup(self) -> None:
        if self.sink_path:
            self.sink = open(self.sink_path, "a", buffering=1)

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        s = inputs["volt_cmd"]
        v = [float(x) for x in s.value] if s.valid else [0.0, 0.0]
        if self.sink:
            self.sink.write(f"{tick.number} {v[0]!r} {v[1]!r}\n")
        return {"prop_voltage": v}

    def on_stop(self) -> None:
        if self.sink:
            self.sink.write("stop 0.0 0.0\n")

    def teardown(self) -> None:
        if self.sink:
            self.sink.close()


class NoOp(Task):
    """Does nothing (benchmarks); ``produces`` may be given in the TaskSpec."""


def demo_config(mode: str = "realtime", period: float = 0.125, log: str | None = None,
                sink: str | None = None, priority: int | None = 80,
                spin_us: float = 0.0, task_priority: int | None = 60) -> ExecutiveConfig:
    """The demo wiring. ``log``: MCAP path (adds the logger); ``sink``: motor sink file;
    ``priority``/``task_priority``: SCHED_FIFO priorities of the clock / tasks (None:
    SCHED_OTHER)."""
    mission = [
        TaskSpec("sensors", DemoSensors),
        TaskSpec("navigation", DemoNavigation),
        TaskSpec("dcc", DemoDcc),
        TaskSpec("mission", DemoMission),
        TaskSpec("safety", DemoSafety),
    ]
    if log:
        mission.append(TaskSpec("logger", "firmware_sim.logger:McapLogger", {"path": log}))
    execution = [
        TaskSpec("voltage_map", DemoVoltageMap),
        TaskSpec("motor_output", DemoMotorOutput, {"sink": sink}),
    ]
    return ExecutiveConfig(
        fields=DEMO_FIELDS,
        computers=(Computer("mission", tuple(mission)), Computer("execution", tuple(execution))),
        clock=ClockSpec(period=period, computer="execution", priority=priority,
                        spin_us=spin_us),
        mode=mode, task_priority=task_priority,
    )


def noop_config(n_tasks: int = 4, mode: str = "lockstep", chain: bool = False,
                period: float = 0.125) -> ExecutiveConfig:
    """``n_tasks`` no-op tasks, each owning one scalar field; ``chain`` makes task i read
    task i-1's field (n sequential stages), else they are independent (one stage)."""
    fields = tuple(Field(f"f{i}", "f8", (), "", f"t{i}") for i in range(n_tasks))
    tasks = tuple(TaskSpec(f"t{i}", NoOp, consumes=(f"f{i - 1}",) if chain and i else (),
                           produces=(f"f{i}",)) for i in range(n_tasks))
    return ExecutiveConfig(fields=fields, computers=(Computer("mission", tasks),
                                                     Computer("execution", ())),
                           clock=ClockSpec(period=period, priority=None), mode=mode)


class DemoFault(Task):
    """Fault drill: at tick ``at_tick`` raise (``how="raise"``) or hang (``"hang"``)."""

    def __init__(self, at_tick: int = 3, how: str = "raise") -> None:
        if how not in ("raise", "hang"):
            raise ValueError(f"how: 'raise' or 'hang', got {how!r}")
        self.at_tick, self.how = at_tick, how

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> None:
        if tick.number >= self.at_tick:
            if self.how == "raise":
                raise RuntimeError(f"drill fault at tick {tick.number}")
            import time

            time.sleep(3600)
