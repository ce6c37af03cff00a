"""Host driver of the SonTek ADVOcean: wake it, set format, rate and range, stream samples.

Dialogue (:mod:`drivers.adv_device` documents the answers): wake with a BREAK
(``wake='break'``, a real line) or ``+++`` (``wake='+++'``; a pty cannot carry a BREAK),
wait for the prompt, confirm it with an empty line, send ``OutFormat``, ``SampleRate`` and
``VelRange`` (each must answer ``OK``), then ``Start``.  The decoder is chosen to match the
format and range set (the velocity quantum depends on the range).
"""

from __future__ import annotations

import time

from drivers import adv
from drivers.host_link import HostDriver

_PROMPT = rb"\r\n>"
_OK = rb"\r\nOK\r\n>"
_ERR = rb"ERROR[^\r\n]*\r\n"


class AdvHost(HostDriver[adv.AdvSample]):
    """ADVOcean on ``url`` (9600 baud 8N2 by default); see module docstring."""

    def __init__(self, url: str, *, baud: int = 9600, framing: str = "8N2",
                 wake: str = "+++", **kwargs: object) -> None:
        if wake not in ("+++", "break"):
            raise ValueError(f"wake={wake!r}: must be '+++' or 'break'")
        super().__init__(url, adv.make_decoder("BINARY", 200), baud=baud, framing=framing,
                         **kwargs)  # type: ignore[arg-type]
        self.wake = wake
        self.sample_rate_hz: float | None = None

    def enter_command_mode(self, timeout: float = 3.0) -> bytes:
        """Stop streaming, wake the instrument; returns the banner up to the prompt."""
        self.stop_stream()
        if self.wake == "break":
            self.serial.reset_input_buffer()
            self.serial.send_break(0.4)
            banner = self.transact(b"", _PROMPT, timeout=timeout, flush=False)
        else:
            time.sleep(0.05)  # guard time before an in-band escape
            banner = self.transact(b"+++", _PROMPT, timeout=timeout)
        self.transact(b"\r", _PROMPT, timeout=timeout)
        return banner

    def command(self, text: str, timeout: float = 2.0) -> bytes:
        """One command in command mode; returns its answer, CommandFailed on ``ERROR``."""
        return self.transact(text.encode("ascii") + b"\r", _OK, _ERR, timeout)

    def configure(self, *, out_format: str = "BINARY", sample_rate_hz: float = 6.0,
                  velocity_range_cm_s: int = 200, start: bool = True, thread: bool = True
                  ) -> None:
        """Set format, rate and range through command mode, then (by default) Start and
        stream on the reader thread (``thread=False``: read with :meth:`poll`)."""
        decoder = adv.make_decoder(out_format, velocity_range_cm_s)
        self.enter_command_mode()
        self.command(f"OutFormat {out_format.upper()}")
        self.command(f"SampleRate {sample_rate_hz:g}")
        self.command(f"VelRange {velocity_range_cm_s}")
        self.decoder = decoder
        self.sample_rate_hz = sample_rate_hz
        if start:
            self.start(thread)

    def start(self, thread: bool = True) -> None:
        """``Start`` (answers ``OK`` without prompt; CommandFailed on ``ERROR``), then stream
        on the reader thread unless ``thread`` is False."""
        self.transact(b"Start\r", rb"\r\nOK\r\n", _ERR)
        if thread:
            self.start_stream()
