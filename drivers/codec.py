"""Incremental sans-IO stream decoders (h11 style): bytes in, typed records out, no I/O.

A :class:`StreamDecoder` takes arbitrary chunks with :meth:`StreamDecoder.feed` and returns
the records completed by that chunk. It never raises on bad input: garbage is skipped,
frames whose checksum or length is wrong are counted and the search resumes one byte after
the failed frame's first byte (so a good frame that starts inside a bad one is still found).

Counters (:class:`DecoderStats`) obey one exact invariant after every ``feed``::

    bytes_total == bytes_ok + bytes_skipped + buffered

``bytes_ok`` are bytes inside accepted frames, ``bytes_skipped`` every other byte the decoder
has let go of (garbage, and the bytes of bad frames once the search has passed them),
``buffered`` bytes still held because they may begin an incomplete frame.

Two helpers cover the protocol families of this project with a few lines each:

* :class:`BinaryFrameDecoder`: a sync pattern, a fixed header giving the frame length, a
  checksum (RDI PD0/PD4/PD5, SonTek 0x83/0x85);
* :class:`LineDecoder`: ASCII lines ending in LF (CR optional) that begin with one of a few
  start characters (RDI PD6 ``:``, TCM2 ``$``), parsed by a function that raises
  :class:`FrameError` for a bad line.
"""

from __future__ import annotations

import zlib
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Generic, TypeVar

R = TypeVar("R")


def byte_sum(data: bytes | bytearray | memoryview) -> int:
    """Exact sum of the bytes (as Python's ``sum(data)``), ~5x faster for frame-sized data.

    zlib's Adler-32 keeps A = (1 + sum of bytes) mod 65521 in its low 16 bits; a chunk of at
    most 256 bytes sums to at most 65280 < 65520, so A - 1 is that chunk's exact sum."""
    n = len(data)
    if n <= 256:
        return (zlib.adler32(data) & 0xFFFF) - 1
    mv = memoryview(data)
    return sum((zlib.adler32(mv[i:i + 256]) & 0xFFFF) - 1 for i in range(0, n, 256))


class FrameError(ValueError):
    """A complete frame that fails its checksum, length or field checks (counted as bad)."""


@dataclass
class DecoderStats:
    """Counters of one stream decoder (all monotone; bytes are raw bytes fed).

    frames_ok: frames accepted; frames_bad: complete candidate frames rejected for checksum,
    length or field errors; bytes_skipped: bytes let go of outside accepted frames (garbage
    and bad frames); bytes_ok: bytes inside accepted frames; bytes_total: all bytes fed.
    """

    frames_ok: int = 0
    frames_bad: int = 0
    bytes_skipped: int = 0
    bytes_ok: int = 0
    bytes_total: int = 0


# Scan results returned by StreamDecoder._scan: (action, nbytes, record)
NEED = 0  # need more bytes (nbytes ignored)
SKIP = 1  # nbytes of garbage before a possible frame start
BAD = 2  # a complete candidate frame failed; drop nbytes (usually 1: resync inside it)
OK = 3  # a good frame of nbytes, record attached


class StreamDecoder(ABC, Generic[R]):
    """Base of every incremental decoder. Subclasses implement :meth:`_scan` only."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.stats = DecoderStats()

    @property
    def buffered(self) -> int:
        """Bytes held back because they may start an incomplete frame."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[R]:
        """Append ``data`` and return every record completed by it, in stream order."""
        self.stats.bytes_total += len(data)
        self._buf += data
        out: list[R] = []
        buf = self._buf
        pos = 0
        st = self.stats
        try:
            while pos < len(buf):
                action, n, rec = self._scan(buf, pos)
                if action == NEED:
                    break
                if n <= 0:
                    raise AssertionError(f"{type(self).__name__}._scan consumed {n} bytes")
                if action == OK:
                    st.frames_ok += 1
                    st.bytes_ok += n
                    out.append(rec)  # type: ignore[arg-type]
                elif action == BAD:
                    st.frames_bad += 1
                    st.bytes_skipped += n
                else:
                    st.bytes_skipped += n
                pos += n
        finally:
            if pos:
                del buf[:pos]
        return out

    def flush(self) -> None:
        """End of stream: count whatever is still buffered (an incomplete frame) as skipped."""
        self.stats.bytes_skipped += len(self._buf)
        self._buf.clear()

    @abstractmethod
    def _scan(self, buf: bytearray, pos: int) -> tuple[int, int, R | None]:
        """Look at ``buf[pos:]``: return (NEED, 0, None), (SKIP, n, None), (BAD, n, None) or
        (OK, n, record). Must not raise; must make progress (n > 0) unless NEED."""


class MappedDecoder(StreamDecoder[R]):
    """Wraps another decoder and maps each of its records through ``fn`` (None drops it),
    e.g. to normalise or group records. ``stats`` and ``buffered`` are the inner decoder's."""

    def __init__(self, inner: StreamDecoder, fn) -> None:
        super().__init__()
        self.inner = inner
        self.fn = fn
        self.stats = inner.stats

    @property
    def buffered(self) -> int:
        return self.inner.buffered

    def feed(self, data: bytes) -> list[R]:
        out = []
        for rec in self.inner.feed(data):
            mapped = self.fn(rec)
            if mapped is not None:
                out.append(mapped)
        return out

    def flush(self) -> None:
        self.inner.flush()

    def _scan(self, buf: bytearray, pos: int) -> tuple[int, int, R | None]:
        raise NotImplementedError("MappedDecoder.feed delegates to the inner decoder")


