"""The tunnel-thruster output task (OS-9 execution side): ``thruster_cmd_v`` -> THRUSTER_CMD.

Each tick the task sends one ``THRUSTER_CMD`` frame (drivers/motor.dbc 0x103: bow and
stern lateral volts, Enable, Counter) on a python-can bus built from ``can`` (the motor
link's bus: default the CAN-over-Zenoh interface, socketcan on hardware). The counter is
the tick number mod 256 - the value the motor task's ``MOTOR_CMD`` pair carries in the same
tick - so the plant's lockstep barrier, which waits for the motor pair's counter of tick
k-1, waits for this frame too and the runner needs no second sequence number.

An abort of the safety monitor (``safety_thrust_ok`` False), or a command that is not there
(invalid, NaN), sends 0 V. On stop the task sends 0 V on the wire (and the framework writes
the safe value 0 of ``thruster_voltage``).

Bus: ``thruster_voltage`` [bow, stern] V sent (safe 0), ``thruster_cmd_seq`` (counter sent
this tick), ``thruster_can_sent`` (frames, cumulative).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

from firmware_sim.bus import Sample
from firmware_sim.task import Task, Tick


def open_can_bus(cfg: Mapping[str, Any], peer_timeout_s: float):
    """A python-can bus from ``cfg``; on a bus with ``wait_for_peers`` (Zenoh) wait up to
    ``peer_timeout_s`` for a subscriber (a frame nobody hears yet is dropped), dialling
    afresh each second rather than waiting out the retry period of an early dial."""
    import can

    deadline = time.monotonic() + peer_timeout_s
    while True:
        try:
            bus = can.Bus(**cfg)
        except can.CanInitializationError:
            if time.monotonic() >= deadline:
                raise
            time.sleep(0.2)
            continue
        wait = getattr(bus, "wait_for_peers", None)
        if wait is None or wait(min(1.0, max(0.0, deadline - time.monotonic()))):
            return bus
        bus.shutdown()
        if time.monotonic() >= deadline:
            raise TimeoutError(f"no node subscribed to the CAN channel within "
                               f"{peer_timeout_s} s ({dict(cfg)})")


class ThrusterOutputTask(Task):
    """thruster volts -> CAN (module docstring)."""

    consumes = ("thruster_cmd_v", "safety_thrust_ok")
    produces = ("thruster_voltage", "thruster_cmd_seq", "thruster_can_sent")

    def __init__(self, can: Mapping[str, Any] | None = None, peer_timeout_s: float = 60.0,
                 limit_v: float = 24.0) -> None:
        if not (math.isfinite(limit_v) and 0 < limit_v <= 30.0):
            raise ValueError(f"limit_v: must be in (0, 30] V (the frame's range), got "
                             f"{limit_v!r}")
        self.can_cfg = dict(can or {"interface": "zenoh"})
        self.peer_timeout_s = float(peer_timeout_s)
        self.limit_v = float(limit_v)
        self.bus_can = None
        self.codec = None
        self.frames_sent = 0
        self.counter = 0

    def setup(self) -> None:
        from drivers.motor_can import MotorCodec

        self.codec = MotorCodec()
        self.bus_can = open_can_bus(self.can_cfg, self.peer_timeout_s)

    def _send(self, volts: list[float], counter: int) -> None:
        self.bus_can.send(self.codec.encode_thruster(volts, counter))
        self.frames_sent += 1
        while self.bus_can.recv(0.0) is not None:  # the shared bus's other frames: not ours
            pass

    def volts(self, cmd: Sample, ok: Sample | None) -> list[float]:
        """The [bow, stern] volts to send: 0 V on an abort or without a finite command;
        a command beyond ``limit_v`` is an error of the autopilot (ValueError), not clipped."""
        if ok is not None and ok.valid and not ok.value:
            return [0.0, 0.0]
        if not cmd.valid:
            return [0.0, 0.0]
        v = [float(x) for x in cmd.value]
        if not all(math.isfinite(x) for x in v):
            return [0.0, 0.0]
        if any(abs(x) > self.limit_v + 1e-9 for x in v):
            raise ValueError(f"thruster_cmd_v {v} V beyond the +/-{self.limit_v:g} V limit")
        return v

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        v = self.volts(inputs["thruster_cmd_v"], inputs.get("safety_thrust_ok"))
        self.counter = tick.number % 256
        self._send(v, self.counter)
        return {"thruster_voltage": v, "thruster_cmd_seq": self.counter,
                "thruster_can_sent": self.frames_sent}

    def on_stop(self) -> dict[str, Any]:
        if self.codec is not None and self.bus_can is not None:
            self._send([0.0, 0.0], (self.counter + 1) % 256)
        return {"thruster_voltage": [0.0, 0.0]}

    def teardown(self) -> None:
        if self.bus_can is not None:
            self.bus_can.shutdown()
            self.bus_can = None
