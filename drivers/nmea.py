"""NMEA-0183 style sentence framing shared by the TCM2 compass and the auxiliary sensors.

A sentence is ``$<payload>*hh`` followed by CR LF, where ``hh`` is the XOR of every payload
byte (the bytes strictly between ``$`` and ``*``) written as two upper-case hex digits
(readers here insist on upper case, so a flipped case bit is a bad frame, not a twin).
The payload is printable ASCII without ``$`` or ``*``.
"""

from __future__ import annotations

from functools import reduce
from operator import xor

_HEX = b"0123456789ABCDEF"
_PAYLOAD_OK = bytes(b for b in range(0x20, 0x7F) if b not in b"$*")
"""The bytes a sentence payload may hold (printable ASCII but ``$`` and ``*``)."""


def xor_checksum(payload: bytes) -> int:
    """XOR of all bytes of payload (NMEA checksum), 0..255."""
    return reduce(xor, payload, 0)


def frame_sentence(payload: str | bytes) -> bytes:
    """``$payload*hh\\r\\n``; ValueError if the payload holds ``$``, ``*`` or non-printables."""
    raw = payload.encode("ascii") if isinstance(payload, str) else bytes(payload)
    if raw.translate(None, _PAYLOAD_OK):  # a byte that is not printable or is '$' or '*'
        raise ValueError(f"sentence payload {raw!r} must be printable ASCII without '$' or '*'")
    return b"$" + raw + b"*%02X\r\n" % xor_checksum(raw)


def parse_sentence(line: bytes) -> bytes:
    """Payload of one sentence (``$...*hh`` with optional CR/LF); ValueError if malformed.

    The error message says whether framing or the checksum failed.
    """
    body = line.rstrip(b"\r\n")
    if len(body) < 4 or body[:1] != b"$" or body[-3:-2] != b"*":
        raise ValueError(f"not a $...*hh sentence: {bytes(line[:40])!r}")
    payload, hh = body[1:-3], body[-2:]
    if any(c not in _HEX for c in hh):
        raise ValueError(f"sentence checksum {hh!r} is not two upper-case hex digits")
    if payload.translate(None, _PAYLOAD_OK):
        raise ValueError("sentence payload holds a non-printable, '$' or '*'")
    want, got = int(hh, 16), xor_checksum(payload)
    if want != got:
        raise ValueError(f"sentence checksum {want:02X} != computed {got:02X}")
    return bytes(payload)
