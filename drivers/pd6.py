"""RDI PD6 ASCII output: one ensemble is a group of CR LF lines (serial-protocols.md)::

    :SA,+PP.PP,+RR.RR,HHH.HH                          pitch, roll, heading (deg)
    :TS,YYMMDDHHmmsshh,SS.S,+TT.T,DDDD.D,CCCC.C,BBB   time, salinity, temp C, depth m,
                                                      sound speed m/s, BIT
    :WI / :BI,+XXXXX,+YYYYY,+ZZZZZ,+EEEEE,S           instrument frame mm/s
    :WS / :BS,+TTTTT,+LLLLL,+NNNNN,S                  ship (transverse, longitudinal, normal)
    :WE / :BE,+EEEEE,+NNNNN,+UUUUU,S                  earth
    :WD / :BD,+EEEEEEEE.EE,+NNNNNNNN.NN,+UUUUUUUU.UU,DDDD.DD,TTT.TT
                                                      distance made good m, range to bottom
                                                      m, s since last good velocity

S is A (good) or V (bad); a missing velocity is -32768. Velocities are the INSTRUMENT's
over the bottom (B lines) or through the water (W lines), same sign as PD4. The line
decoder checks each line's field count and numeric syntax (PD6 has no checksum, so a
corrupted digit cannot be detected). :class:`Pd6Assembler` groups lines into ensembles.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from drivers.codec import FrameError, LineDecoder
from drivers.rdi import quantise_velocity, velocity_from_raw

_INT = r"[+-]?\d{1,5}"
_FLOAT = r"[+-]?\s*\d+\.\d+"
_PATTERNS = {
    b"SA": re.compile(rf"^:SA,({_FLOAT}),({_FLOAT}),({_FLOAT})$".encode()),
    b"TS": re.compile(rf"^:TS,(\d{{14}}),({_FLOAT}),({_FLOAT}),({_FLOAT}),({_FLOAT}),"
                      rf"(\d{{1,3}})$".encode()),
    b"WI": re.compile(rf"^:WI,({_INT}),({_INT}),({_INT}),({_INT}),([AV])$".encode()),
    b"BI": re.compile(rf"^:BI,({_INT}),({_INT}),({_INT}),({_INT}),([AV])$".encode()),
    b"WS": re.compile(rf"^:WS,({_INT}),({_INT}),({_INT}),([AV])$".encode()),
    b"BS": re.compile(rf"^:BS,({_INT}),({_INT}),({_INT}),([AV])$".encode()),
    b"WE": re.compile(rf"^:WE,({_INT}),({_INT}),({_INT}),([AV])$".encode()),
    b"BE": re.compile(rf"^:BE,({_INT}),({_INT}),({_INT}),([AV])$".encode()),
    b"WD": re.compile(rf"^:WD,({_FLOAT}),({_FLOAT}),({_FLOAT}),({_FLOAT}),({_FLOAT})$"
                      .encode()),
    b"BD": re.compile(rf"^:BD,({_FLOAT}),({_FLOAT}),({_FLOAT}),({_FLOAT}),({_FLOAT})$"
                      .encode()),
}
LINE_ORDER = ("SA", "TS", "WI", "BI", "WS", "BS", "WE", "BE", "WD", "BD")


@dataclass(frozen=True)
class Pd6Line:
    """One PD6 line. kind: 'SA', 'TS', 'BI' ...; values: the numbers in SI units
    (velocities m/s with NaN for -32768, angles deg, distances m, time s); good: the
    A/V flag (True for lines without one); time: 'YYMMDDHHmmsshh' for TS lines."""

    kind: str
    values: tuple[float, ...]
    good: bool = True
    time: str = ""


def _num(b: bytes) -> float:
    return float(b.replace(b" ", b""))


def parse_line(line: bytes) -> Pd6Line:
    """Decode one PD6 line without CR LF; FrameError if malformed."""
    if len(line) < 4 or line[:1] != b":":
        raise FrameError(f"PD6: not a PD6 line: {line[:20]!r}")
    kind = line[1:3]
    pat = _PATTERNS.get(kind)
    if pat is None:
        raise FrameError(f"PD6: unknown line type {kind!r}")
    m = pat.match(line)
    if m is None:
        raise FrameError(f"PD6: malformed {kind.decode()} line {line[:60]!r}")
    g = m.groups()
    k = kind.decode()
    if k == "SA":
        return Pd6Line(k, tuple(_num(x) for x in g))
    if k == "TS":
        return Pd6Line(k, tuple(_num(x) for x in g[1:]), time=g[0].decode())
    if k[1] in "ISE":
        raw = [int(x) for x in g[:-1]]
        if any(not -32768 <= r <= 32767 for r in raw):
            raise FrameError(f"PD6: velocity out of int16 in {line[:60]!r}")
        return Pd6Line(k, tuple(velocity_from_raw(r) for r in raw), good=g[-1] == b"A")
    return Pd6Line(k, tuple(_num(x) for x in g))


def _v(v: float, name: str) -> str:
    return f"{quantise_velocity(v, name):+06d}"


def format_line(line: Pd6Line) -> bytes:
    """One PD6 line with CR LF (inverse of :func:`parse_line` within the fields' digits)."""
    k, v = line.kind, line.values
    flag = "A" if line.good else "V"
    if k == "SA":
        text = f":SA,{v[0]:+06.2f},{v[1]:+06.2f},{v[2]:06.2f}"
    elif k == "TS":
        if not re.fullmatch(r"\d{14}", line.time):
            raise ValueError(f"PD6 TS time must be 14 digits YYMMDDHHmmsshh, got {line.time!r}")
        text = (f":TS,{line.time},{v[0]:04.1f},{v[1]:+05.1f},{v[2]:06.1f},{v[3]:06.1f},"
                f"{int(v[4]):03d}")
    elif k in ("WI", "BI"):
        text = f":{k}," + ",".join(_v(x, k) for x in v[:4]) + f",{flag}"
    elif k in ("WS", "BS", "WE", "BE"):
        text = f":{k}," + ",".join(_v(x, k) for x in v[:3]) + f",{flag}"
    elif k in ("WD", "BD"):
        text = f":{k},{v[0]:+012.2f},{v[1]:+012.2f},{v[2]:+012.2f},{v[3]:07.2f},{v[4]:06.2f}"
    else:
        raise ValueError(f"PD6: unknown line type {k!r}")
    for x in v:
        if not (math.isfinite(x) or (math.isnan(x) and k[1:] in "ISE")):
            raise ValueError(f"PD6 {k}: value {x} not representable")
    return text.encode("ascii") + b"\r\n"


class Pd6Decoder(LineDecoder[Pd6Line]):
    """Incremental PD6 line decoder (lines start with ':')."""

    start = b":"
    max_line = 80

    def parse_line(self, line: bytes) -> Pd6Line:
        return parse_line(line)


@dataclass
class Pd6Assembler:
    """Groups PD6 lines into ensembles: an ensemble is complete at its :BD line.

    ``add(line)`` returns the finished ensemble (dict kind -> Pd6Line) or None.
    """

    _current: dict[str, Pd6Line] = field(default_factory=dict)

    def add(self, line: Pd6Line) -> dict[str, Pd6Line] | None:
        if line.kind == "SA" and self._current:
            self._current = {}
        self._current[line.kind] = line
        if line.kind == "BD":
            done, self._current = self._current, {}
            return done
        return None
