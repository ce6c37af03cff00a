"""PD0 golden vector: an ensemble written by hand, field by field, from the published layout
(serial-protocols.md "PD0 ensemble", fixed leader, variable leader, bottom track with the
Navigator's 4 trailing reserved bytes), compared byte for byte with the encoder."""

from __future__ import annotations

import math

import pytest

from drivers import pd0
from drivers.codec import FrameError


def _hex(s: str) -> bytes:
    return bytes.fromhex(" ".join(line.split("#")[0] for line in s.splitlines()))


HEADER = _hex("""
7F 7F        # header ID, data source ID
DF 00        # nbytes = 223 = 12 header + 59 + 65 + 85 + 2 reserved
00           # spare
03           # 3 data types
0C 00        # fixed leader at 12
47 00        # variable leader at 71 = 12 + 59
88 00        # bottom track at 136 = 71 + 65
""")

FIXED = _hex("""
00 00        # ID 0x0000
32 28        # firmware 50.40
4C 42        # system config: LSB 0100 1100 = 1200 kHz, convex, head attached, down;
             #                MSB 0100 0010 = 30 deg, 4-beam Janus
00           # real data
07           # lag length
04           # 4 beams
00           # 0 cells (WN0: bottom track only)
00 00        # pings per ensemble WP0
64 00        # cell size 100 cm
58 00        # blank 88 cm
01           # mode WM1
40           # correlation threshold 64
05           # code repeats
00           # percent-good minimum
D0 07        # error velocity max 2000 mm/s
00 00 32     # time per ping 00:00.50
0B           # EX 01011: instrument frame, 3-beam, bin mapping
6C EE        # EA = -45.00 deg = -4500 = 0xEE6C
0A 00        # EB = +0.10 deg = 10
7D           # sensor source
3D           # sensors available
C8 00        # bin-1 distance 200 cm
64 00        # pulse length 100 cm
01 05        # reference layer cells 1..5
FF           # false target threshold
00           # spare
19 00        # transmit lag 25 cm
01 02 03 04 05 06 07 08   # CPU board serial
00 00        # bandwidth
FF           # power
00           # spare
CD 04 00 00  # serial number 1229
1E           # beam angle 30
""")

VARIABLE = _hex("""
80 00        # ID 0x0080
70 11        # ensemble number 70000 = 0x011170: low word
63 06 0F 0C 22 38 07   # RTC 99-06-15 12:34:56.07
01           # ensemble number MSB
00 00        # BIT result
DE 05        # sound speed 1502 m/s
13 00        # transducer depth 1.9 m = 19 dm
AF 69        # heading 270.55 deg = 27055
85 FF        # pitch -1.23 deg = -123
FA 00        # roll +2.50 deg = 250
22 00        # salinity 34 ppt
91 05        # temperature 14.25 C = 1425
00 00 00     # pre-ping wait
00 00 00     # heading, pitch, roll std
00 00 00 00 00 00 00 00   # ADC channels
00 00 00 00  # error status
00 00        # reserved
E7 07 00 00  # pressure 20230 Pa = 2023 deca-pascal = 0x07E7
00 00 00 00  # pressure variance
00           # spare
13 63 06 0F 0C 22 38 07   # Y2K clock 19 99-06-15 12:34:56.07
""")

BOTTOM = _hex("""
00 06        # ID 0x0600
01 00        # BP1
00 00        # re-acquire delay
DC           # correlation min 220
1E           # amplitude min 30
00           # percent-good min
05           # mode
E8 03        # error velocity max 1000 mm/s
00 00 00 00  # reserved
C8 01        # range beam 1: 456 cm
C9 01        # range beam 2: 457 cm
70 11        # range beam 3: 70000 cm low word
00 00        # range beam 4: 0 = no bottom
2E FB        # velocity X -1234 mm/s
0C 00        # velocity Y +12 mm/s
00 80        # velocity Z bad (-32768)
FF FF        # error velocity -1 mm/s
DC DC DC DC  # correlation
78 78 78 78  # evaluation amplitude
64 64 64 00  # percent good
14 00 58 00 A7 00   # reference layer min 20, near 88, far 167 dm
00 80 00 80 00 80 00 80   # reference-layer velocity: bad
00 00 00 00  # reference correlation
00 00 00 00  # reference intensity
00 00 00 00  # reference percent good
2C 01        # max tracking depth BX 300 dm = 30.0 m
96 96 96 1E  # RSSI
01           # gain
00 00 01 00  # range MSB per beam (beam 3: 70000 = 0x01_1170)
00 00 00 00  # reserved (Navigator)
""")

RESERVED = _hex("00 00")


def golden_ensemble() -> pd0.Pd0Ensemble:
    fixed = pd0.FixedLeader(heading_alignment_deg=-45.0, heading_bias_deg=0.1,
                            cpu_serial=bytes(range(1, 9)), serial_number=1229)
    variable = pd0.VariableLeader(
        ensemble_number=70000, rtc=(99, 6, 15, 12, 34, 56, 7), heading_deg=270.55,
        pitch_deg=-1.23, roll_deg=2.5, temperature_c=14.25, transducer_depth_m=1.9,
        salinity_ppt=34, sound_speed_m_s=1502, pressure_pa=20230.0)
    bottom = pd0.BottomTrack(
        velocity_m_s=(-1.234, 0.012, math.nan, -0.001), range_m=(4.56, 4.57, 700.0, math.nan),
        correlation=(220,) * 4, amplitude=(120,) * 4, percent_good=(100, 100, 100, 0),
        max_depth_m=30.0, rssi=(150, 150, 150, 30))
    return pd0.Pd0Ensemble(fixed, variable, bottom)


