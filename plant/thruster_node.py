"""Tunnel-thruster controller node, plant side: THRUSTER_CMD frames in, [bow, stern] volts out.

The node plays the drives of the two lateral tunnel thrusters (bow x = +0.585 m, stern
x = -0.585 m; plant.yaw) and, for the 6-DOF vehicle (plant.sixdof), of the two vertical
ones (x = +/-0.432 m). It decodes ``THRUSTER_CMD`` (drivers/motor.dbc 0x103) and
``VTHRUSTER_CMD`` (0x104) and keeps the latest voltages of each pair (``Enable = 0`` is 0 V)
for :func:`plant.yaw.thruster_step` / :func:`plant.sixdof.step`. It sends no status frame
(the Phoenix's tunnel thrusters report nothing).

It shares the motor CAN bus: :class:`plant.motor_node.MotorNode` hands it every frame that
is not a motor command (one reader drains the bus). The execution side sends THRUSTER_CMD
in the same transmission as the period's MOTOR_CMD pair, with its counter; the plant's
lockstep barrier counts the command frames received (:meth:`MotorNode.has_received`), so
this node keeps no window of its own - its counter is for the gap/duplicate statistics.

Command watchdog: like the motor controllers, the thruster drive cuts both thrusters to
0 V when no THRUSTER_CMD arrived for more than ``watchdog_s`` of the plant's sim time
(``clock``; :class:`plant.command_watchdog.CommandWatchdog`, one channel: one frame carries
both thrusters) - ASSUMPTION: the same 1 s as the motor controllers (the dissertation
names no thruster timeout). Without a clock the last command is kept.
"""

from __future__ import annotations

from collections.abc import Callable

import can
import numpy as np

from drivers.motor_can import THRUSTERS, MotorCodec, SequenceCheck
from plant.command_watchdog import COMMAND_WATCHDOG_S, CommandWatchdog


class ThrusterNode:
    """The lateral tunnel-thruster drives (module docstring)."""

    def __init__(self, codec: MotorCodec | None = None,
                 clock: Callable[[], float] | None = None,
                 watchdog_s: float = COMMAND_WATCHDOG_S) -> None:
        self.codec = codec or MotorCodec()
        self.watchdog = CommandWatchdog(2, clock, watchdog_s)  # 0 lateral, 1 vertical
        self.voltage_v = np.zeros(len(THRUSTERS))
        self.vertical_v = np.zeros(len(THRUSTERS))
        self.cmd_counter = -1
        self.cmd_seq = SequenceCheck()
        self.vertical_seq = SequenceCheck()

    def apply(self, msg: can.Message) -> bool:
        """Apply one frame; True if it was a thruster command (either pair)."""
        cmd = self.codec.decode_thruster(msg)
        if cmd is None:
            return False
        volts = cmd.voltages_v if cmd.enable else (0.0, 0.0)
        if cmd.pair == "vertical":
            self.vertical_v[:] = volts
            self.watchdog.arrived(1)
            self.vertical_seq.update(cmd.counter)
            return True
        self.voltage_v[:] = volts
        self.watchdog.arrived(0)
        self.cmd_counter = cmd.counter
        self.cmd_seq.update(cmd.counter)
        return True

    def voltages(self) -> np.ndarray:
        """Commanded lateral [bow, stern] volts (V, positive = thrust to starboard); 0 V once
        the last command is older than ``watchdog_s`` (with a clock)."""
        return np.zeros(len(THRUSTERS)) if self.watchdog.expired(0) else self.voltage_v.copy()

    def vertical_voltages(self) -> np.ndarray:
        """Commanded vertical [bow, stern] volts (V, positive = thrust down), gated alike."""
        return np.zeros(len(THRUSTERS)) if self.watchdog.expired(1) else self.vertical_v.copy()

    def counters(self) -> dict[str, object]:
        """Lateral thruster commands received / lost (counter gaps) / duplicated, watchdog
        cut-offs (both pairs); ``vertical``: the vertical pair's, once commanded."""
        out: dict[str, object] = {**self.cmd_seq.counters(),
                                  "watchdog_trips": self.watchdog.trips}
        if self.vertical_seq.received:
            out["vertical"] = self.vertical_seq.counters()
        return out
