"""PrecisionNav TCM2 electronic compass output words: sans-IO codec.

Source: serial-protocols.md.  Standard output word (``sdo=t``), one per sample::

    $C<heading>P<pitch>R<roll>X<Bx>Y<By>Z<Bz>T<temp>E<err>*hh CR LF

e.g. ``$C328.3P28.4R-12.4X55.11Y12.33Z-18.43T22.3E001*hh``.  Disabled fields are omitted
(field order is fixed).  ``hh`` is the NMEA XOR of the bytes between ``$`` and ``*``
(:mod:`drivers.nmea`).  Units and formats written here: heading 0..359.9 deg (1 decimal),
pitch and roll deg (1 decimal), magnetometer components in micro-tesla (2 decimals),
temperature deg C (1 decimal), error ``E`` + 3 hex digits, a bit mask:

* 0x001 magnetic distortion (field magnitude or dip off the calibrated field)
* 0x002 inclinometer out of range
* 0x004 magnetometer out of range

NMEA mode (``sdo=n``) word: ``$HCHDM,<heading>,M*hh`` (magnetic heading, 1 decimal).

The magnetometer axes are the instrument's (mounted on Phoenix as body forward/starboard/
down, see :mod:`drivers.tcm2_device`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from drivers.codec import LineDecoder
from drivers.nmea import frame_sentence, parse_sentence

ERR_DISTORTION = 0x001
ERR_INCLINOMETER = 0x002
ERR_MAGNETOMETER = 0x004
ERROR_BITS = ERR_DISTORTION | ERR_INCLINOMETER | ERR_MAGNETOMETER

_NUM1 = r"(-?\d{1,4}\.\d)"
_NUM2 = r"(-?\d{1,4}\.\d{2})"
_WORD = re.compile(
    rf"C{_NUM1}|P{_NUM1}|R{_NUM1}|X{_NUM2}|Y{_NUM2}|Z{_NUM2}|T{_NUM1}|E([0-9A-Fa-f]{{3}})")
FIELD_NAMES = ("heading_deg", "pitch_deg", "roll_deg", "bx_ut", "by_ut", "bz_ut",
           "temperature_c", "error")
_LETTERS = "CPRXYZTE"
_HDM = re.compile(r"HCHDM,(\d{1,3}\.\d),M")


@dataclass(frozen=True)
class Tcm2Word:
    """One TCM2 output word; a field is None when disabled (omitted on the wire).

    heading_deg: magnetic heading, deg [0, 360); pitch_deg/roll_deg: deg, bow-up and
    starboard-down positive; bx/by/bz_ut: magnetic field in instrument axes, micro-tesla;
    temperature_c: deg C; error: bit mask of ERR_* flags.  nmea is True for ``$HCHDM``.
    """

    heading_deg: float | None = None
    pitch_deg: float | None = None
    roll_deg: float | None = None
    bx_ut: float | None = None
    by_ut: float | None = None
    bz_ut: float | None = None
    temperature_c: float | None = None
    error: int | None = None
    nmea: bool = False

    @property
    def distortion(self) -> bool:
        return bool((self.error or 0) & ERR_DISTORTION)

    @property
    def inclinometer_out_of_range(self) -> bool:
        return bool((self.error or 0) & ERR_INCLINOMETER)

    @property
    def magnetometer_out_of_range(self) -> bool:
        return bool((self.error or 0) & ERR_MAGNETOMETER)


def _fmt(letter: str, value: float | int) -> str:
    if letter == "E":
        if not 0 <= int(value) <= 0xFFF:
            raise ValueError(f"error={value!r}: must be in [0, 0xFFF]")
        return f"E{int(value):03X}"
    digits = 2 if letter in "XYZ" else 1
    text = f"{value:.{digits}f}"
    if text.startswith("-") and float(text) == 0.0:
        text = text[1:]
    if len(text.lstrip("-").split(".")[0]) > 4:
        raise ValueError(f"{letter} field {value!r} does not fit 4 integer digits")
    return letter + text


def encode(word: Tcm2Word) -> bytes:
    """The wire bytes of one word (standard or, if word.nmea, NMEA HDM)."""
    if word.nmea:
        if word.heading_deg is None:
            raise ValueError("NMEA HDM word needs heading_deg")
        return frame_sentence(f"HCHDM,{word.heading_deg % 360.0:.1f},M")
    parts = []
    for letter, name in zip(_LETTERS, FIELD_NAMES, strict=True):
        value = getattr(word, name)
        if value is None:
            continue
        if name == "heading_deg":
            value = round(value % 360.0, 1) % 360.0
        parts.append(_fmt(letter, value))
    if not parts:
        raise ValueError("TCM2 word with every field disabled")
    return frame_sentence("".join(parts))


def decode(sentence: bytes) -> Tcm2Word:
    """Parse one word (``$...*hh`` with optional CR LF); ValueError if malformed."""
    payload = parse_sentence(sentence).decode("ascii")
    m = _HDM.fullmatch(payload)
    if m:
        return Tcm2Word(heading_deg=float(m.group(1)), nmea=True)
    values: dict[str, float | int] = {}
    pos, last = 0, -1
    for m in _WORD.finditer(payload):
        if m.start() != pos:
            break
        idx = m.lastindex - 1  # one group per alternative: the field that matched
        if idx <= last:
            raise ValueError(f"TCM2 field {_LETTERS[idx]} out of order in {payload!r}")
        last = idx
        g = m.group(idx + 1)
        values[FIELD_NAMES[idx]] = int(g, 16) if idx == 7 else float(g)
        pos = m.end()
    if pos != len(payload) or not values:
        raise ValueError(f"TCM2 word {payload!r} does not parse as C/P/R/X/Y/Z/T/E fields")
    return Tcm2Word(**values)  # type: ignore[arg-type]


class Tcm2Decoder(LineDecoder[Tcm2Word]):
    """Incremental decoder of TCM2 words (standard and NMEA HDM) from arbitrary chunks.

    A word starts at the last ``$`` before its LF; lines without ``$`` (command replies
    such as ``:`` or ``sp=8``) are skipped bytes, not bad frames.
    """

    start = b"$"
    max_line = 96

    def parse_line(self, line: bytes) -> Tcm2Word | None:
        return decode(line)  # ValueError: a bad frame (counted by the base class)
