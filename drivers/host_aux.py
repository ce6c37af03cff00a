"""Host driver of the depth cell, leak detector and battery monitor (one class: the three
share the command set of :mod:`drivers.aux_device` and the sentences of :mod:`drivers.aux`).
"""

from __future__ import annotations

from drivers import aux
from drivers.host_link import HostDriver

_OK = rb"(?m)^OK\r\n"
_ERR = rb"(?m)^ERR[^\r\n]*\r\n"


class AuxHost(HostDriver[aux.AuxReading]):
    """One aux device on ``url`` (9600 baud 8N1)."""

    def __init__(self, url: str, *, baud: int = 9600, framing: str = "8N1",
                 **kwargs: object) -> None:
        super().__init__(url, aux.AuxDecoder(), baud=baud, framing=framing,
                         **kwargs)  # type: ignore[arg-type]

    def command(self, text: str, ok: bytes = _OK, timeout: float = 2.0) -> bytes:
        """Send one command; answer up to ``ok``; CommandFailed on ``ERR``."""
        return self.transact(text.encode("ascii") + b"\r", ok, _ERR, timeout)

    def configure(self, *, rate_hz: float, start: bool = True, thread: bool = True) -> None:
        """``STOP``, ``RATE``, then (by default) ``GO`` and stream on the reader thread
        (``thread=False``: read with :meth:`poll`)."""
        self.stop_stream()
        self.command("STOP")
        self.command(f"RATE {rate_hz:g}")
        if start:
            self.command("GO")
            if thread:
                self.start_stream()
