"""Tunnel-thruster controller node, plant side: THRUSTER_CMD frames in, [bow, stern] volts out.

The node plays the drives of the two lateral tunnel thrusters (bow x = +0.585 m, stern
x = -0.585 m; plant.yaw). It decodes ``THRUSTER_CMD`` (drivers/motor.dbc 0x103) and keeps
the latest voltages (``Enable = 0`` is 0 V) for :func:`plant.yaw.thruster_step`. It sends no
status frame (the Phoenix's tunnel thrusters report nothing).

It shares the motor CAN bus: :class:`plant.motor_node.MotorNode` hands it every frame that
is not a motor command (one reader drains the bus), and its lockstep barrier asks
:meth:`has_applied` too, since the execution side stamps THRUSTER_CMD with the counter of
the tick's MOTOR_CMD pair. "Applied" means the newest thruster counter is the one asked
for or later (mod 256, within half the range), so a command already applied never blocks a
step, whatever the motor link's own counter does.
"""

from __future__ import annotations

import can
import numpy as np

from drivers.motor_can import THRUSTERS, MotorCodec, SequenceCheck


class ThrusterNode:
    """The lateral tunnel-thruster drives (module docstring)."""

    def __init__(self, codec: MotorCodec | None = None) -> None:
        self.codec = codec or MotorCodec()
        self.voltage_v = np.zeros(len(THRUSTERS))
        self.cmd_counter = -1
        self.cmd_seq = SequenceCheck()

    def apply(self, msg: can.Message) -> bool:
        """Apply one frame; True if it was a thruster command."""
        cmd = self.codec.decode_thruster(msg)
        if cmd is None:
            return False
        self.voltage_v[:] = cmd.voltages_v if cmd.enable else (0.0, 0.0)
        self.cmd_counter = cmd.counter
        self.cmd_seq.update(cmd.counter)
        return True

    def has_applied(self, counter: int) -> bool:
        """True once the newest command carries ``counter`` or a later one (mod 256)."""
        return self.cmd_counter >= 0 and (self.cmd_counter - int(counter)) % 256 < 128

    def voltages(self) -> np.ndarray:
        """Commanded [bow, stern] volts (V, positive = thrust to starboard)."""
        return self.voltage_v.copy()

    def counters(self) -> dict[str, int]:
        """Thruster commands received / lost (counter gaps) / duplicated."""
        return self.cmd_seq.counters()
