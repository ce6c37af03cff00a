"""Host driver for the WorkHorse Navigator DVL: the code the firmware's DVL sensor task runs.

Opens any pyserial URL (a pty from ``devices serve``, /dev/ttyUSB0 on the bench), wakes the
instrument and configures it through its command mode, then streams timestamped samples
and reports link health. Non-blocking :meth:`DvlHost.poll` suits a periodic task.

Samples are normalised to the vehicle's convention: ``velocity_body`` is the vehicle's
velocity over the bottom in body axes (forward, starboard, down), m/s, whatever the output
format (PD0's bottom-relative sign is undone) and frame (EX; EA alignment undone; earth
frame rotated back with the ensemble's heading, pitch and roll).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import serial

from drivers import pd0, pd4, pd6
from drivers.codec import StreamDecoder
from drivers.rdi import (
    FRAME_BEAM,
    FRAME_EARTH,
    FRAME_INSTRUMENT,
    FRAME_SHIP,
    alignment,
    janus_matrix,
    ship_to_earth,
)
from drivers.serial_link import open_serial


class DvlCommandError(RuntimeError):
    """The instrument answered ERR, or did not answer, to a configuration command."""


@dataclass(frozen=True)
class DvlSample:
    """One ensemble as the firmware sees it.

    t: host monotonic time (s) when the record's last byte arrived. velocity_body: vehicle
    over the bottom (forward, starboard, down) m/s, NaN without bottom lock. error_m_s: the
    error velocity. altitude_m: mean of the good beams' vertical ranges (NaN if none).
    heading_deg, pitch_deg, roll_deg, temperature_c: NaN when the format lacks them.
    ensemble: the instrument's ensemble number (-1 if the format has none). record: the
    decoded record (Pd0Ensemble, Pd4Record or dict kind -> Pd6Line).
    """

    t: float
    velocity_body: np.ndarray
    error_m_s: float
    altitude_m: float
    heading_deg: float
    pitch_deg: float
    roll_deg: float
    temperature_c: float
    ensemble: int
    record: Any

    @property
    def valid(self) -> bool:
        """Bottom lock: all three velocity components present."""
        return bool(np.all(np.isfinite(self.velocity_body)))


@dataclass(frozen=True)
class LinkHealth:
    """Link state: frames_ok/frames_bad/bytes_skipped from the decoder; rate_hz over the
    last ``window`` frames; age_s since the last good frame (inf if none); silent when
    age_s exceeds the silence limit."""

    frames_ok: int
    frames_bad: int
    bytes_skipped: int
    rate_hz: float
    age_s: float
    silent: bool


def _mean_range(ranges: Sequence[float]) -> float:
    good = [r for r in ranges if not math.isnan(r)]
    return sum(good) / len(good) if good else math.nan


def to_body(v4: Sequence[float], frame: int, ea_deg: float, heading_deg: float,
            pitch_deg: float, roll_deg: float, bottom_relative: bool) -> tuple[np.ndarray, float]:
    """(X, Y, Z, error) in an RDI frame -> vehicle over the bottom in body axes + error.

    bottom_relative: True for PD0 (bottom relative to instrument), False for PD4/5/6."""
    v = np.array(v4, dtype=float)
    if bottom_relative:
        v = -v
    if frame == FRAME_BEAM:
        v = janus_matrix() @ v
        frame = FRAME_INSTRUMENT
    if frame == FRAME_INSTRUMENT:
        ship = alignment(ea_deg) @ v[:3]
    elif frame == FRAME_SHIP:
        ship = v[:3]
    else:
        ship = ship_to_earth(heading_deg, pitch_deg, roll_deg).T @ v[:3]
    return np.array([ship[1], ship[0], -ship[2]]), float(v[3])


class DvlHost:
    """Open, configure and read a WorkHorse Navigator.

    url/baud: the port. output_format: PD0, PD4, PD5 or PD6. commands: extra setup commands
    sent before CS (e.g. ``["TP00:00.50", "BX0300", "EX01011"]``). ea_deg: the heading
    alignment the instrument uses (PD4/PD6 do not carry it). silence_s: no frame for this
    long -> ``health().silent``. ``port`` may be given instead of ``url`` (an open pyserial
    object). ``wake``: 'soft' sends ``===``, 'break' a 300 ms BREAK, 'both' both.
    """

    def __init__(self, url: str | None = None, *, baud: int = 9600, output_format: str = "PD0",
                 commands: Sequence[str] = (), ea_deg: float = 0.0, silence_s: float = 2.0,
                 wake: str = "soft", port: serial.SerialBase | None = None,
                 clock: Callable[[], float] = time.monotonic, window: int = 20) -> None:
        if output_format not in ("PD0", "PD4", "PD5", "PD6"):
            raise ValueError(f"output_format must be PD0/PD4/PD5/PD6, got {output_format!r}")
        if wake not in ("soft", "break", "both"):
            raise ValueError(f"wake must be 'soft', 'break' or 'both', got {wake!r}")
        if (url is None) == (port is None):
            raise ValueError("give exactly one of url or port")
        self.port = port if port is not None else open_serial(url, baud, timeout=0.05)
        self.output_format = output_format
        self.commands = list(commands)
        self.ea_deg = ea_deg
        self.silence_s = silence_s
        self.wake = wake
        self.clock = clock
        self.decoder: StreamDecoder[Any] = (pd0.Pd0Decoder() if output_format == "PD0" else
                                           pd6.Pd6Decoder() if output_format == "PD6" else
                                           pd4.Pd4Decoder())
        self._pd6 = pd6.Pd6Assembler()
        self._times: deque[float] = deque(maxlen=window)
        self.transcript = bytearray()  # everything read during configure()

    # -- command mode -----------------------------------------------------------------------
    def _read_until(self, marker: bytes, timeout: float) -> bytes:
        deadline = self.clock() + timeout
        got = bytearray()
        while self.clock() < deadline:
            chunk = self.port.read(max(1, self.port.in_waiting))
            if chunk:
                got += chunk
                if marker in got:
                    break
        self.transcript += got
        return bytes(got)

    def command(self, cmd: str, timeout: float = 2.0, prompt: bool = True) -> str:
        """Send one command + CR; return the answer text (echo stripped). Raises
        DvlCommandError on ERR or no answer. prompt=False for CS (no prompt follows)."""
        self.port.write(cmd.encode("ascii") + b"\r")
        got = self._read_until(b">" if prompt else b"\r\n", timeout)
        text = got.decode("ascii", "replace")
        if (prompt and not text.rstrip().endswith(">")) or (not prompt and cmd not in text):
            raise DvlCommandError(f"{cmd}: no answer within {timeout} s (got {text!r})")
        body = text.split("\r\n", 1)[1] if "\r\n" in text else ""
        body = body.rsplit(">", 1)[0].strip() if prompt else body.strip()
        if "ERR" in body:
            raise DvlCommandError(f"{cmd}: {body}")
        return body

    def configure(self, timeout: float = 3.0) -> str:
        """Wake the unit, send PDn, the extra commands and CS; return the banner."""
        if self.wake in ("break", "both"):
            self.port.send_break(0.3)
        if self.wake in ("soft", "both"):
            self.port.write(b"===")
        banner = self._read_until(b"All Rights Reserved.", timeout)
        banner += self._read_until(b">", timeout)
        if b">" not in banner:
            raise DvlCommandError(f"no wake-up prompt within {timeout} s")
        self.port.reset_input_buffer()
        for cmd in [f"PD{self.output_format[2]}", *self.commands]:
            self.command(cmd)
        self.command("CS", prompt=False)
        return banner.decode("ascii", "replace")

    # -- streaming --------------------------------------------------------------------------
    def poll(self) -> list[DvlSample]:
        """Read what has arrived (non-blocking) and return the completed samples."""
        n = self.port.in_waiting
        data = self.port.read(n) if n else b""
        return self.feed(data)

    def feed(self, data: bytes, t: float | None = None) -> list[DvlSample]:
        """Decode bytes that arrived at host time t (default now)."""
        if not data:
            return []
        t = self.clock() if t is None else t
        out = []
        for rec in self.decoder.feed(data):
            if self.output_format == "PD6":
                rec = self._pd6.add(rec)
                if rec is None or "BI" not in rec:
                    continue
            sample = self._sample(rec, t)
            out.append(sample)
            self._times.append(t)
        return out

    def _sample(self, rec: Any, t: float) -> DvlSample:
        nan = math.nan
        if isinstance(rec, pd0.Pd0Ensemble):
            v = rec.variable
            bt = rec.bottom
            vel = bt.velocity_m_s if bt else (nan,) * 4
            body, err = to_body(vel, rec.fixed.frame, rec.fixed.heading_alignment_deg,
                                v.heading_deg, v.pitch_deg, v.roll_deg, True)
            return DvlSample(t, body, err, _mean_range(bt.range_m) if bt else nan,
                             v.heading_deg, v.pitch_deg, v.roll_deg, v.temperature_c,
                             v.ensemble_number, rec)
        if isinstance(rec, pd4.Pd4Record):
            h, p, r = ((rec.heading_deg, rec.pitch_deg, rec.roll_deg) if rec.pd5
                       else (nan, nan, nan))
            body, err = to_body(rec.velocity_m_s, rec.frame, self.ea_deg, h, p, r, False)
            return DvlSample(t, body, err, _mean_range(rec.range_m), h, p, r,
                             rec.temperature_c, -1, rec)
        sa, ts, bi, bd = (rec.get(k) for k in ("SA", "TS", "BI", "BD"))
        h, p, r = (sa.values[2], sa.values[0], sa.values[1]) if sa else (nan, nan, nan)
        body, err = to_body(bi.values, FRAME_INSTRUMENT, self.ea_deg, h, p, r, False)
        if not bi.good:
            body, err = np.full(3, nan), nan
        alt = bd.values[3] if bd and bi.good else nan
        return DvlSample(t, body, err, alt, h, p, r, ts.values[1] if ts else nan, -1, rec)

    def health(self, now: float | None = None) -> LinkHealth:
        """Decoder counters, frame rate and silence."""
        now = self.clock() if now is None else now
        st = self.decoder.stats
        ts = self._times
        rate = (len(ts) - 1) / (ts[-1] - ts[0]) if len(ts) >= 2 and ts[-1] > ts[0] else 0.0
        age = now - ts[-1] if ts else math.inf
        return LinkHealth(st.frames_ok, st.frames_bad, st.bytes_skipped, rate, age,
                          age > self.silence_s)

    def close(self) -> None:
        self.port.close()

    def __enter__(self) -> DvlHost:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["DvlHost", "DvlSample", "LinkHealth", "DvlCommandError", "to_body",
           "FRAME_BEAM", "FRAME_INSTRUMENT", "FRAME_SHIP", "FRAME_EARTH"]
