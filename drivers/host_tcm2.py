"""Host driver of the PrecisionNav TCM2: halt, set rate and format, ``go``, stream words.

The TCM2 listens while it streams, so there is no wake-up: ``h`` halts it (answer ``:``),
each setting answers ``:`` (``:E<code>`` is an error, CommandFailed), ``go`` restarts the
stream (:mod:`drivers.tcm2_device` documents the commands).
"""

from __future__ import annotations

from drivers import tcm2
from drivers.host_link import HostDriver

_OK = rb"(?m)^:\r\n"
_ERR = rb":E[0-9A-Fa-f]{3}\r\n"


class Tcm2Host(HostDriver[tcm2.Tcm2Word]):
    """TCM2 on ``url`` (9600 baud 8N1)."""

    def __init__(self, url: str, *, baud: int = 9600, framing: str = "8N1",
                 **kwargs: object) -> None:
        super().__init__(url, tcm2.Tcm2Decoder(), baud=baud, framing=framing,
                         **kwargs)  # type: ignore[arg-type]

    def command(self, text: str, ok: bytes = _OK, timeout: float = 2.0) -> bytes:
        """Send one command; returns the answer up to ``ok``; CommandFailed on ``:E..``."""
        return self.transact(text.encode("ascii") + b"\r", ok, _ERR, timeout)

    def query(self, text: str, timeout: float = 2.0) -> bytes:
        """A query (``s?``, ``c?``, ``sp?``) while halted: the answer line."""
        return self.command(text, ok=rb"[^\r\n]+\r\n", timeout=timeout)

    def configure(self, *, rate_hz: float = 8.0, output: str = "t", start: bool = True,
                  thread: bool = True) -> None:
        """Halt, set ``sp=`` and ``sdo=``, then (by default) ``go`` and stream on the reader
        thread (``thread=False``: read with :meth:`poll`)."""
        self.stop_stream()
        self.command("h")
        self.command(f"sp={rate_hz:g}")
        self.command(f"sdo={output}")
        if start:
            self.command("go")
            if thread:
                self.start_stream()