class BinaryFrameDecoder(StreamDecoder[R]):
    """Frames that start with ``sync`` and carry their own length in a fixed header.

    Subclasses set ``sync`` (bytes), ``header_len`` (bytes needed to know the length) and
    implement :meth:`frame_length` and :meth:`parse`. ``frame_length`` returns the total frame
    length in bytes (checksum included) or ``None`` if the header is implausible (then the
    first sync byte is skipped as garbage, no bad frame is counted). ``parse`` gets the whole
    frame and returns the record or raises :class:`FrameError` (a bad frame).
    """

    sync: bytes = b""
    header_len: int = 0

    @abstractmethod
    def frame_length(self, header: bytes | bytearray) -> int | None:
        """Total length of the frame whose first ``header_len`` bytes are ``header``."""

    @abstractmethod
    def parse(self, frame: bytes) -> R:
        """Decode one complete frame (checksum included); raise FrameError if bad."""

    def _scan(self, buf: bytearray, pos: int) -> tuple[int, int, R | None]:
        sync = self.sync
        i = buf.find(sync, pos)
        if i < 0:
            # keep a possible partial sync pattern at the end
            keep = 0
            for k in range(len(sync) - 1, 0, -1):
                if buf.endswith(sync[:k]):
                    keep = k
                    break
            n = len(buf) - pos - keep
            return (SKIP, n, None) if n > 0 else (NEED, 0, None)
        if i > pos:
            self._spec_rel = 1
            return SKIP, i - pos, None
        if len(buf) - pos < self.header_len:
            return NEED, 0, None
        length = self.frame_length(buf[pos:pos + self.header_len])
        if length is None or length < self.header_len:
            return SKIP, 1, None
        if len(buf) - pos < length:
            if self._valid_frame_inside(buf, pos):
                return BAD, 1, None  # a corrupted length field: don't wait for it
            return NEED, 0, None
        self._spec_rel = 1
        try:
            rec = self.parse(bytes(memoryview(buf)[pos:pos + length]))
        except (FrameError, ValueError, IndexError, KeyError):
            return BAD, 1, None
        return OK, length, rec

    _spec_rel = 1  # bytes after the pending candidate's start already found inconclusive

    def _valid_frame_inside(self, buf: bytearray, pos: int) -> bool:
        """While a candidate at ``pos`` waits for its bytes: is there a complete frame that
        passes :meth:`parse` after it? Then the candidate's length field is corrupt (a
        valid checksummed frame inside a real one is vanishingly unlikely), so a bit flip
        in a length field costs one frame, not every frame until the bogus length is
        reached. Work already done for this candidate is remembered across feeds (the
        buffer is compacted so a pending candidate is always at 0 on the next feed)."""
        rel = self._spec_rel if pos == 0 else 1
        i = buf.find(self.sync, pos + rel)
        first_open = None
        while 0 <= i and i + self.header_len <= len(buf):
            length = self.frame_length(buf[i:i + self.header_len])
            if length is not None and length >= self.header_len:
                if i + length <= len(buf):
                    try:
                        self.parse(bytes(memoryview(buf)[i:i + length]))
                    except (FrameError, ValueError, IndexError, KeyError):
                        pass
                    else:
                        self._spec_rel = 1
                        return True
                elif first_open is None:
                    first_open = i
            i = buf.find(self.sync, i + 1)
        stop = first_open if first_open is not None else \
            (i if i >= 0 else len(buf) - len(self.sync) + 1)
        self._spec_rel = max(1, stop - pos)
        return False


class LineDecoder(StreamDecoder[R]):
    """ASCII lines terminated by LF (a CR before it is dropped).

    ``start`` lists the characters a line may begin with (empty: any). Within a line the
    frame starts at the LAST start character, so garbage before it is skipped even without a
    line break between garbage and frame. A line longer than ``max_line`` (with or without
    its LF) is garbage: it is skipped up to its LF, or up to the next start character, and
    the lines after it are still found. Subclasses implement :meth:`parse_line` (gets the
    line without the line ending; raises :class:`FrameError` for a bad one; returns None
    for a line that is valid but carries no record, counted as skipped).
    """

    start: bytes = b""
    max_line: int = 256

    @abstractmethod
    def parse_line(self, line: bytes) -> R | None:
        """Decode one line (no CR/LF)."""

    def _scan(self, buf: bytearray, pos: int) -> tuple[int, int, R | None]:
        n = len(buf)
        end = buf.find(b"\n", pos)
        if self.start:
            # the frame starts at the last start character before the line end
            limit = end if end >= 0 else n
            s = max(buf.rfind(bytes([c]), pos, limit) for c in self.start)
            if s < 0:
                return SKIP, (end + 1 if end >= 0 else n) - pos, None
            if s > pos:
                return SKIP, s - pos, None
        if end < 0:
            # an unterminated line longer than max_line cannot become a frame
            return (SKIP, n - pos, None) if n - pos > self.max_line else (NEED, 0, None)
        line_end = end + 1
        if end - pos > self.max_line:
            return SKIP, line_end - pos, None
        stop = end - 1 if end > pos and buf[end - 1] == 0x0D else end
        line = bytes(buf[pos:stop])
        try:
            rec = self.parse_line(line)
        except (FrameError, ValueError, IndexError, KeyError):
            return BAD, line_end - pos, None
        if rec is None:
            return SKIP, line_end - pos, None
        return OK, line_end - pos, rec
