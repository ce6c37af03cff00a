"""Host driver for the WorkHorse Navigator DVL: the code the firmware's DVL sensor task runs.

Built on :class:`drivers.host_link.HostDriver` (command transactions, reader thread or
non-blocking :meth:`~drivers.host_link.HostDriver.poll`, timestamped records, link health).
Opens any pyserial URL (a pty from ``devices serve``, /dev/ttyUSB0 on the bench), wakes the
instrument (``===`` soft break, or a 300 ms BREAK on a real line) and configures it through
its command mode, then streams :class:`DvlSample` records.

Samples are normalised to the vehicle's convention by the sans-IO :class:`DvlDecoder`:
``velocity_body`` is the vehicle's velocity over the bottom in body axes (forward,
starboard, down), m/s, whatever the output format (PD0's bottom-relative sign undone) and
frame (EX; the EA alignment undone; the earth frame rotated back with the ensemble's
heading, pitch and roll; PD4 carries no attitude, so PD4 + earth frame is refused).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers import pd0, pd4, pd6
from drivers.codec import MappedDecoder, StreamDecoder
from drivers.host_link import HostDriver
from drivers.rdi import (
    FRAME_BEAM,
    FRAME_INSTRUMENT,
    FRAME_SHIP,
    alignment,
    janus_matrix,
    ship_to_earth,
)

_PROMPT = rb"\r\n>"
_ERR = rb"ERR[^\r\n]*\r\n"


@dataclass(frozen=True)
class DvlSample:
    """One ensemble as the firmware sees it (the arrival time is the Stamped record's t).

    velocity_body: vehicle over the bottom (forward, starboard, down) m/s, NaN without
    bottom lock. error_m_s: the error velocity. altitude_m: mean of the good beams'
    vertical ranges (NaN if none). heading_deg, pitch_deg, roll_deg, temperature_c: NaN
    when the format lacks them. ensemble: the instrument's ensemble number (-1 if the
    format has none). record: the decoded record (Pd0Ensemble, Pd4Record or dict kind ->
    Pd6Line).
    """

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


def _mean_range(ranges: Sequence[float]) -> float:
    good = [r for r in ranges if not math.isnan(r)]
    return sum(good) / len(good) if good else math.nan


def to_body(v4: Sequence[float], frame: int, ea_deg: float, heading_deg: float,
            pitch_deg: float, roll_deg: float, bottom_relative: bool) -> tuple[np.ndarray, float]:
    """(X, Y, Z, error) in an RDI frame -> vehicle over the bottom in body axes + error.

    bottom_relative: True for PD0 (bottom relative to instrument), False for PD4/5/6.
    An earth-frame velocity without attitude (PD4: NaN heading) cannot be rotated back:
    NaN (:class:`DvlHost` refuses to configure that combination)."""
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
        if math.isnan(heading_deg):
            return np.full(3, math.nan), float(v[3])
        ship = ship_to_earth(heading_deg, pitch_deg, roll_deg).T @ v[:3]
    return np.array([ship[1], ship[0], -ship[2]]), float(v[3])


class DvlDecoder(MappedDecoder[DvlSample]):
    """Sans-IO: bytes of one output format (PD0, PD4, PD5 or PD6) -> :class:`DvlSample`.

    Wraps the format's stream decoder (its counters are this decoder's ``stats``); PD6 lines
    are grouped into ensembles. ea_deg: the instrument's heading alignment (PD4/PD6 do not
    carry it; PD0 does, and its value is used).
    """

    def __init__(self, output_format: str = "PD0", ea_deg: float = 0.0) -> None:
        if output_format not in ("PD0", "PD4", "PD5", "PD6"):
            raise ValueError(f"output_format must be PD0/PD4/PD5/PD6, got {output_format!r}")
        inner: StreamDecoder[Any] = (
            pd0.Pd0Decoder() if output_format == "PD0" else
            pd6.Pd6Decoder() if output_format == "PD6" else pd4.Pd4Decoder())
        super().__init__(inner, self._map)
        self.output_format = output_format
        self.ea_deg = ea_deg
        self._pd6 = pd6.Pd6Assembler()

    def _map(self, rec: Any) -> DvlSample | None:
        if self.output_format == "PD6":
            rec = self._pd6.add(rec)
            if rec is None or "BI" not in rec:
                return None
        return self.sample(rec)

    def sample(self, rec: Any) -> DvlSample:
        """One decoded record -> DvlSample."""
        nan = math.nan
        if isinstance(rec, pd0.Pd0Ensemble):
            v = rec.variable
            bt = rec.bottom
            vel = bt.velocity_m_s if bt else (nan,) * 4
            body, err = to_body(vel, rec.fixed.frame, rec.fixed.heading_alignment_deg,
                                v.heading_deg, v.pitch_deg, v.roll_deg, True)
            return DvlSample(body, err, _mean_range(bt.range_m) if bt else nan,
                             v.heading_deg, v.pitch_deg, v.roll_deg, v.temperature_c,
                             v.ensemble_number, rec)
        if isinstance(rec, pd4.Pd4Record):
            h, p, r = ((rec.heading_deg, rec.pitch_deg, rec.roll_deg) if rec.pd5
                       else (nan, nan, nan))
            body, err = to_body(rec.velocity_m_s, rec.frame, self.ea_deg, h, p, r, False)
            return DvlSample(body, err, _mean_range(rec.range_m), h, p, r,
                             rec.temperature_c, -1, rec)
        sa, ts, bi, bd = (rec.get(k) for k in ("SA", "TS", "BI", "BD"))
        h, p, r = (sa.values[2], sa.values[0], sa.values[1]) if sa else (nan, nan, nan)
        body, err = to_body(bi.values, FRAME_INSTRUMENT, self.ea_deg, h, p, r, False)
        if not bi.good:
            body, err = np.full(3, nan), nan
        alt = bd.values[3] if bd and bi.good else nan
        return DvlSample(body, err, alt, h, p, r, ts.values[1] if ts else nan, -1, rec)


class DvlHost(HostDriver[DvlSample]):
    """A WorkHorse Navigator on ``url``.

    output_format: PD0, PD4, PD5 or PD6. commands: extra setup commands sent before CS
    (e.g. ``["TP00:00.50", "BX0300", "EX01011"]``); with PD4 do not select the earth frame.
    ea_deg: the heading alignment the instrument uses (for PD4/PD6, which do not carry it).
    wake: 'soft' sends ``===``, 'break' a 300 ms BREAK (a real line; a pty drops it).
    Other keyword arguments go to :class:`~drivers.host_link.HostDriver` (baud, framing,
    silence_timeout_s, rate_window_s, clock, ...).
    """

    def __init__(self, url: str, *, output_format: str = "PD0", commands: Sequence[str] = (),
                 ea_deg: float = 0.0, wake: str = "soft", **kwargs: Any) -> None:
        if wake not in ("soft", "break"):
            raise ValueError(f"wake must be 'soft' or 'break', got {wake!r}")
        if output_format == "PD4" and any(c.upper().startswith("EX11") for c in commands):
            raise ValueError("commands: PD4 carries no attitude, so an earth-frame EX11xxx "
                             "cannot be turned back into body axes; use PD5 or another EX")
        super().__init__(url, DvlDecoder(output_format, ea_deg), **kwargs)
        self.output_format = output_format
        self.commands = list(commands)
        self.wake = wake

    def enter_command_mode(self, timeout: float = 3.0) -> str:
        """Stop streaming and wake the unit; returns the banner up to the prompt."""
        self.stop_stream()
        if self.wake == "break":
            self.serial.reset_input_buffer()
            self.serial.send_break(0.3)
            data = self.transact(b"", rb"All Rights Reserved\.\r\n>", timeout=timeout,
                                 flush=False)
        else:
            data = self.transact(b"===", rb"All Rights Reserved\.\r\n>", timeout=timeout)
        return data.decode("ascii", "replace")

    def command(self, text: str, timeout: float = 2.0) -> str:
        """One command (echo, answer, prompt); returns the answer text without echo and
        prompt; CommandFailed on an ``ERR`` answer."""
        raw = self.transact(text.encode("ascii") + b"\r", _PROMPT, _ERR, timeout)
        body = raw.decode("ascii", "replace").split("\r\n", 1)
        return body[1].rsplit(">", 1)[0].strip() if len(body) > 1 else ""

    def configure(self, *, start: bool = True, thread: bool = True) -> str:
        """Wake, send PDn and the extra commands, then (by default) CS and stream on the
        reader thread (``thread=False``: read with :meth:`poll`). Returns the banner."""
        banner = self.enter_command_mode()
        self.decoder = DvlDecoder(self.output_format, self.decoder.ea_deg)
        for cmd in [f"PD{self.output_format[2]}", *self.commands]:
            self.command(cmd)
        if start:
            self.start(thread)
        return banner

    def start(self, thread: bool = True) -> None:
        """``CS`` (echo, no prompt), then stream on the reader thread unless ``thread`` is
        False."""
        self.transact(b"CS\r", rb"CS\r\n", _ERR)
        if thread:
            self.start_stream()
