"""SonTek ADV codec: golden records from the published layouts, round trips, bad input."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers import adv

# Hand-assembled from the layout table (serial-protocols.md; oce's 0x85 offsets):
# 0x85: ID 85, length 16 (22), sample 258 = 02 01, vx 1234 = D2 04, vy -567 = C9 FD,
# vz 89 = 59 00 (0.1 mm/s), amplitudes 78 79 7A, correlations 5F 60 61, temperature
# 1234 = D2 04 (0.01 C), pressure 1000 = E8 03.  Byte sum = 2015 = 0x07DF;
# 0xA596 + 0x07DF = 0xAD75 -> 75 AD.
GOLDEN_85 = bytes.fromhex("85 16 02 01 D2 04 C9 FD 59 00 78 79 7A 5F 60 61 D2 04 E8 03 75 AD")
SAMPLE_85 = adv.AdvSample(258, (0.1234, -0.0567, 0.0089), (120, 121, 122), (95, 96, 97),
                          adv.ID_TEMP_PRESSURE, temperature_c=12.34, pressure_counts=1000)
# 0x83: ID 83, length 18 (24), sample 1, v = 100, 200, -300 (64 00, C8 00, D4 FE),
# amplitudes 64 x3, correlations 5A x3, heading 1234 (D2 04), pitch -56 (C8 FF),
# roll 78 (4E 00).  Byte sum = 2239 = 0x08BF; 0xA596 + 0x08BF = 0xAE55 -> 55 AE.
GOLDEN_83 = bytes.fromhex(
    "83 18 01 00 64 00 C8 00 D4 FE 64 64 64 5A 5A 5A D2 04 C8 FF 4E 00 55 AE")
SAMPLE_83 = adv.AdvSample(1, (0.01, 0.02, -0.03), (100, 100, 100), (90, 90, 90),
                          adv.ID_COMPASS, 123.4, -5.6, 7.8)


def _close(a: adv.AdvSample, b: adv.AdvSample, vq: float = 1e-4) -> None:
    assert a.sample_number == b.sample_number and a.record_id == b.record_id
    assert a.amplitude == b.amplitude and a.correlation == b.correlation
    for x, y in zip(a.velocity_m_s, b.velocity_m_s, strict=True):
        assert abs(x - y) <= vq / 2 + 1e-12
    for name, q in (("heading_deg", 0.1), ("pitch_deg", 0.1), ("roll_deg", 0.1),
                    ("temperature_c", 0.01)):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None)
        if x is not None:
            assert abs(x - y) <= q / 2 + 1e-9
    assert a.pressure_counts == b.pressure_counts


def test_checksum_is_seeded_byte_sum() -> None:
    assert adv.checksum(b"") == 0xA596
    assert adv.checksum(b"\x01\x02") == 0xA599
    assert adv.checksum(b"\xff" * 300) == (0xA596 + 255 * 300) & 0xFFFF


@pytest.mark.parametrize(("golden", "sample"), [(GOLDEN_85, SAMPLE_85), (GOLDEN_83, SAMPLE_83)])
def test_golden_records_byte_for_byte(golden: bytes, sample: adv.AdvSample) -> None:
    assert adv.encode_binary(sample) == golden
    _close(adv.decode_binary(golden), sample)


def test_oce_offsets_of_0x85() -> None:
    # oce read.adv.sontek.serial: velocity at +4/+6/+8 (1e-4 m/s), amplitude +10..12,
    # correlation +13..15, temperature +16 (0.01 C), pressure +18
    g = GOLDEN_85
    assert int.from_bytes(g[4:6], "little", signed=True) * 1e-4 == pytest.approx(0.1234)
    assert list(g[10:13]) == [120, 121, 122] and list(g[13:16]) == [95, 96, 97]
    assert int.from_bytes(g[16:18], "little", signed=True) == 1234
    assert int.from_bytes(g[18:20], "little") == 1000


def test_record_0x87_layout_and_length() -> None:
    s = adv.AdvSample(7, (0.0, 0.0, 0.0), (1, 2, 3), (4, 5, 6), adv.ID_ALL, 10.0, 1.0, -1.0,
                      5.0, 42)
    b = adv.encode_binary(s)
    assert len(b) == 28 and b[:2] == b"\x87\x1c"
    assert int.from_bytes(b[22:24], "little", signed=True) == 500  # temperature after compass
    assert int.from_bytes(b[24:26], "little") == 42
    _close(adv.decode_binary(b), s)


def test_golden_ascii_line() -> None:
    assert adv.encode_ascii(SAMPLE_85) == (
        b"258\t12.34\t-5.67\t0.89\t120\t121\t122\t95\t96\t97\t12.34\t1000\r\n")
    assert adv.encode_ascii(SAMPLE_83) == (
        b"1\t1.00\t2.00\t-3.00\t100\t100\t100\t90\t90\t90\t123.4\t-5.6\t7.8\r\n")
    _close(adv.decode_ascii(adv.encode_ascii(SAMPLE_83)), SAMPLE_83)


def test_bad_records_raise_value_error_naming_the_fault() -> None:
    bad = bytearray(GOLDEN_85)
    bad[5] ^= 0x01
    with pytest.raises(ValueError, match="checksum"):
        adv.decode_binary(bytes(bad))
    with pytest.raises(ValueError, match="length"):
        adv.decode_binary(GOLDEN_85[:-1])
    with pytest.raises(ValueError, match="record_id"):
        adv.decode_binary(b"\x84" + GOLDEN_85[1:])
    with pytest.raises(ValueError, match="velocity"):
        adv.encode_binary(adv.AdvSample(0, (3.3, 0, 0), (0,) * 3, (0,) * 3, temperature_c=0,
                                        pressure_counts=0))
    with pytest.raises(ValueError, match="heading_deg is required"):
        adv.encode_binary(adv.AdvSample(0, (0, 0, 0), (0,) * 3, (0,) * 3, adv.ID_COMPASS))
    with pytest.raises(ValueError, match="fields"):
        adv.decode_ascii(b"1\t2\t3\r\n")
    with pytest.raises(ValueError, match="velocity range"):
        adv.velocity_scale_for_range(100)


def test_500_cm_s_range_uses_1_mm_s_counts() -> None:
    assert adv.velocity_scale_for_range(200) == 1e-4
    assert adv.velocity_scale_for_range(500) == 1e-3
    s = adv.AdvSample(0, (4.999, -5.0, 0.0), (0,) * 3, (0,) * 3, temperature_c=0,
                      pressure_counts=0)
    b = adv.encode_binary(s, 1e-3)
    assert int.from_bytes(b[4:6], "little", signed=True) == 4999
    assert adv.decode_binary(b, 1e-3).velocity_m_s[1] == pytest.approx(-5.0)


_i16 = st.integers(-32768, 32767)
_u8 = st.integers(0, 255)


@st.composite
def samples(draw: st.DrawFn) -> tuple[adv.AdvSample, float]:
    rid = draw(st.sampled_from(sorted(adv.RECORD_LENGTHS)))
    scale = draw(st.sampled_from([1e-4, 1e-3]))
    vel = tuple(draw(st.floats(-32767.4, 32767.4)) * scale for _ in range(3))
    compass = rid in (adv.ID_COMPASS, adv.ID_ALL)
    tp = rid in (adv.ID_TEMP_PRESSURE, adv.ID_ALL)
    return adv.AdvSample(
        draw(st.integers(0, 65535)), vel, tuple(draw(_u8) for _ in range(3)),
        tuple(draw(_u8) for _ in range(3)), rid,
        draw(st.floats(0, 359.9)) if compass else None,
        draw(st.floats(-90, 90)) if compass else None,
        draw(st.floats(-180, 180)) if compass else None,
        draw(st.floats(-5, 40)) if tp else None,
        draw(st.integers(0, 65535)) if tp else None), scale


@given(samples())
def test_binary_round_trip_within_quantisation(case: tuple[adv.AdvSample, float]) -> None:
    sample, scale = case
    frame = adv.encode_binary(sample, scale)
    assert len(frame) == adv.RECORD_LENGTHS[sample.record_id] == frame[1]
    _close(adv.decode_binary(frame, scale), sample, scale)


@given(samples())
def test_ascii_round_trip_within_quantisation(case: tuple[adv.AdvSample, float]) -> None:
    sample, _ = case
    # ASCII carries 0.01 cm/s = 1e-4 m/s whatever the range
    _close(adv.decode_ascii(adv.encode_ascii(sample)), sample, 1e-4)
