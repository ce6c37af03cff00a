"""Host driver of the depth cell, leak detector and battery monitor (one class: the three
share the command set of :mod:`drivers.aux_device` and the sentences of :mod:`drivers.aux`).
"""

from __future__ import annotations

from drivers import aux
from drivers.host_link import ListeningHost


class AuxHost(ListeningHost[aux.AuxReading]):
    """One aux device on ``url`` (9600 baud 8N1); ``command`` answers ``OK``, CommandFailed
    on ``ERR ...``."""

    ok_pattern = rb"(?m)^OK\r\n"
    err_pattern = rb"(?m)^ERR[^\r\n]*\r\n"

    def __init__(self, url: str, **kwargs: object) -> None:
        """``kwargs``: :class:`~drivers.host_link.HostDriver`'s (baud 9600, framing 8N1, ...)."""
        super().__init__(url, aux.AuxDecoder(), **kwargs)  # type: ignore[arg-type]

    def configure(self, *, rate_hz: float, start: bool = True, thread: bool = True) -> None:
        """``STOP``, ``RATE``, then (by default) ``GO`` and stream on the reader thread
        (``thread=False``: read with :meth:`poll`)."""
        self.restream("STOP", [f"RATE {rate_hz:g}"], "GO", start, thread)
