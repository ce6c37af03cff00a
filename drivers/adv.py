"""SonTek ADVOcean real-time output: sans-IO codec for the binary sample records and ASCII lines.

Sources: serial-protocols.md (SonTek ADVField/Hydra operation manual, 2001, whose binary
real-time format it says is common to its ADV models; no ADVOcean manual was found) and the
0x85 offsets used by the public R package oce (``read.adv.sontek.serial``).

Binary sample records (all multi-byte fields little-endian)
-----------------------------------------------------------
====== ==== ===============================================================================
offset size field
====== ==== ===============================================================================
0      1    record ID: 0x83 (compass), 0x85 (temperature + pressure), 0x87 (both)
1      1    record length in bytes, ID and checksum included: 24, 22, 28
2      2    sample number, uint16 (wraps at 65536)
4      6    velocity X, Y, Z, int16, 0.1 mm/s (see *velocity scale*)
10     3    signal amplitude per receiver, uint8 counts
13     3    correlation per receiver, uint8 percent
16     6    0x83/0x87: heading, pitch, roll, int16, 0.1 deg
16/22  2    0x85/0x87: temperature, int16, 0.01 deg C
18/24  2    0x85/0x87: pressure, uint16 counts
L-2    2    checksum = (0xA596 + sum of bytes [0, L-2)) & 0xFFFF
====== ==== ===============================================================================

The byte sum is the manual's checksum (oce also carries a 16-bit-word variant that disagrees
with the manual; we follow the manual).  The 0x87 field order (compass block, then
temperature, then pressure) is the project's reading of "compass plus temperature and
pressure": the manual excerpt gives only its length.

Project choices where no manual was found
-----------------------------------------
* Velocity scale: 0.1 mm/s per count (the ADVOcean's 0.01 cm/s resolution) for velocity
  ranges up to 200 cm/s.  An int16 at 0.1 mm/s cannot hold +/-500 cm/s, so in the 500 cm/s
  range the unit is 1 mm/s (:func:`velocity_scale_for_range`).  A decoder must be told the
  scale (the host driver knows the range it configured).
* Pressure: 1 count = 0.01 dbar gauge (no calibration header exists in real-time output).
* Clipping flag: a velocity component saturated at the configured range is written as
  exactly +/-range and its correlation byte as 0 % (:data:`CLIP_CORRELATION`); ADV data
  screening customarily rejects samples below 70 % correlation, so readers drop them.
* ASCII output: one line per sample, fields separated by one TAB, line ends CR LF::

      sample  Vx  Vy  Vz  A1  A2  A3  C1  C2  C3  [H  P  R]  [T  P]

  velocities in cm/s with 2 decimals (0.01 cm/s, the instrument's resolution), amplitudes,
  correlations %, heading/pitch/roll deg with 1 decimal, temperature deg C with 2 decimals,
  pressure counts.  The optional block matches the binary record ID and is told apart by the
  field count: 12 (0x85: temperature, pressure), 13 (0x83: compass), 15 (0x87: both).  ASCII
  lines carry no checksum: a line is good when it has one of these field counts and every
  field parses in range.

Velocities are those of the water relative to the probe, in the probe's X/Y/Z axes (on
Phoenix the probe axes are the vehicle's body axes forward/starboard/down).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from drivers.codec import BinaryFrameDecoder, LineDecoder, StreamDecoder
from drivers.fields import number_field

ID_COMPASS = 0x83
ID_TEMP_PRESSURE = 0x85
ID_ALL = 0x87
RECORD_LENGTHS: dict[int, int] = {ID_COMPASS: 24, ID_TEMP_PRESSURE: 22, ID_ALL: 28}
CHECKSUM_SEED = 0xA596
CLIP_CORRELATION = 0
VELOCITY_RANGES_CM_S: tuple[int, ...] = (5, 20, 50, 200, 500)
PRESSURE_DBAR_PER_COUNT = 0.01

_HEAD = struct.Struct("<BBH3h3B3B")  # id, length, sample, vel x3, amp x3, corr x3 (16 bytes)
_COMPASS = struct.Struct("<3h")
_TP = struct.Struct("<hH")
_CK = struct.Struct("<H")

_ASCII_COUNTS = {12: ID_TEMP_PRESSURE, 13: ID_COMPASS, 15: ID_ALL}


def velocity_scale_for_range(range_cm_s: int) -> float:
    """Velocity quantum in m/s per count for a velocity range in cm/s (see module docstring)."""
    if range_cm_s not in VELOCITY_RANGES_CM_S:
        raise ValueError(f"velocity range {range_cm_s!r} cm/s: must be one of "
                         f"{VELOCITY_RANGES_CM_S}")
    return 1e-3 if range_cm_s > 200 else 1e-4


def checksum(data: bytes) -> int:
    """SonTek record checksum: (0xA596 + byte sum) & 0xFFFF."""
    return (CHECKSUM_SEED + sum(data)) & 0xFFFF


@dataclass(frozen=True)
class AdvSample:
    """One ADV sample.

    velocity_m_s: water velocity relative to the probe, probe X/Y/Z, m/s.
    amplitude: signal amplitude per receiver, counts. correlation: per receiver, percent.
    heading/pitch/roll in deg (None without compass); temperature_c in deg C and
    pressure_counts (None without those sensors).  record_id is the binary ID the sample
    was (or would be) written with; it also selects the ASCII optional fields.
    """

    sample_number: int
    velocity_m_s: tuple[float, float, float]
    amplitude: tuple[int, int, int]
    correlation: tuple[int, int, int]
    record_id: int = ID_TEMP_PRESSURE
    heading_deg: float | None = None
    pitch_deg: float | None = None
    roll_deg: float | None = None
    temperature_c: float | None = None
    pressure_counts: int | None = None

    @property
    def has_compass(self) -> bool:
        return self.record_id in (ID_COMPASS, ID_ALL)

    @property
    def has_temp_pressure(self) -> bool:
        return self.record_id in (ID_TEMP_PRESSURE, ID_ALL)

    @property
    def clipped(self) -> tuple[bool, bool, bool]:
        """Per axis: the instrument flagged the component as saturated at the range."""
        c = self.correlation
        return (c[0] == CLIP_CORRELATION, c[1] == CLIP_CORRELATION, c[2] == CLIP_CORRELATION)


def _quant(value: float, scale: float, lo: int, hi: int, name: str) -> int:
    q = round(value / scale)
    if not lo <= q <= hi:
        raise ValueError(f"{name}={value!r} does not fit its field (quantum {scale}, [{lo}, {hi}])")
    return q


def _check_record_id(record_id: int) -> None:
    if record_id not in RECORD_LENGTHS:
        raise ValueError(f"record_id 0x{record_id:02X}: must be 0x83, 0x85 or 0x87")


def _bytes3(values: tuple[int, int, int], name: str) -> tuple[int, int, int]:
    if len(values) != 3 or any(not 0 <= int(v) <= 255 for v in values):
        raise ValueError(f"{name}={values!r}: need three values in [0, 255]")
    return (int(values[0]), int(values[1]), int(values[2]))


def _require(value: float | int | None, name: str, record_id: int) -> float:
    if value is None:
        raise ValueError(f"{name} is required for record 0x{record_id:02X}")
    return value


def encode_binary(sample: AdvSample, velocity_scale: float = 1e-4) -> bytes:
    """Binary record for a sample (ID from sample.record_id); ValueError if a field overflows."""
    rid = sample.record_id
    _check_record_id(rid)
    vel = [_quant(v, velocity_scale, -32768, 32767, "velocity") for v in sample.velocity_m_s]
    if len(vel) != 3:
        raise ValueError("velocity_m_s: need three components")
    if not 0 <= sample.sample_number <= 0xFFFF:
        raise ValueError(f"sample_number={sample.sample_number!r}: must be in [0, 65535]")
    body = _HEAD.pack(rid, RECORD_LENGTHS[rid], sample.sample_number, *vel,
                      *_bytes3(sample.amplitude, "amplitude"),
                      *_bytes3(sample.correlation, "correlation"))
    if sample.has_compass:
        body += _COMPASS.pack(
            _quant(_require(sample.heading_deg, "heading_deg", rid), 0.1, -32768, 32767, "heading"),
            _quant(_require(sample.pitch_deg, "pitch_deg", rid), 0.1, -32768, 32767, "pitch"),
            _quant(_require(sample.roll_deg, "roll_deg", rid), 0.1, -32768, 32767, "roll"))
    if sample.has_temp_pressure:
        pc = int(_require(sample.pressure_counts, "pressure_counts", rid))
        if not 0 <= pc <= 0xFFFF:
            raise ValueError(f"pressure_counts={pc!r}: must be in [0, 65535]")
        body += _TP.pack(
            _quant(_require(sample.temperature_c, "temperature_c", rid), 0.01, -32768, 32767,
                   "temperature"), pc)
    return body + _CK.pack(checksum(body))


def decode_binary(frame: bytes, velocity_scale: float = 1e-4) -> AdvSample:
    """Parse one complete binary record; ValueError on a bad ID, length or checksum."""
    if len(frame) < 2:
        raise ValueError("ADV record shorter than its 2-byte header")
    rid = frame[0]
    _check_record_id(rid)
    n = RECORD_LENGTHS[rid]
    if frame[1] != n or len(frame) != n:
        raise ValueError(f"ADV record 0x{rid:02X}: length byte {frame[1]}, {len(frame)} bytes, "
                         f"expected {n}")
    (want,) = _CK.unpack_from(frame, n - 2)
    got = checksum(frame[: n - 2])
    if want != got:
        raise ValueError(f"ADV record checksum 0x{want:04X} != computed 0x{got:04X}")
    _, _, number, vx, vy, vz, a1, a2, a3, c1, c2, c3 = _HEAD.unpack_from(frame, 0)
    off = _HEAD.size
    hdg = pit = rol = temp = None
    pres = None
    if rid in (ID_COMPASS, ID_ALL):
        h, p, r = _COMPASS.unpack_from(frame, off)
        hdg, pit, rol = h * 0.1, p * 0.1, r * 0.1
        off += _COMPASS.size
    if rid in (ID_TEMP_PRESSURE, ID_ALL):
        t, pres = _TP.unpack_from(frame, off)
        temp = t * 0.01
    return AdvSample(number, (vx * velocity_scale, vy * velocity_scale, vz * velocity_scale),
                     (a1, a2, a3), (c1, c2, c3), rid, hdg, pit, rol, temp, pres)


def encode_ascii(sample: AdvSample) -> bytes:
    """One ASCII output line (CR LF terminated) for a sample."""
    _check_record_id(sample.record_id)
    fields = [str(sample.sample_number)]
    fields += [f"{v * 100.0:.2f}" for v in sample.velocity_m_s]
    fields += [str(int(a)) for a in _bytes3(sample.amplitude, "amplitude")]
    fields += [str(int(c)) for c in _bytes3(sample.correlation, "correlation")]
    rid = sample.record_id
    if sample.has_compass:
        fields += [f"{_require(v, n, rid):.1f}" for v, n in (
            (sample.heading_deg, "heading_deg"), (sample.pitch_deg, "pitch_deg"),
            (sample.roll_deg, "roll_deg"))]
    if sample.has_temp_pressure:
        fields += [f"{_require(sample.temperature_c, 'temperature_c', rid):.2f}",
                   str(int(_require(sample.pressure_counts, "pressure_counts", rid)))]
    return ("\t".join(fields) + "\r\n").encode("ascii")


def _int_field(text: str, lo: int, hi: int) -> int:
    if not text.isdigit():
        raise ValueError(f"ADV ASCII field {text!r} is not an unsigned integer")
    v = int(text)
    if not lo <= v <= hi:
        raise ValueError(f"ADV ASCII field {text!r} outside [{lo}, {hi}]")
    return v


def _float_field(text: str) -> float:
    return number_field(text, "ADV ASCII", 1e5)


def decode_ascii(line: bytes) -> AdvSample:
    """Parse one ASCII line (terminator optional); ValueError when malformed."""
    try:
        text = line.decode("ascii").rstrip("\r\n")
    except UnicodeDecodeError:
        raise ValueError("ADV ASCII line has non-ASCII bytes") from None
    fields = text.split("\t")
    if len(fields) not in _ASCII_COUNTS:
        raise ValueError(f"ADV ASCII line has {len(fields)} fields, expected 12, 13 or 15")
    rid = _ASCII_COUNTS[len(fields)]
    compass, tp = rid in (ID_COMPASS, ID_ALL), rid in (ID_TEMP_PRESSURE, ID_ALL)
    number = _int_field(fields[0], 0, 0xFFFF)
    vel = tuple(_float_field(f) / 100.0 for f in fields[1:4])
    amp = tuple(_int_field(f, 0, 255) for f in fields[4:7])
    cor = tuple(_int_field(f, 0, 255) for f in fields[7:10])
    rest = fields[10:]
    hdg = pit = rol = temp = None
    pres = None
    if compass:
        hdg, pit, rol = (_float_field(f) for f in rest[:3])
        rest = rest[3:]
    if tp:
        temp = _float_field(rest[0])
        pres = _int_field(rest[1], 0, 0xFFFF)
    return AdvSample(number, vel, amp, cor, rid, hdg, pit, rol, temp, pres)  # type: ignore[arg-type]


class AdvDecoder(BinaryFrameDecoder[AdvSample]):
    """Incremental decoder of binary ADV records (0x83, 0x85, 0x87) from arbitrary chunks.

    velocity_scale: m/s per velocity count (:func:`velocity_scale_for_range` of the range the
    instrument was set to).  A frame starts at an ID byte followed by that ID's length byte;
    a bad checksum counts a bad frame and the search resumes one byte later.
    """

    sync = b""  # three record IDs: frame_length() rejects every other header
    header_len = 2

    def __init__(self, velocity_scale: float = 1e-4) -> None:
        super().__init__()
        if not velocity_scale > 0:
            raise ValueError(f"velocity_scale={velocity_scale!r}: must be > 0")
        self.velocity_scale = velocity_scale

    def frame_length(self, header: bytes) -> int | None:
        n = RECORD_LENGTHS.get(header[0])
        return n if n is not None and header[1] == n else None

    def parse(self, frame: bytes) -> AdvSample:
        return decode_binary(frame, self.velocity_scale)  # ValueError: a bad frame


class AdvAsciiDecoder(LineDecoder[AdvSample]):
    """Incremental decoder of ADV ASCII lines.

    The lines have no start marker and no checksum: garbage on the same line as a sample
    spoils that line (a bad frame, or, if the garbage is digits, a wrong sample number);
    every line after the next LF is read again.
    """

    start = b""
    max_line = 160

    def parse_line(self, line: bytes) -> AdvSample | None:
        return decode_ascii(line) if line else None  # ValueError: a bad frame


def make_decoder(out_format: str, velocity_range_cm_s: int) -> StreamDecoder[AdvSample]:
    """The stream decoder for an ``OutFormat`` ('BINARY' or 'ASCII') and velocity range."""
    fmt = out_format.upper()
    if fmt == "BINARY":
        return AdvDecoder(velocity_scale_for_range(velocity_range_cm_s))
    if fmt == "ASCII":
        velocity_scale_for_range(velocity_range_cm_s)
        return AdvAsciiDecoder()
    raise ValueError(f"out_format={out_format!r}: must be 'BINARY' or 'ASCII'")
