"""Host driver of the PrecisionNav TCM2: halt, set rate and format, ``go``, stream words.

The TCM2 listens while it streams, so there is no wake-up: ``h`` halts it (answer ``:``),
each setting answers ``:`` (``:E<code>`` is an error, CommandFailed), ``go`` restarts the
stream (:mod:`drivers.tcm2_device` documents the commands).
"""

from __future__ import annotations

from drivers import tcm2
from drivers.host_link import ListeningHost


class Tcm2Host(ListeningHost[tcm2.Tcm2Word]):
    """TCM2 on ``url`` (9600 baud 8N1); ``command`` answers ``:``, CommandFailed on
    ``:E<code>``."""

    ok_pattern = rb"(?m)^:\r\n"
    err_pattern = rb":E[0-9A-Fa-f]{3}\r\n"

    def __init__(self, url: str, **kwargs: object) -> None:
        """``kwargs``: :class:`~drivers.host_link.HostDriver`'s (baud 9600, framing 8N1, ...)."""
        super().__init__(url, tcm2.Tcm2Decoder(), **kwargs)  # type: ignore[arg-type]

    def query(self, text: str, timeout: float = 2.0) -> bytes:
        """A query (``s?``, ``c?``, ``sp?``) while halted: the answer line."""
        return self.command(text, ok=rb"[^\r\n]+\r\n", timeout=timeout)

    def configure(self, *, rate_hz: float = 8.0, output: str = "t", start: bool = True,
                  thread: bool = True) -> None:
        """Halt, set ``sp=`` and ``sdo=``, then (by default) ``go`` and stream on the reader
        thread (``thread=False``: read with :meth:`poll`)."""
        self.restream("h", [f"sp={rate_hz:g}", f"sdo={output}"], "go", start, thread)
