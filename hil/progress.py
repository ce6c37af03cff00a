"""A live progress line for long runs: sim time, percent, speed-up and ETA.

On a terminal it is a tqdm bar (redrawn in place, at most 10 times a second); on a pipe or
a file one plain line per 10 % of the run (``t=60.0/600 s  10 %  speed-up 52.1x  ETA
10 s``), so a CI log or ``| tee`` gets eleven lines, not thousands. Speed-up is simulated
seconds per wall second since :meth:`Progress.start`; the ETA extrapolates it to the
remaining simulated time.
"""

from __future__ import annotations

import sys
import time
from typing import IO, Any


class Progress:
    """Progress of one run of ``total_s`` simulated seconds, on ``stream`` (stderr).

    ``label``: what runs (shown first); ``tty``: force terminal (True) or pipe (False)
    behaviour (None: ``stream.isatty()``); ``enabled`` False: prints nothing at all.
    Call :meth:`start` when the simulated clock starts, :meth:`update` with the simulated
    time reached (and an optional short note), :meth:`close` at the end.
    """

    def __init__(self, total_s: float, label: str = "", stream: IO[str] | None = None,
                 tty: bool | None = None, enabled: bool = True) -> None:
        self.total_s = float(total_s)
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled and self.total_s > 0
        self.tty = bool(self.stream.isatty()) if tty is None else tty
        self._bar: Any = None
        self._t0: float | None = None
        self._next_decile = 1
        self.sim_s = 0.0

    def start(self) -> None:
        self._t0 = time.monotonic()
        if self.enabled and self.tty:
            from tqdm import tqdm

            self._bar = tqdm(total=self.total_s, desc=self.label, unit="sim s",
                             file=self.stream, dynamic_ncols=True, mininterval=0.1,
                             bar_format="{desc} {percentage:3.0f}%|{bar}| t={n:.1f}/"
                                        "{total:.0f} s [{elapsed}<{remaining}]{postfix}")

    def speedup(self) -> float:
        """Simulated seconds per wall second since :meth:`start` (0 before any progress)."""
        wall = time.monotonic() - self._t0 if self._t0 is not None else 0.0
        return self.sim_s / wall if wall > 0 else 0.0

    def eta_s(self) -> float | None:
        """Wall seconds still needed at the speed-up so far (None while it is 0)."""
        x = self.speedup()
        return (self.total_s - self.sim_s) / x if x > 0 else None

    def line(self) -> str:
        """The plain progress line (the pipe format)."""
        eta = self.eta_s()
        pct = 100.0 * self.sim_s / self.total_s if self.total_s else 0.0
        return (f"{self.label + ': ' if self.label else ''}t={self.sim_s:.1f}/"
                f"{self.total_s:g} s  {pct:3.0f} %  speed-up {self.speedup():.1f}x  "
                f"ETA {'?' if eta is None else f'{eta:.0f} s'}")

    def update(self, sim_s: float, note: str = "") -> None:
        """The run has reached ``sim_s`` simulated seconds; ``note``: shown on a terminal."""
        if self._t0 is None:
            self.start()
        self.sim_s = min(float(sim_s), self.total_s)
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.n = self.sim_s
            self._bar.set_postfix_str(f"{self.speedup():.1f}x{'  ' + note if note else ''}",
                                      refresh=False)
            self._bar.refresh() if self.sim_s >= self.total_s else self._bar.update(0)
            return
        decile = int(10.0 * self.sim_s / self.total_s + 1e-9)
        if decile >= self._next_decile:  # one line however many tenths were crossed
            self._next_decile = decile + 1
            self.stream.write(self.line() + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
