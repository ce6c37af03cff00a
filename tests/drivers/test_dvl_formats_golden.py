"""PD4 / PD5 / PD6 golden vectors written by hand from serial-protocols.md, byte for byte."""

from __future__ import annotations

import math

import pytest

from drivers import pd4, pd6
from drivers.codec import FrameError


def _hex(s: str) -> bytes:
    return bytes.fromhex(" ".join(line.split("#")[0] for line in s.splitlines()))


PD4_BODY = _hex("""
7D 00        # header, PD4
2D 00        # 45 bytes excluding the checksum
64           # system config 01 1 0 0 100: instrument frame, tilts, 1200 kHz
D2 04        # X +1234 mm/s
F4 FF        # Y -12 mm/s
00 80        # Z bad
01 00        # error +1 mm/s
C8 01 C9 01 CA 01 00 00   # ranges 456, 457, 458 cm, beam 4 bad (0)
08           # bottom status: beam 4
00 80 00 80 00 80 00 80   # reference layer velocity: bad
14 00 A7 00  # reference layer 20 .. 167 dm
0F           # reference status
0C 22 38 07  # first ping 12:34:56.07
00 00        # BIT
DE 05        # sound speed 1502 m/s
91 05        # temperature 14.25 C
""")

PD5_EXTRA = _hex("""
22           # salinity 34 ppt
13 00        # depth 19 dm
85 FF        # pitch -1.23 deg
FA 00        # roll +2.50 deg
AF 69        # heading 270.55 deg
7B 00 00 00  # bottom distance made good E +12.3 m = 123 dm
D3 FF FF FF  # N -4.5 m = -45 dm
00 00 00 00 00 00 00 00   # U, error
00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00   # water distance made good
""")


def _record(pd5: bool) -> pd4.Pd4Record:
    return pd4.Pd4Record(
        system_config=0x64, velocity_m_s=(1.234, -0.012, math.nan, 0.001),
        range_m=(4.56, 4.57, 4.58, math.nan), bottom_status=8, ref_layer_m=(2.0, 16.7),
        ref_status=0x0F, first_ping_time=(12, 34, 56, 7), sound_speed_m_s=1502,
        temperature_c=14.25, pd5=pd5, salinity_ppt=34, depth_m=1.9, pitch_deg=-1.23,
        roll_deg=2.5, heading_deg=270.55, bottom_dmg_m=(12.3, -4.5, 0.0, 0.0))


def test_pd4_golden():
    assert len(PD4_BODY) == 45
    got = pd4.encode(_record(False))
    assert got[:45].hex(" ") == PD4_BODY.hex(" ")
    assert got[45:] == (sum(PD4_BODY) & 0xFFFF).to_bytes(2, "little")
    assert len(got) == 47
    r = pd4.decode(got)
    assert r.frame == 1 and not r.pd5
    assert r.velocity_m_s[:2] == pytest.approx((1.234, -0.012)) and math.isnan(r.velocity_m_s[2])
    assert r.range_m[:3] == pytest.approx((4.56, 4.57, 4.58)) and math.isnan(r.range_m[3])


def test_pd5_golden():
    body = bytearray(PD4_BODY)
    body[1] = 0x01  # PD5
    body[2:4] = (86).to_bytes(2, "little")
    body += PD5_EXTRA
    assert len(body) == 86
    got = pd4.encode(_record(True))
    assert got[:86].hex(" ") == bytes(body).hex(" ")
    assert got[86:] == (sum(body) & 0xFFFF).to_bytes(2, "little") and len(got) == 88
    r = pd4.decode(got)
    assert r.pd5 and r.heading_deg == pytest.approx(270.55) and r.pitch_deg == pytest.approx(-1.23)
    assert r.bottom_dmg_m[:2] == pytest.approx((12.3, -4.5))


def test_pd4_checksum_enforced():
    bad = bytearray(pd4.encode(_record(False)))
    bad[7] ^= 0x10
    with pytest.raises(FrameError, match="checksum"):
        pd4.decode(bytes(bad))


PD6_LINES = [
    (pd6.Pd6Line("SA", (-1.23, 2.5, 270.55)), b":SA,-01.23,+02.50,270.55\r\n"),
    (pd6.Pd6Line("TS", (34.0, 14.3, 1.9, 1502.0, 0.0), time="99061512345607"),
     b":TS,99061512345607,34.0,+14.3,0001.9,1502.0,000\r\n"),
    (pd6.Pd6Line("BI", (1.234, -0.012, math.nan, 0.001)),
     b":BI,+01234,-00012,-32768,+00001,A\r\n"),
    (pd6.Pd6Line("WS", (math.nan,) * 3, good=False), b":WS,-32768,-32768,-32768,V\r\n"),
    (pd6.Pd6Line("BE", (0.5, -0.25, 0.0)), b":BE,+00500,-00250,+00000,A\r\n"),
    (pd6.Pd6Line("BD", (12.3, -4.5, 0.0, 4.56, 0.0)),
     b":BD,+00000012.30,-00000004.50,+00000000.00,0004.56,000.00\r\n"),
]


@pytest.mark.parametrize(("line", "text"), PD6_LINES)
def test_pd6_golden_lines(line, text):
    assert pd6.format_line(line) == text
    back = pd6.parse_line(text[:-2])
    assert back.kind == line.kind and back.good == line.good and back.time == line.time
    for a, b in zip(back.values, line.values, strict=True):
        assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b)


@pytest.mark.parametrize("bad", [b":SA,+01.00,+02.00", b":BI,+1,+2,+3,+4,X", b":ZZ,1,2",
                                 b":BI,+99999,+0,+0,+0,A", b":TS,9906151234560,1.0,+1.0,1.0,1.0,0"])
def test_pd6_malformed_lines_rejected(bad):
    with pytest.raises(FrameError):
        pd6.parse_line(bad)


def test_pd6_assembler_groups_lines_until_bd():
    asm = pd6.Pd6Assembler()
    out = [asm.add(pd6.parse_line(t[:-2])) for _, t in PD6_LINES]
    assert out[:-1] == [None] * (len(PD6_LINES) - 1)
    assert set(out[-1]) == {"SA", "TS", "BI", "WS", "BE", "BD"}
