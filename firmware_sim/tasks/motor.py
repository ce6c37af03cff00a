"""The motor-output task (OS-9 execution side): commanded propeller speed -> per-shaft motor
voltage (cubic :class:`firmware_sim.control.voltage_map.VoltageMap`) -> CAN frames.

The maps are fitted in ``__init__`` from (voltage, shaft speed) pairs handed in through the
configuration (``maps = {"port": {"voltages": [...], "speeds": [...]}, "stbd": ...}``; the
firmware never imports the plant - the HIL side measures the pairs), as the dissertation
fitted them with polyfit from bench data (IV.E). Each tick the task sends one
``MOTOR_CMD_PORT``/``MOTOR_CMD_STBD`` pair (drivers/motor.dbc, :class:`MotorCommander`,
one shared 8-bit counter, +1 per tick) on a python-can bus built from ``can`` (default the
CAN-over-Zenoh interface ``zenoh``; ``{"interface": "socketcan", "channel": "can0"}`` drives
real hardware; on the Zenoh bus ``setup`` waits up to ``peer_timeout_s`` until the motor
controllers subscribe, since a frame nobody hears yet is dropped). It then reads the motor
controllers' status frames: in ``lockstep`` it waits (``status_timeout_s``) until both
shafts report having applied the previous tick's command (the plant step that used it is
complete by then), so the status fields are the same in every run; in ``realtime`` it
takes what has arrived.

An abort of the safety monitor (``safety_thrust_ok`` False) commands 0 V on both shafts.

Bus: ``prop_voltage`` V [port, stbd] (safe value 0: on stop the task commands 0 V on the
wire too), ``volt_saturated`` [2] (the 24 V limit clipped), ``motor_cmd_seq`` (counter of the
frames sent this tick), ``shaft_speed_rps`` / ``shaft_current_a`` [2] from the status
frames, ``can_sent`` (frames), ``can_status_rx`` (status frames), ``can_status_lost``
(counter gaps).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from firmware_sim.bus import Sample
from firmware_sim.task import Task, Tick

SHAFTS = ("port", "stbd")
MODES = ("realtime", "lockstep")


class MotorOutputTask(Task):
    """rpm -> volts -> CAN (module docstring)."""

    consumes = ("n_cmd", "safety_thrust_ok")
    produces = ("prop_voltage", "volt_saturated", "motor_cmd_seq", "shaft_speed_rps",
                "shaft_current_a", "can_sent", "can_status_rx", "can_status_lost")

    def __init__(self, maps: Mapping[str, Mapping[str, Any]], can: Mapping[str, Any] | None = None,
                 mode: str = "realtime", degree: int = 3, v_limit: float = 24.0,
                 status_timeout_s: float = 2.0, peer_timeout_s: float = 60.0) -> None:
        from firmware_sim.control.voltage_map import VoltageMap

        if mode not in MODES:
            raise ValueError(f"mode: {mode!r} is not one of {MODES}")
        missing = [s for s in SHAFTS if s not in maps]
        if missing:
            raise ValueError(f"maps: no (voltage, speed) data for shaft(s) {missing}")
        self.maps = {s: VoltageMap.fit(maps[s]["voltages"], maps[s]["speeds"], degree, v_limit)
                     for s in SHAFTS}
        self.can_cfg = dict(can or {"interface": "zenoh"})
        self.mode = mode
        self.status_timeout_s = float(status_timeout_s)
        self.peer_timeout_s = float(peer_timeout_s)
        self.bus_can = None
        self.cmd = None
        self.sent_seq: int | None = None
        self.frames_sent = 0

    def setup(self) -> None:
        import can

        from drivers.motor_can import MotorCommander

        deadline = time.monotonic() + self.peer_timeout_s
        while True:
            try:
                self.bus_can = can.Bus(**self.can_cfg)
            except can.CanInitializationError:  # e.g. a client session with nobody there
                if time.monotonic() >= deadline:
                    raise
                time.sleep(0.2)
                continue
            wait = getattr(self.bus_can, "wait_for_peers", None)
            if wait is None or wait(min(1.0, max(0.0, deadline - time.monotonic()))):
                break
            # nobody yet (zenoh drops unheard frames): dial afresh rather than wait out the
            # growing retry period of a dial made before the plant listened
            self.bus_can.shutdown()
            self.bus_can = None
            if time.monotonic() >= deadline:
                raise TimeoutError(f"no motor controller subscribed to the CAN channel "
                                   f"within {self.peer_timeout_s} s ({self.can_cfg})")
        self.cmd = MotorCommander(self.bus_can)

    def _drain(self, wait_for: int | None) -> None:
        """Read status frames; with ``wait_for`` block until both shafts echo that counter."""
        deadline = time.monotonic() + self.status_timeout_s
        while True:
            msg = self.bus_can.recv(0.0)
            if msg is not None:
                self.cmd.on_message(msg)
                continue
            if wait_for is None or all(
                    s in self.cmd.last_status and self.cmd.last_status[s].cmd_counter == wait_for
                    for s in SHAFTS):
                return
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"motor status for command {wait_for} not received within "
                                   f"{self.status_timeout_s} s")
            msg = self.bus_can.recv(min(left, 0.05))
            if msg is not None:
                self.cmd.on_message(msg)

    def volts(self, n_rps: float) -> tuple[list[float], list[bool]]:
        v, sat = [], []
        for s in SHAFTS:
            vv, ss = self.maps[s].voltage(n_rps)
            v.append(float(vv))
            sat.append(bool(ss))
        return v, sat

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        self._drain(self.sent_seq if self.mode == "lockstep" else None)
        n = inputs["n_cmd"]
        ok = inputs.get("safety_thrust_ok")
        if ok is not None and ok.valid and not ok.value:  # the safety monitor's abort
            v, sat = [0.0, 0.0], [False, False]
        else:
            v, sat = self.volts(float(n.value) if n.valid and np.isfinite(n.value) else 0.0)
        self.sent_seq = self.cmd.send(v)
        self.frames_sent += len(SHAFTS)
        return {"prop_voltage": v, "volt_saturated": sat, "motor_cmd_seq": self.sent_seq,
                **self._status()}

    def _status(self) -> dict[str, Any]:
        st = self.cmd.last_status
        nan = float("nan")
        return {
            "shaft_speed_rps": [st[s].speed_rps if s in st else nan for s in SHAFTS],
            "shaft_current_a": [st[s].current_a if s in st else nan for s in SHAFTS],
            "can_sent": self.frames_sent,
            "can_status_rx": sum(c.received for c in self.cmd.status_seq.values()),
            "can_status_lost": sum(c.lost for c in self.cmd.status_seq.values()),
        }

    def on_stop(self) -> dict[str, Any]:
        if self.cmd is not None:
            self.sent_seq = self.cmd.send([0.0, 0.0])
        return {"prop_voltage": [0.0, 0.0]}

    def teardown(self) -> None:
        if self.bus_can is not None:
            self.bus_can.shutdown()
            self.bus_can = None
