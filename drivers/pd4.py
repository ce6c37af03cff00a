"""RDI PD4 / PD5 binary bottom-track records (header 0x7D): encode, decode, stream decoder.

Layout (serial-protocols.md), little-endian::

    0  0x7D                       1  0 = PD4, 1 = PD5
    2  u16 byte count (excl. checksum: 45 PD4, 86 PD5)
    4  u8  system config (bits 7-6 frame, 5 tilts, 4 3-beam, 2-0 frequency)
    5  int16 x4 bottom velocity X, Y, Z, error (mm/s, -32768 bad)
    13 u16 x4 beam range (cm, 0 bad)          21 u8 bottom status
    22 int16 x4 reference-layer velocity       30 u16 x2 reference layer start, end (dm)
    34 u8 reference status                     35 u8 x4 time of first ping h, min, s, 1/100
    39 u16 BIT                                 41 u16 sound speed (m/s)
    43 int16 temperature (0.01 C)
    PD5 only: 45 u8 salinity (ppt), 46 u16 depth (dm), 48 int16 pitch, 50 int16 roll
    (0.01 deg), 52 u16 heading (0.01 deg), 54 int32 x4 bottom distance made good E, N, U,
    error (dm), 70 int32 x4 water distance made good (dm)
    45 (PD4) / 86 (PD5) u16 checksum = byte sum mod 65536; 47 / 88 bytes in all.

Velocities are the INSTRUMENT's over the bottom (opposite sign to PD0).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from drivers.codec import BinaryFrameDecoder, FrameError
from drivers.rdi import check_len, checksum, quantise, quantise_velocity, velocity_from_raw

PD4_LEN, PD5_LEN = 47, 88
_PD4 = struct.Struct("<BBHB4h4HB4h2HB4BHHh")
_PD5_EXTRA = struct.Struct("<BHhhH4i4i")
assert _PD4.size == 45 and _PD5_EXTRA.size == 41


@dataclass(frozen=True)
class Pd4Record:
    """A PD4 record, or PD5 when the PD5-only fields are given (``pd5`` True).

    velocity_m_s: (X, Y, Z, error) of the instrument over the bottom, NaN bad. range_m:
    per-beam range, NaN = no bottom (0 on the wire). ref_velocity_m_s: water reference
    layer (instrument relative to the water), NaN bad. first_ping_time: (h, min, s, 1/100).
    PD5: depth_m, heading/pitch/roll_deg, bottom_dmg_m / water_dmg_m: distance made good
    (E, N, U, error) m, 0.1 m on the wire.
    """

    system_config: int
    velocity_m_s: tuple[float, float, float, float]
    range_m: tuple[float, float, float, float]
    bottom_status: int = 0
    ref_velocity_m_s: tuple[float, float, float, float] = (math.nan,) * 4
    ref_layer_m: tuple[float, float] = (0.0, 0.0)
    ref_status: int = 0
    first_ping_time: tuple[int, int, int, int] = (0, 0, 0, 0)
    bit: int = 0
    sound_speed_m_s: float = 1500.0
    temperature_c: float = 0.0
    pd5: bool = False
    salinity_ppt: float = 0.0
    depth_m: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    heading_deg: float = 0.0
    bottom_dmg_m: tuple[float, float, float, float] = (0.0,) * 4
    water_dmg_m: tuple[float, float, float, float] = (0.0,) * 4

    @property
    def frame(self) -> int:
        """Coordinate frame code (0 beam, 1 instrument, 2 ship, 3 earth)."""
        return (self.system_config >> 6) & 0b11


def _range_cm(r: float, name: str) -> int:
    return 0 if math.isnan(r) else quantise(r, 0.01, 1, 0xFFFF, name)


def encode(rec: Pd4Record) -> bytes:
    """47-byte PD4 or 88-byte PD5 record with checksum."""
    check_len(rec.velocity_m_s, 4, "velocity_m_s")
    check_len(rec.range_m, 4, "range_m")
    check_len(rec.ref_velocity_m_s, 4, "ref_velocity_m_s")
    n = PD5_LEN - 2 if rec.pd5 else PD4_LEN - 2
    try:
        body = _PD4.pack(
            0x7D, 1 if rec.pd5 else 0, n, rec.system_config,
            *(quantise_velocity(v, f"velocity_m_s[{i}]") for i, v in enumerate(rec.velocity_m_s)),
            *(_range_cm(r, f"range_m[{i}]") for i, r in enumerate(rec.range_m)),
            rec.bottom_status,
            *(quantise_velocity(v, f"ref_velocity_m_s[{i}]")
              for i, v in enumerate(rec.ref_velocity_m_s)),
            *(quantise(x, 0.1, 0, 65535, "ref_layer_m") for x in rec.ref_layer_m),
            rec.ref_status, *rec.first_ping_time, rec.bit,
            quantise(rec.sound_speed_m_s, 1.0, 0, 65535, "sound_speed_m_s"),
            quantise(rec.temperature_c, 0.01, -32767, 32767, "temperature_c"))
        if rec.pd5:
            body += _PD5_EXTRA.pack(
                quantise(rec.salinity_ppt, 1.0, 0, 255, "salinity_ppt"),
                quantise(rec.depth_m, 0.1, 0, 65535, "depth_m"),
                quantise(rec.pitch_deg, 0.01, -32767, 32767, "pitch_deg"),
                quantise(rec.roll_deg, 0.01, -32767, 32767, "roll_deg"),
                quantise(rec.heading_deg, 0.01, 0, 35999, "heading_deg"),
                *(quantise(x, 0.1, -2**31, 2**31 - 1, "bottom_dmg_m") for x in rec.bottom_dmg_m),
                *(quantise(x, 0.1, -2**31, 2**31 - 1, "water_dmg_m") for x in rec.water_dmg_m))
    except struct.error as exc:
        raise ValueError(f"PD4/PD5 field out of range: {exc}") from None
    return body + struct.pack("<H", checksum(body))


def frame_length(header: bytes) -> int | None:
    """47 for PD4, 88 for PD5, None if the 4-byte header is neither."""
    count = header[2] | (header[3] << 8)
    if header[1] == 0 and count == PD4_LEN - 2:
        return PD4_LEN
    if header[1] == 1 and count == PD5_LEN - 2:
        return PD5_LEN
    return None


def decode(frame: bytes) -> Pd4Record:
    """Decode one PD4/PD5 record (checksum included); FrameError if bad."""
    if len(frame) < 4 or frame[0] != 0x7D or frame_length(frame[:4]) != len(frame):
        raise FrameError("PD4/PD5: bad header or length")
    if checksum(memoryview(frame)[:-2]) != (frame[-2] | (frame[-1] << 8)):
        raise FrameError("PD4/PD5: checksum mismatch")
    u = _PD4.unpack_from(frame, 0)
    common = dict(
        system_config=u[3], velocity_m_s=tuple(velocity_from_raw(r) for r in u[4:8]),
        range_m=tuple(math.nan if r == 0 else r * 0.01 for r in u[8:12]), bottom_status=u[12],
        ref_velocity_m_s=tuple(velocity_from_raw(r) for r in u[13:17]),
        ref_layer_m=(u[17] * 0.1, u[18] * 0.1), ref_status=u[19],
        first_ping_time=tuple(u[20:24]), bit=u[24], sound_speed_m_s=float(u[25]),
        temperature_c=u[26] * 0.01)
    if frame[1] == 0:
        return Pd4Record(**common)
    x = _PD5_EXTRA.unpack_from(frame, 45)
    return Pd4Record(**common, pd5=True, salinity_ppt=float(x[0]), depth_m=x[1] * 0.1,
                     pitch_deg=x[2] * 0.01, roll_deg=x[3] * 0.01, heading_deg=x[4] * 0.01,
                     bottom_dmg_m=tuple(v * 0.1 for v in x[5:9]),
                     water_dmg_m=tuple(v * 0.1 for v in x[9:13]))


class Pd4Decoder(BinaryFrameDecoder[Pd4Record]):
    """Incremental PD4/PD5 decoder (both may be interleaved in one stream)."""

    sync = b"\x7d"
    header_len = 4

    def frame_length(self, header: bytes) -> int | None:
        return frame_length(header)

    def parse(self, frame: bytes) -> Pd4Record:
        return decode(frame)
