"""The command watchdog of the plant's actuator drives: a drive whose commands stop coming
cuts its output to 0 V.

One :class:`CommandWatchdog` serves ``n`` channels (e.g. the two shafts' motor controllers,
:mod:`plant.motor_node`, or the tunnel-thruster drive, :mod:`plant.thruster_node`). With a
``clock`` (the plant's sim time, s) it notes when each channel's last command arrived;
:meth:`CommandWatchdog.gate` puts 0 V on a channel without a command for more than
``watchdog_s`` until the next command (``trips`` counts the cut-offs of channels commanded
at least once). Without a clock (unit tests of the codec path) nothing is ever cut.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

COMMAND_WATCHDOG_S = 1.0
"""s without a command after which a drive cuts its output to 0 V - ASSUMPTION (the
dissertation names none; 1 s is the usual default of CAN motor controllers' command
timeouts, eight 8 Hz periods)."""


class CommandWatchdog:
    """Per-channel command timeout (module docstring)."""

    def __init__(self, channels: int, clock: Callable[[], float] | None = None,
                 watchdog_s: float = COMMAND_WATCHDOG_S) -> None:
        if not watchdog_s > 0:
            raise ValueError(f"watchdog_s: must be > 0 s, got {watchdog_s!r}")
        self.clock = clock
        self.watchdog_s = float(watchdog_s)
        self.t_command = [-math.inf] * channels
        self._cut = [False] * channels
        self.trips = 0

    def arrived(self, i: int) -> None:
        """A command for channel ``i`` arrived now."""
        if self.clock is not None:
            self.t_command[i] = self.clock()
            self._cut[i] = False

    def expired(self, i: int) -> bool:
        """True if channel ``i``'s last command is older than ``watchdog_s`` (never without a
        clock); counts a trip the first time a channel commanded at least once expires."""
        if self.clock is None:
            return False
        t = self.t_command[i]
        if self.clock() - t <= self.watchdog_s + 1e-9:
            return False
        if not self._cut[i] and math.isfinite(t):  # commanded once, then silent
            self.trips += 1
        self._cut[i] = True
        return True

    def gate(self, volts: np.ndarray) -> np.ndarray:
        """``volts`` (one per channel, V) with 0 V on every channel whose command expired
        (a copy)."""
        v = np.array(volts, dtype=float)
        for i in range(len(self.t_command)):
            if self.expired(i):
                v[i] = 0.0
        return v
