"""Line decoder that keeps the good lines behind an overlong garbage run.

Workaround for :class:`drivers.codec.LineDecoder` as of commit ed1f65b: when no LF lies within
``max_line`` bytes of the scan position it skips *everything* buffered, so garbage longer
than a line followed by good lines in the same chunk loses all of those lines.  Here only
the overlong line is skipped: up to the next start character (if the class has them) or up
to and including the next LF, whichever comes first.  Delete this class once LineDecoder
does the same; its subclasses then derive from LineDecoder unchanged.
"""

from __future__ import annotations

from typing import TypeVar

from drivers.codec import SKIP, LineDecoder

R = TypeVar("R")


class ResyncLineDecoder(LineDecoder[R]):
    """:class:`LineDecoder` with the overlong-line resynchronisation above."""

    def _scan(self, buf: bytearray, pos: int) -> tuple[int, int, R | None]:
        if len(buf) - pos > self.max_line and buf.find(b"\n", pos, pos + self.max_line + 1) < 0:
            cuts = [buf.find(b"\n", pos) + 1]
            cuts += [buf.find(bytes([c]), pos + 1) for c in self.start]
            cuts = [c for c in cuts if c > pos]
            return SKIP, (min(cuts) if cuts else len(buf)) - pos, None
        return super()._scan(buf, pos)
