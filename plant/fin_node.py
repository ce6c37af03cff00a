"""Rudder and plane drives, plant side: FIN_CMD frames in, four surface angles out.

The node plays the servo drives of the 6-DOF vehicle's control surfaces (plant.sixdof:
[rudder_bow, rudder_stern, plane_bow, plane_stern], rad, positive yaws the bow to
starboard / pitches it up). It decodes ``FIN_CMD`` (drivers/motor.dbc 0x105) and keeps the
latest angles (``Enable = 0``: all surfaces at 0 rad); the plant model limits them to their
+/-0.4 rad travel. Like the thrusters it shares the motor CAN bus (:class:`MotorNode` hands
it the frames that are neither motor nor thruster commands) and sends no status frame.

Command watchdog: no FIN_CMD for more than ``watchdog_s`` of the plant's sim time (the
``clock``) puts every surface back to 0 rad - ASSUMPTION: the motor controllers' 1 s and a
neutral surface as the safe state (the dissertation names neither). Without a clock the
last command is kept.
"""

from __future__ import annotations

from collections.abc import Callable

import can
import numpy as np

from drivers.motor_can import FINS, MotorCodec, SequenceCheck
from plant.command_watchdog import COMMAND_WATCHDOG_S, CommandWatchdog


class FinNode:
    """The rudder and plane drives (module docstring)."""

    def __init__(self, codec: MotorCodec | None = None,
                 clock: Callable[[], float] | None = None,
                 watchdog_s: float = COMMAND_WATCHDOG_S) -> None:
        self.codec = codec or MotorCodec()
        self.watchdog = CommandWatchdog(1, clock, watchdog_s)
        self.angle_rad = np.zeros(len(FINS))
        self.cmd_seq = SequenceCheck()

    def apply(self, msg: can.Message) -> bool:
        """Apply one frame; True if it was a FIN_CMD."""
        cmd = self.codec.decode_fins(msg)
        if cmd is None:
            return False
        self.angle_rad[:] = cmd.angles_rad if cmd.enable else 0.0
        self.watchdog.arrived(0)
        self.cmd_seq.update(cmd.counter)
        return True

    def angles(self) -> np.ndarray:
        """Commanded angles (rad, FINS order); 0 once the last command is older than
        ``watchdog_s`` (with a clock)."""
        return np.zeros(len(FINS)) if self.watchdog.expired(0) else self.angle_rad.copy()

    def counters(self) -> dict[str, int]:
        """FIN_CMD frames received / lost / duplicated, watchdog cut-offs."""
        return {**self.cmd_seq.counters(), "watchdog_trips": self.watchdog.trips}
