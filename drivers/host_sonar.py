"""Host driver of the ST725-like scanning sonar (:mod:`drivers.sonar`): its command set
(``RANGE``, ``STEP``, ``STOP``, ``GO``; answers ``OK`` / ``ERR ...``) and the head-data
frame decoder."""

from __future__ import annotations

from drivers import sonar
from drivers.host_link import ListeningHost


class SonarHost(ListeningHost[sonar.Ping]):
    """The sonar on ``url`` (115200 baud 8N1 by default); ``command`` answers ``OK``,
    CommandFailed on ``ERR ...``."""

    ok_pattern = rb"(?m)^OK\r\n"
    err_pattern = rb"(?m)^ERR[^\r\n]*\r\n"

    def __init__(self, url: str, **kwargs: object) -> None:
        """``kwargs``: :class:`~drivers.host_link.HostDriver`'s (baud, framing, ...)."""
        kwargs.setdefault("baud", 115200)
        super().__init__(url, sonar.SonarDecoder(), **kwargs)  # type: ignore[arg-type]

    def configure(self, *, range_m: float, step_deg: float, start: bool = True,
                  thread: bool = True) -> None:
        """``STOP``, ``RANGE``, ``STEP``, then (by default) ``GO`` (a new turn from the bow)
        and stream on the reader thread (``thread=False``: read with :meth:`poll`)."""
        self.restream("STOP", [f"RANGE {range_m:g}", f"STEP {step_deg:g}"], "GO", start,
                      thread)
