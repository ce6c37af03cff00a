"""Motor controller node, plant side: CAN commands in, shaft speed and current out.

The node plays the two motor controllers of the Phoenix's main shafts.  It reads
``MOTOR_CMD_*`` frames (drivers/motor.dbc) from a python-can bus, keeps the latest
commanded voltage per shaft (a disabled command, ``Enable = 0``, is 0 V: the drive
coasts) and hands the pair [port, stbd] to the propulsion model (plant.vehicle.step's
``voltages`` input).  After each plant step it reports every shaft's speed and armature
current back as ``MOTOR_STATUS_*`` frames, echoing the counter of the last command
applied (``CmdCounter``) and numbering its own frames (``Counter``).

Armature current (A), the one quantity :mod:`plant.propulsion` does not model, follows the
same permanent-magnet DC motor: the back-EMF is n/K (V, K the no-load rev/s per volt), so
``I = (V_applied - n/K) / R_a`` with R_a = :data:`ARMATURE_RESISTANCE_OHM` - an ASSUMPTION
(no motor data in the dissertation; 1 ohm gives a 24 A stall current for the 24 V drive).

Command watchdog: a motor controller whose commands stop coming cuts its drive
(:class:`plant.command_watchdog.CommandWatchdog`, one channel per shaft). With a ``clock``
(the plant's sim time, s) a shaft without a command for more than ``watchdog_s`` (default
:data:`COMMAND_WATCHDOG_S`) gets 0 V until the next command (``watchdog_trips`` counts the
cut-offs). Without a clock (unit tests of the codec path) the last command is kept.

Command frames received (the plant's lockstep barrier): the node counts every command
frame that reaches it (:meth:`drivers.motor_can.MotorCodec.is_command_frame`: MOTOR_CMD_*
and THRUSTER_CMD, recognised by id - a frame whose data a bit flip corrupted counts as
well, and is applied as it came), ``command_frames``; :meth:`MotorNode.has_received` is
the barrier's test. Frames of one sender arrive in order, so once ``n`` frames are in,
every command the execution side sent up to its ``n``-th frame has been applied.

Tunnel thrusters (heading hold at hover): with a :class:`plant.thruster_node.ThrusterNode`
given, every frame that is not a motor command goes to it. Without one (the default), a
THRUSTER_CMD frame is counted as a command frame and otherwise ignored. Likewise a
:class:`plant.fin_node.FinNode` (``fins``, the 6-DOF vehicle) gets the frames the thrusters
did not take (FIN_CMD).

Sans transport: the node only needs a ``can.BusABC`` (the CAN-over-Zenoh bus of
:mod:`drivers.can_zenoh` on the desktop, socketcan with real hardware).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import can
import numpy as np

from drivers.motor_can import SHAFTS, MotorCodec, SequenceCheck
from plant.command_watchdog import COMMAND_WATCHDOG_S, CommandWatchdog
from plant.fin_node import FinNode
from plant.propulsion import ShaftFailure, ShaftParams, applied_voltage
from plant.thruster_node import ThrusterNode

ARMATURE_RESISTANCE_OHM = 1.0
"""Motor armature resistance (ohm) - ASSUMPTION, see the module docstring."""


def armature_current(voltage_v, speed_rps, shaft: ShaftParams,
                     resistance_ohm: float = ARMATURE_RESISTANCE_OHM) -> np.ndarray:
    """Armature current (A) of a shaft's motor: (V_applied - n/K) / R_a.

    ``voltage_v`` is the commanded voltage (V; the drive's limit is applied first),
    ``speed_rps`` the shaft speed (rev/s, positive ahead)."""
    if not resistance_ohm > 0:
        raise ValueError(f"resistance_ohm: must be > 0, got {resistance_ohm!r}")
    v = applied_voltage(voltage_v, shaft)
    back_emf = np.asarray(speed_rps, dtype=float) / shaft.gain_rps_per_volt
    return (v - back_emf) / resistance_ohm


def _fault_name(failure: ShaftFailure | str) -> str:
    value = failure.value if isinstance(failure, ShaftFailure) else str(failure)
    return value if value in ("none", "stopped", "freewheel") else "other"


class MotorNode:
    """The two motor controllers on one CAN bus (see the module docstring)."""

    def __init__(self, bus: can.BusABC, shafts: Sequence[ShaftParams],
                 codec: MotorCodec | None = None,
                 thrusters: ThrusterNode | None = None,
                 fins: FinNode | None = None,
                 clock: Callable[[], float] | None = None,
                 watchdog_s: float = COMMAND_WATCHDOG_S) -> None:
        if len(shafts) != len(SHAFTS):
            raise ValueError(f"shafts: need {len(SHAFTS)} ShaftParams [port, stbd]")
        self.clock = clock
        self.watchdog = CommandWatchdog(len(SHAFTS), clock, watchdog_s)
        self.bus = bus
        self.codec = codec or MotorCodec()
        self.shafts = tuple(shafts)
        self.voltage_v = np.zeros(len(SHAFTS))
        self.cmd_counter = {s: -1 for s in SHAFTS}
        self.cmd_seq = {s: SequenceCheck() for s in SHAFTS}
        self.status_counter = -1
        self.status_sent = 0
        self.frames_ignored = 0
        self.command_frames = 0
        self.thrusters = thrusters
        self.fins = fins

    def apply(self, msg: can.Message) -> bool:
        """Apply one received frame; True if it was a motor (or thruster) command."""
        if self.codec.is_command_frame(msg):
            self.command_frames += 1
        cmd = self.codec.decode_command(msg)
        if cmd is None:
            if self.thrusters is not None and self.thrusters.apply(msg):
                return True
            if self.fins is not None and self.fins.apply(msg):
                return True
            self.frames_ignored += 1
            return False
        i = SHAFTS.index(cmd.shaft)
        self.voltage_v[i] = cmd.voltage_v if cmd.enable else 0.0
        self.watchdog.arrived(i)
        self.cmd_counter[cmd.shaft] = cmd.counter
        self.cmd_seq[cmd.shaft].update(cmd.counter)
        return True

    def poll(self, timeout: float = 0.0) -> int:
        """Drain the frames waiting on the bus (waiting up to ``timeout`` s for the first);
        return the number of commands applied."""
        applied = 0
        msg = self.bus.recv(timeout)
        while msg is not None:
            applied += self.apply(msg)
            msg = self.bus.recv(0.0)
        return applied

    def has_received(self, frames: int) -> bool:
        """True once at least ``frames`` command frames (cumulative, any content) have been
        received and applied - the lockstep barrier (module docstring)."""
        return self.command_frames >= int(frames)

    def last_command_counter(self) -> int | None:
        """The command counter both shafts agree on, or None (none yet / shafts differ)."""
        c = {self.cmd_counter[s] for s in SHAFTS}
        return c.pop() if len(c) == 1 and -1 not in c else None

    def set_voltages(self, volts) -> None:
        """Command both shafts directly (V [port, stbd]; the plant's ``voltage`` message,
        no CAN): counts as a command for the watchdog."""
        self.voltage_v[:] = np.asarray(volts, dtype=float)
        for i in range(len(SHAFTS)):
            self.watchdog.arrived(i)

    def voltages(self) -> np.ndarray:
        """Voltages [port, stbd] (V) for the propulsion model: the latest commands, 0 V on a
        shaft whose command is older than ``watchdog_s`` (with a clock)."""
        return self.watchdog.gate(self.voltage_v)

    @property
    def watchdog_trips(self) -> int:
        """Watchdog cut-offs of the shafts so far."""
        return self.watchdog.trips

    def currents(self, shaft_speeds_rps,
                 shafts: Sequence[ShaftParams] | None = None) -> np.ndarray:
        """Armature currents [port, stbd] (A) at the given shaft speeds (``shafts``: the
        shaft parameters in force, e.g. a low battery's voltage limit; default the node's)."""
        n, v = np.asarray(shaft_speeds_rps, dtype=float), self.voltages()
        return np.array([float(armature_current(v[i], n[i], s))
                         for i, s in enumerate(shafts or self.shafts)])

    def report(self, shaft_speeds_rps, failures=("none", "none"),
               shafts: Sequence[ShaftParams] | None = None,
               amps: Sequence[float] | None = None) -> np.ndarray:
        """Send one status frame per shaft; return the currents reported (A): ``amps``
        if given (from :meth:`currents` of the same speeds), else computed here."""
        n = np.asarray(shaft_speeds_rps, dtype=float)
        amps = self.currents(n, shafts) if amps is None else np.asarray(amps, dtype=float)
        self.status_counter = (self.status_counter + 1) % 256
        self.status_sent += 1
        for i, shaft in enumerate(SHAFTS):
            self.bus.send(self.codec.encode_status(
                shaft, float(n[i]), float(amps[i]), max(self.cmd_counter[shaft], 0),
                self.status_counter, _fault_name(failures[i])))
        return amps

    def counters(self) -> dict[str, object]:
        """Commands received/lost/duplicated per shaft (by their counters), command frames
        received (all kinds, cumulative), status frames sent, frames ignored, watchdog
        cut-offs (and ``thruster_commands`` with thrusters, ``fin_commands`` with fins)."""
        out: dict[str, object] = {"commands": {s: self.cmd_seq[s].counters() for s in SHAFTS},
                                  "command_frames": self.command_frames,
                                  "status_sent": self.status_sent,
                                  "frames_ignored": self.frames_ignored,
                                  "watchdog_trips": self.watchdog_trips}
        if self.thrusters is not None:
            out["thruster_commands"] = self.thrusters.counters()
        if self.fins is not None:
            out["fin_commands"] = self.fins.counters()
        return out
