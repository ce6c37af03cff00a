"""Depth cell, leak detector and battery monitor: the project's serial framing (sans-IO codec).

No manual exists for Phoenix's depth cell, leak detectors or battery monitor (they were read
through A/D channels).  The project gives each a one-line ASCII sentence with the NMEA
framing of :mod:`drivers.nmea` (``$payload*hh`` CR LF, ``hh`` = XOR of the payload bytes):

========= ======================= ============================================ ==========
device    sentence                fields                                       default
========= ======================= ============================================ ==========
depth     ``$PDEP,<d>,<s>*hh``    d depth of the cell below the surface, m,    10 Hz
                                  3 decimals (may be slightly negative at the
                                  surface); s status ``A`` valid / ``V`` over
                                  range (d is then the full-scale value)
leak      ``$PLEAK,<f>,<n>*hh``   f 1 = water detected, 0 = dry; n the         1 Hz
                                  number of wet probes (0..9)
battery   ``$PBAT,<v>*hh``        v main battery bus voltage, V, 2 decimals    1 Hz
========= ======================= ============================================ ==========

Command replies of these devices (see :mod:`drivers.aux_device`) are ``OK``/``ERR ...``
lines without ``$``, so a stream decoder skips them as non-sentence bytes.
"""

from __future__ import annotations

from dataclasses import dataclass

from drivers.codec import LineDecoder
from drivers.fields import number_field
from drivers.nmea import frame_sentence, parse_sentence


@dataclass(frozen=True)
class DepthReading:
    """Depth cell sample: depth_m below the surface (m, positive down); valid False = over range."""

    depth_m: float
    valid: bool = True


@dataclass(frozen=True)
class LeakReading:
    """Leak detector sample: leak True when any probe is wet; wet_probes how many (0..9)."""

    leak: bool
    wet_probes: int = 0


@dataclass(frozen=True)
class BatteryReading:
    """Battery monitor sample: bus voltage, V."""

    volts: float


AuxReading = DepthReading | LeakReading | BatteryReading


def encode(reading: AuxReading) -> bytes:
    """Wire bytes of one reading (see the module table)."""
    if isinstance(reading, DepthReading):
        return frame_sentence(f"PDEP,{reading.depth_m:.3f},{'A' if reading.valid else 'V'}")
    if isinstance(reading, LeakReading):
        if not 0 <= reading.wet_probes <= 9:
            raise ValueError(f"wet_probes={reading.wet_probes!r}: must be in [0, 9]")
        return frame_sentence(f"PLEAK,{int(reading.leak)},{reading.wet_probes}")
    if isinstance(reading, BatteryReading):
        if not 0.0 <= reading.volts < 1000.0:
            raise ValueError(f"volts={reading.volts!r}: must be in [0, 1000)")
        return frame_sentence(f"PBAT,{reading.volts:.2f}")
    raise ValueError(f"not an aux reading: {reading!r}")


def decode(sentence: bytes) -> AuxReading:
    """Parse one aux sentence; ValueError if framing, checksum or fields are wrong."""
    fields = parse_sentence(sentence).decode("ascii").split(",")
    tag = fields[0]
    if tag == "PDEP" and len(fields) == 3 and fields[2] in ("A", "V"):
        return DepthReading(number_field(fields[1], "depth", 1e6), fields[2] == "A")
    if tag == "PLEAK" and len(fields) == 3 and fields[1] in ("0", "1") and fields[2] in \
            tuple("0123456789"):
        return LeakReading(fields[1] == "1", int(fields[2]))
    if tag == "PBAT" and len(fields) == 2:
        volts = number_field(fields[1], "battery", 1e6)
        if volts < 0:
            raise ValueError(f"battery field {fields[1]!r} is negative")
        return BatteryReading(volts)
    raise ValueError(f"unknown aux sentence {','.join(fields)[:40]!r}")


class AuxDecoder(LineDecoder[AuxReading]):
    """Incremental decoder of the aux sentences (all three kinds; one port may carry any).

    A sentence starts at the last ``$`` before its LF; ``OK``/``ERR`` reply lines are
    skipped bytes.
    """

    start = b"$"
    max_line = 64

    def parse_line(self, line: bytes) -> AuxReading | None:
        return decode(line)  # ValueError: a bad frame (counted by the base class)
