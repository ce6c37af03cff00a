"""RDI PD0 binary ensembles (WorkHorse Navigator): encode, decode, incremental decoder.

Layout (serial-protocols.md; WorkHorse output-format chapter), little-endian::

    0  0x7F 0x7F          header ID, data source ID
    2  u16 nbytes         ensemble start up to (not including) the checksum
    4  u8  spare = 0
    5  u8  N              number of data types
    6  u16 x N            offset of each data type from the ensemble start
    .. data types         fixed leader (ID 0x0000, 59 B), variable leader (0x0080, 65 B),
                          bottom track (0x0600, 85 B on the Navigator: 81 + 4 reserved)
    nbytes-2  u16 = 0     reserved, counted inside nbytes
    nbytes    u16         checksum = sum of bytes [0, nbytes) mod 65536

The encoder writes exactly those three data types (no water profile: the Navigator on
Phoenix bottom-tracks). The decoder follows the offsets table, so it also accepts
ensembles with other data types (velocity profile, correlation ...), whose IDs it lists in
:attr:`Pd0Ensemble.other_types`, and the 46-byte variable leader of older firmware.

Records carry measured quantities in SI units (m/s, m, deg, deg C, Pa) and configuration
fields as the instrument's integers. :class:`FixedLeader` is frozen (the decoder shares one
instance between ensembles with the same configuration bytes); the per-ensemble records are
plain dataclasses because building a frozen one costs ~10x more (bench/bench_pd0.py).
Bad values: velocity NaN <-> -32768, range NaN <-> 0.
Velocities are those of the BOTTOM relative to the instrument (PD0 convention; PD4/5/6 use
the opposite sign), in the frame given by the EX byte (``FixedLeader.coord_transform``).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

from drivers.codec import BinaryFrameDecoder, FrameError
from drivers.rdi import (
    BAD_VELOCITY,
    check_len,
    checksum,
    quantise,
    quantise_velocity,
)

FIXED_ID, VARIABLE_ID, BOTTOM_ID = 0x0000, 0x0080, 0x0600
FIXED_LEN, VARIABLE_LEN, VARIABLE_LEN_OLD, BOTTOM_LEN = 59, 65, 46, 85

_FIXED = struct.Struct("<HBBHBBBBHHHBBBBH3BBhhBBHHBBBBH8sHBBIB")
_VARIABLE = struct.Struct("<HH7BBHHHHhhHh3B3B8BIHIIB8B")
_VARIABLE_OLD = struct.Struct("<HH7BBHHHHhhHh3B3B8BI")
_BOTTOM = struct.Struct("<HHHBBBBHI4H4h4B4B4B3H4h4B4B4BH4BB4BI")
assert (_FIXED.size, _VARIABLE.size, _VARIABLE_OLD.size, _BOTTOM.size) == (59, 65, 46, 85)


@dataclass(frozen=True)
class FixedLeader:
    """PD0 fixed leader: the instrument's configuration (integers as on the wire).

    system_config: u16 (LSB: bits 0-2 frequency, 3 convex, 6 head attached, 7 up; MSB:
    bits 0-1 beam angle, 4-7 beam pattern). time_per_ping: (min, s, 1/100 s).
    coord_transform: the EX byte (bits 4-3 frame 00 beam .. 11 earth, bit 2 tilts, 1 3-beam,
    0 bin mapping). heading_alignment_deg / heading_bias_deg: EA / EB, 0.01 deg on the wire.
    """

    firmware_version: int = 50
    firmware_revision: int = 40
    system_config: int = 0x424C  # 1200 kHz, convex, head attached, down, 30 deg, 4-beam Janus
    real_sim: int = 0
    lag_length: int = 7
    n_beams: int = 4
    n_cells: int = 0
    pings_per_ensemble: int = 0
    cell_size_cm: int = 100
    blank_cm: int = 88
    profiling_mode: int = 1
    corr_threshold: int = 64
    code_repeats: int = 5
    pg_min: int = 0
    error_velocity_max_mm_s: int = 2000
    time_per_ping: tuple[int, int, int] = (0, 0, 50)
    coord_transform: int = 0b01011
    heading_alignment_deg: float = 0.0
    heading_bias_deg: float = 0.0
    sensor_source: int = 0x7D
    sensors_available: int = 0x3D
    bin1_distance_cm: int = 200
    pulse_length_cm: int = 100
    ref_layer: tuple[int, int] = (1, 5)
    false_target: int = 255
    transmit_lag_cm: int = 25
    cpu_serial: bytes = b"\x00" * 8
    bandwidth: int = 0
    power: int = 255
    serial_number: int = 0
    beam_angle: int = 30

    @property
    def frame(self) -> int:
        """Coordinate frame code of the velocities (0 beam, 1 instrument, 2 ship, 3 earth)."""
        return (self.coord_transform >> 3) & 0b11


@dataclass
class VariableLeader:
    """PD0 variable leader: per-ensemble sensor data (SI units).

    rtc: (yy, mm, dd, hh, mm, ss, 1/100). heading_deg 0-360 (0.01 on the wire);
    pitch_deg, roll_deg, temperature_c (0.01); transducer_depth_m (0.1 m); salinity_ppt
    (1 ppt); sound_speed_m_s (1 m/s); pressure_pa (10 Pa, "deca-pascal").
    attitude_std: (heading, pitch, roll) standard deviations, raw bytes.
    y2k_rtc: (century, yy, mm, dd, hh, mm, ss, 1/100); None for the 46-byte leader.
    """

    ensemble_number: int
    rtc: tuple[int, int, int, int, int, int, int]
    heading_deg: float
    pitch_deg: float
    roll_deg: float
    temperature_c: float
    transducer_depth_m: float = 0.0
    salinity_ppt: float = 35.0
    sound_speed_m_s: float = 1500.0
    bit_result: int = 0
    pre_ping_wait: tuple[int, int, int] = (0, 0, 0)
    attitude_std: tuple[int, int, int] = (0, 0, 0)
    adc: tuple[int, ...] = (0,) * 8
    error_status: int = 0
    pressure_pa: float = 0.0
    pressure_variance_pa: float = 0.0
    y2k_rtc: tuple[int, ...] | None = None


@dataclass
class BottomTrack:
    """PD0 bottom-track data type (Navigator 85-byte layout), SI units.

    velocity_m_s: 4 values in the EX frame (X, Y, Z, error) or beam 1-4, bottom relative to
    the instrument, NaN = bad. range_m: vertical range per beam (24-bit cm: low word + MSB
    byte), NaN = no bottom. max_depth_m: BX (dm on the wire). error_velocity_max_m_s: BE.
    """

    velocity_m_s: tuple[float, float, float, float]
    range_m: tuple[float, float, float, float]
    correlation: tuple[int, int, int, int] = (0, 0, 0, 0)
    amplitude: tuple[int, int, int, int] = (0, 0, 0, 0)
    percent_good: tuple[int, int, int, int] = (0, 0, 0, 0)
    pings_per_ensemble: int = 1
    reacquire_delay: int = 0
    corr_min: int = 220
    amp_min: int = 30
    pg_min: int = 0
    mode: int = 5
    error_velocity_max_m_s: float = 1.0
    ref_layer_dm: tuple[int, int, int] = (20, 88, 167)
    ref_velocity_m_s: tuple[float, float, float, float] = (math.nan,) * 4
    ref_correlation: tuple[int, int, int, int] = (0, 0, 0, 0)
    ref_intensity: tuple[int, int, int, int] = (0, 0, 0, 0)
    ref_percent_good: tuple[int, int, int, int] = (0, 0, 0, 0)
    max_depth_m: float = 100.0
    rssi: tuple[int, int, int, int] = (0, 0, 0, 0)
    gain: int = 1


@dataclass
class Pd0Ensemble:
    """One PD0 ensemble. other_types: IDs of data types present but not decoded."""

    fixed: FixedLeader
    variable: VariableLeader
    bottom: BottomTrack | None = None
    other_types: tuple[int, ...] = field(default_factory=tuple)


# -- encode ---------------------------------------------------------------------------------

def _u8s(values: tuple[int, ...], n: int, name: str) -> tuple[int, ...]:
    check_len(values, n, name)
    for v in values:
        if not 0 <= int(v) <= 255:
            raise ValueError(f"{name} byte {v} out of [0, 255]")
    return tuple(int(v) for v in values)


def encode_fixed(f: FixedLeader) -> bytes:
    """The 59-byte fixed leader."""
    if len(f.cpu_serial) != 8:
        raise ValueError(f"cpu_serial must be 8 bytes, got {len(f.cpu_serial)}")
    try:
        return _FIXED.pack(
            FIXED_ID, f.firmware_version, f.firmware_revision, f.system_config, f.real_sim,
            f.lag_length, f.n_beams, f.n_cells, f.pings_per_ensemble, f.cell_size_cm,
            f.blank_cm, f.profiling_mode, f.corr_threshold, f.code_repeats, f.pg_min,
            f.error_velocity_max_mm_s, *_u8s(f.time_per_ping, 3, "time_per_ping"),
            f.coord_transform,
            quantise(f.heading_alignment_deg, 0.01, -17999, 18000, "heading_alignment_deg"),
            quantise(f.heading_bias_deg, 0.01, -17999, 18000, "heading_bias_deg"),
            f.sensor_source, f.sensors_available, f.bin1_distance_cm, f.pulse_length_cm,
            *_u8s(f.ref_layer, 2, "ref_layer"), f.false_target, 0, f.transmit_lag_cm,
            f.cpu_serial, f.bandwidth, f.power, 0, f.serial_number, f.beam_angle)
    except struct.error as exc:
        raise ValueError(f"fixed leader field out of range: {exc}") from None


def encode_variable(v: VariableLeader) -> bytes:
    """The 65-byte variable leader."""
    n = v.ensemble_number
    if not 0 <= n <= 0xFFFFFF:
        raise ValueError(f"ensemble_number {n} out of [0, 2^24)")
    y2k = v.y2k_rtc if v.y2k_rtc is not None else (20 if v.rtc[0] < 80 else 19, *v.rtc)
    try:
        return _VARIABLE.pack(
            VARIABLE_ID, n & 0xFFFF, *_u8s(v.rtc, 7, "rtc"), n >> 16, v.bit_result,
            quantise(v.sound_speed_m_s, 1.0, 0, 65535, "sound_speed_m_s"),
            quantise(v.transducer_depth_m, 0.1, 0, 65535, "transducer_depth_m"),
            quantise(v.heading_deg, 0.01, 0, 35999, "heading_deg"),
            quantise(v.pitch_deg, 0.01, -32767, 32767, "pitch_deg"),
            quantise(v.roll_deg, 0.01, -32767, 32767, "roll_deg"),
            quantise(v.salinity_ppt, 1.0, 0, 65535, "salinity_ppt"),
            quantise(v.temperature_c, 0.01, -32767, 32767, "temperature_c"),
            *_u8s(v.pre_ping_wait, 3, "pre_ping_wait"), *_u8s(v.attitude_std, 3, "attitude_std"),
            *_u8s(v.adc, 8, "adc"), v.error_status, 0,
            quantise(v.pressure_pa, 10.0, 0, 0xFFFFFFFF, "pressure_pa"),
            quantise(v.pressure_variance_pa, 10.0, 0, 0xFFFFFFFF, "pressure_variance_pa"),
            0, *_u8s(tuple(y2k), 8, "y2k_rtc"))
    except struct.error as exc:
        raise ValueError(f"variable leader field out of range: {exc}") from None


def encode_bottom(b: BottomTrack) -> bytes:
    """The 85-byte Navigator bottom-track data type."""
    check_len(b.velocity_m_s, 4, "velocity_m_s")
    check_len(b.range_m, 4, "range_m")
    ranges = []
    for i, r in enumerate(b.range_m):
        ranges.append(0 if math.isnan(r) else quantise(r, 0.01, 1, 0xFFFFFF, f"range_m[{i}]"))
    vel = [quantise_velocity(v, f"velocity_m_s[{i}]") for i, v in enumerate(b.velocity_m_s)]
    ref = [quantise_velocity(v, f"ref_velocity_m_s[{i}]")
           for i, v in enumerate(b.ref_velocity_m_s)]
    try:
        return _BOTTOM.pack(
            BOTTOM_ID, b.pings_per_ensemble, b.reacquire_delay, b.corr_min, b.amp_min,
            b.pg_min, b.mode,
            quantise(b.error_velocity_max_m_s, 1e-3, 0, 65535, "error_velocity_max_m_s"), 0,
            *(r & 0xFFFF for r in ranges), *vel,
            *_u8s(b.correlation, 4, "correlation"), *_u8s(b.amplitude, 4, "amplitude"),
            *_u8s(b.percent_good, 4, "percent_good"), *b.ref_layer_dm, *ref,
            *_u8s(b.ref_correlation, 4, "ref_correlation"),
            *_u8s(b.ref_intensity, 4, "ref_intensity"),
            *_u8s(b.ref_percent_good, 4, "ref_percent_good"),
            quantise(b.max_depth_m, 0.1, 0, 65535, "max_depth_m"),
            *_u8s(b.rssi, 4, "rssi"), b.gain, *(r >> 16 for r in ranges), 0)
    except struct.error as exc:
        raise ValueError(f"bottom track field out of range: {exc}") from None


def encode(ens: Pd0Ensemble) -> bytes:
    """Whole ensemble: header, offsets table, data types, reserved word, checksum."""
    blocks = [encode_fixed(ens.fixed), encode_variable(ens.variable)]
    if ens.bottom is not None:
        blocks.append(encode_bottom(ens.bottom))
    if ens.other_types:
        raise ValueError("encode writes fixed/variable/bottom only; other_types must be empty")
    n = len(blocks)
    offsets = []
    pos = 6 + 2 * n
    for blk in blocks:
        offsets.append(pos)
        pos += len(blk)
    nbytes = pos + 2  # reserved word counted inside nbytes
    body = struct.pack(f"<BBHBB{n}H", 0x7F, 0x7F, nbytes, 0, n, *offsets) + b"".join(blocks) \
        + b"\x00\x00"
    return body + struct.pack("<H", checksum(body))


# -- decode ---------------------------------------------------------------------------------

_ALL_BAD = (BAD_VELOCITY,) * 4
_NAN4 = (math.nan,) * 4


def _vel(raw: tuple[int, ...]) -> tuple[float, ...]:
    if raw == _ALL_BAD:
        return _NAN4
    if BAD_VELOCITY in raw:
        return tuple(math.nan if r == BAD_VELOCITY else r * 1e-3 for r in raw)
    a, b, c, d = raw
    return (a * 1e-3, b * 1e-3, c * 1e-3, d * 1e-3)


def decode_fixed(buf: bytes, off: int) -> FixedLeader:
    u = _FIXED.unpack_from(buf, off)
    return FixedLeader(
        u[1], u[2], u[3], u[4], u[5], u[6], u[7], u[8], u[9], u[10], u[11], u[12], u[13],
        u[14], u[15], (u[16], u[17], u[18]), u[19], u[20] * 0.01, u[21] * 0.01, u[22], u[23],
        u[24], u[25], (u[26], u[27]), u[28], u[30], u[31], u[32], u[33], u[35], u[36])


_FIXED_CACHE: dict[bytes, FixedLeader] = {}


def _fixed_cached(buf: bytes, off: int) -> FixedLeader:
    """decode_fixed, memoised on the 59 raw bytes (they change only with the setup)."""
    key = buf[off:off + FIXED_LEN]
    f = _FIXED_CACHE.get(key)
    if f is None:
        if len(_FIXED_CACHE) > 256:
            _FIXED_CACHE.clear()
        f = _FIXED_CACHE[key] = decode_fixed(buf, off)
    return f


def decode_variable(buf: bytes, off: int, length: int) -> VariableLeader:
    if length >= VARIABLE_LEN:
        u = _VARIABLE.unpack_from(buf, off)
        p, pv, y2k = u[34] * 10.0, u[35] * 10.0, u[37:45]
    else:
        u = _VARIABLE_OLD.unpack_from(buf, off)
        p, pv, y2k = 0.0, 0.0, None
    return VariableLeader(
        u[1] | (u[9] << 16), u[2:9], u[13] * 0.01, u[14] * 0.01, u[15] * 0.01, u[17] * 0.01,
        u[12] * 0.1, float(u[16]), float(u[11]), u[10], u[18:21], u[21:24], u[24:32], u[32],
        p, pv, y2k)


def decode_bottom(buf: bytes, off: int) -> BottomTrack:
    u = _BOTTOM.unpack_from(buf, off)
    r = (u[9] | (u[54] << 16), u[10] | (u[55] << 16), u[11] | (u[56] << 16),
         u[12] | (u[57] << 16))
    ranges = tuple(math.nan if x == 0 else x * 0.01 for x in r) if 0 in r else \
        (r[0] * 0.01, r[1] * 0.01, r[2] * 0.01, r[3] * 0.01)
    return BottomTrack(
        _vel(u[13:17]), ranges, u[17:21], u[21:25], u[25:29], u[1], u[2], u[3], u[4], u[5],
        u[6], u[7] * 1e-3, u[29:32], _vel(u[32:36]), u[36:40], u[40:44], u[44:48],
        u[48] * 0.1, u[49:53], u[53])


#: largest plausible ensemble (255 cells x 4 beams with every profile type is ~ 6 KB)
MAX_ENSEMBLE = 16384


def frame_length(header: bytes) -> int | None:
    """Total ensemble length (nbytes + 2) from the first 8 bytes, None if implausible:
    spare byte not 0, N outside 1..32, the first data type not right after the offsets
    table (RDI always writes it there), or nbytes too small or above MAX_ENSEMBLE."""
    nbytes = header[2] | (header[3] << 8)
    n = header[5]
    first = header[6] | (header[7] << 8)
    if header[4] != 0 or not 1 <= n <= 32 or first != 6 + 2 * n \
            or not 6 + 2 * n + 2 + 2 <= nbytes <= MAX_ENSEMBLE:
        return None
    return nbytes + 2


#: header + offsets table of the Navigator's own ensembles (fixed, variable, bottom track)
_NAVIGATOR_HEAD = bytes.fromhex("7f7f df00 0003 0c00 4700 8800")


def decode(frame: bytes) -> Pd0Ensemble:
    """Decode one whole ensemble (checksum included); FrameError if anything is wrong."""
    if len(frame) < 8 or frame[0] != 0x7F or frame[1] != 0x7F:
        raise FrameError("PD0: no 0x7F7F header")
    length = frame_length(frame[:8])
    if length is None or length != len(frame):
        raise FrameError(f"PD0: length field says {length}, frame has {len(frame)} bytes")
    return _decode_sized(frame)


def _decode_sized(frame: bytes) -> Pd0Ensemble:
    """decode() for a frame whose header and length are already checked."""
    nbytes = len(frame) - 2
    if checksum(memoryview(frame)[:nbytes]) != (frame[nbytes] | (frame[nbytes + 1] << 8)):
        raise FrameError("PD0: checksum mismatch")
    if frame.startswith(_NAVIGATOR_HEAD) and frame[12:14] == b"\x00\x00" \
            and frame[71:73] == b"\x80\x00" and frame[136:138] == b"\x00\x06":
        # fast path, the emulator's (and a Navigator's bottom-track-only) layout
        return Pd0Ensemble(_fixed_cached(frame, 12), decode_variable(frame, 71, VARIABLE_LEN),
                           decode_bottom(frame, 136), ())
    n = frame[5]
    offsets = struct.unpack_from(f"<{n}H", frame, 6)
    order = sorted(offsets)
    fixed = variable = bottom = None
    other = []
    for k, off in enumerate(order):
        end = order[k + 1] if k + 1 < n else nbytes - 2
        if off < 6 + 2 * n or end > nbytes - 2 or end - off < 2:
            raise FrameError(f"PD0: data type offset {off} outside the ensemble")
        tid = frame[off] | (frame[off + 1] << 8)
        size = end - off
        if tid == FIXED_ID:
            if size < FIXED_LEN:
                raise FrameError(f"PD0: fixed leader {size} bytes < {FIXED_LEN}")
            fixed = _fixed_cached(frame, off)
        elif tid == VARIABLE_ID:
            if size < VARIABLE_LEN_OLD:
                raise FrameError(f"PD0: variable leader {size} bytes < {VARIABLE_LEN_OLD}")
            variable = decode_variable(frame, off, size)
        elif tid == BOTTOM_ID:
            if size < BOTTOM_LEN:
                raise FrameError(f"PD0: bottom track {size} bytes < {BOTTOM_LEN}")
            bottom = decode_bottom(frame, off)
        else:
            other.append(tid)
    if fixed is None or variable is None:
        raise FrameError("PD0: fixed or variable leader missing")
    return Pd0Ensemble(fixed, variable, bottom, tuple(other))


class Pd0Decoder(BinaryFrameDecoder[Pd0Ensemble]):
    """Incremental PD0 decoder: sync 0x7F7F, length from nbytes, checksum verified."""

    sync = b"\x7f\x7f"
    header_len = 8
    # plain functions as static methods: one call per frame instead of two
    frame_length = staticmethod(frame_length)  # type: ignore[assignment]
    parse = staticmethod(_decode_sized)  # type: ignore[assignment]  # _scan checked the length