def test_block_sizes_match_the_published_layout():
    assert (len(HEADER), len(FIXED), len(VARIABLE), len(BOTTOM)) == (12, 59, 65, 85)


def test_encoder_writes_the_golden_ensemble_byte_for_byte():
    body = HEADER + FIXED + VARIABLE + BOTTOM + RESERVED
    assert len(body) == 223
    # the checksum definition (byte sum mod 65536, little-endian) applied independently
    expected = body + (sum(body) & 0xFFFF).to_bytes(2, "little")
    got = pd0.encode(golden_ensemble())
    for name, start, blk in (("header", 0, HEADER), ("fixed", 12, FIXED),
                             ("variable", 71, VARIABLE), ("bottom", 136, BOTTOM)):
        assert got[start:start + len(blk)].hex(" ") == blk.hex(" "), name
    assert got == expected
    # the sum of the 223 golden bytes, frozen: guards the hand-written vector itself
    assert got[-2:] == bytes.fromhex("A5 28")


def test_decoder_reads_the_golden_ensemble():
    frame = HEADER + FIXED + VARIABLE + BOTTOM + RESERVED
    frame += (sum(frame) & 0xFFFF).to_bytes(2, "little")
    e = pd0.decode(frame)
    assert e.fixed.frame == 1 and e.fixed.heading_alignment_deg == pytest.approx(-45.0)
    assert e.fixed.serial_number == 1229 and e.fixed.cpu_serial == bytes(range(1, 9))
    v = e.variable
    assert v.ensemble_number == 70000 and v.rtc == (99, 6, 15, 12, 34, 56, 7)
    assert v.heading_deg == pytest.approx(270.55) and v.pitch_deg == pytest.approx(-1.23)
    assert v.roll_deg == pytest.approx(2.5) and v.temperature_c == pytest.approx(14.25)
    assert v.transducer_depth_m == pytest.approx(1.9) and v.pressure_pa == pytest.approx(20230)
    b = e.bottom
    assert b.velocity_m_s[:2] == pytest.approx((-1.234, 0.012)) and math.isnan(b.velocity_m_s[2])
    assert b.range_m[:3] == pytest.approx((4.56, 4.57, 700.0)) and math.isnan(b.range_m[3])
    assert b.max_depth_m == pytest.approx(30.0) and b.percent_good == (100, 100, 100, 0)


def test_checksum_and_offsets_are_enforced():
    good = pd0.encode(golden_ensemble())
    bad = bytearray(good)
    bad[100] ^= 0x01
    with pytest.raises(FrameError, match="checksum"):
        pd0.decode(bytes(bad))
    # an offsets table pointing outside the ensemble, with a recomputed checksum
    bad = bytearray(good)
    bad[10:12] = (300).to_bytes(2, "little")
    bad[-2:] = (sum(bad[:-2]) & 0xFFFF).to_bytes(2, "little")
    with pytest.raises(FrameError, match="offset"):
        pd0.decode(bytes(bad))


def test_out_of_range_values_are_refused_not_clipped():
    e = golden_ensemble()
    with pytest.raises(ValueError, match="velocity_m_s"):
        pd0.encode_bottom(pd0.BottomTrack(velocity_m_s=(40.0, 0, 0, 0), range_m=(1, 1, 1, 1)))
    with pytest.raises(ValueError, match="heading_deg"):
        pd0.encode_variable(pd0.VariableLeader(1, e.variable.rtc, 360.0, 0, 0, 10))
    with pytest.raises(ValueError, match="range_m"):
        pd0.encode_bottom(pd0.BottomTrack(velocity_m_s=(0, 0, 0, 0), range_m=(0.001, 1, 1, 1)))


def test_decoder_follows_offsets_past_unknown_types_and_old_leader():
    """A profile (velocity type 0x0100, 2 cells) between the leaders and the 46-byte variable
    leader of older firmware: offsets are followed, unknown types listed."""
    fixed = FIXED
    variable_old = VARIABLE[:46]
    velocity = bytes.fromhex("00 01") + bytes(16)
    blocks = [fixed, variable_old, velocity, BOTTOM]
    n = len(blocks)
    offs, pos = [], 6 + 2 * n
    for b in blocks:
        offs.append(pos)
        pos += len(b)
    nbytes = pos + 2
    body = bytes([0x7F, 0x7F]) + nbytes.to_bytes(2, "little") + bytes([0, n]) \
        + b"".join(o.to_bytes(2, "little") for o in offs) + b"".join(blocks) + bytes(2)
    frame = body + (sum(body) & 0xFFFF).to_bytes(2, "little")
    e = pd0.decode(frame)
    assert e.other_types == (0x0100,)
    assert e.variable.y2k_rtc is None and e.variable.heading_deg == pytest.approx(270.55)
    assert e.bottom.velocity_m_s[0] == pytest.approx(-1.234)
