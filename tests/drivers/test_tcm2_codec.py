"""TCM2 words and the NMEA XOR framing: golden vectors, round trips, bad input."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers import nmea, tcm2

# The serial-protocols.md example word; its XOR (0x29) was checked with an independent shell
# loop over the payload characters.
GOLDEN = b"$C328.3P28.4R-12.4X55.11Y12.33Z-18.43T22.3E001*29\r\n"
WORD = tcm2.Tcm2Word(328.3, 28.4, -12.4, 55.11, 12.33, -18.43, 22.3, tcm2.ERR_DISTORTION)


def test_nmea_checksum_of_the_classic_gga_example() -> None:
    # the NMEA-0183 reference sentence, checksum 47
    line = b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n"
    assert nmea.parse_sentence(line) == line[1:-5]
    assert nmea.frame_sentence(line[1:-5]) == line
    with pytest.raises(ValueError, match="checksum 46 != computed 47"):
        nmea.parse_sentence(line.replace(b"*47", b"*46"))


def test_golden_word_byte_for_byte() -> None:
    assert tcm2.encode(WORD) == GOLDEN
    got = tcm2.decode(GOLDEN)
    assert got == WORD and got.distortion and not got.inclinometer_out_of_range


def test_disabled_fields_are_omitted_and_order_kept() -> None:
    w = tcm2.Tcm2Word(heading_deg=12.0, temperature_c=-1.5, error=6)
    b = tcm2.encode(w)
    assert b.startswith(b"$C12.0T-1.5E006*")
    got = tcm2.decode(b)
    assert got == w and got.inclinometer_out_of_range and got.magnetometer_out_of_range
    with pytest.raises(ValueError, match="out of order"):
        tcm2.decode(nmea.frame_sentence("P1.0C2.0"))
    with pytest.raises(ValueError, match="every field disabled"):
        tcm2.encode(tcm2.Tcm2Word())


def test_nmea_hdm_word() -> None:
    b = tcm2.encode(tcm2.Tcm2Word(heading_deg=12.34, nmea=True))
    assert b == b"$HCHDM,12.3,M*19\r\n"  # XOR checked by the shell loop too
    assert tcm2.decode(b) == tcm2.Tcm2Word(heading_deg=12.3, nmea=True)


def test_heading_wraps_into_0_360() -> None:
    assert tcm2.encode(tcm2.Tcm2Word(heading_deg=359.96)).startswith(b"$C0.0*")
    assert tcm2.encode(tcm2.Tcm2Word(heading_deg=-0.5)).startswith(b"$C359.5*")


def test_bad_words_raise() -> None:
    with pytest.raises(ValueError, match="checksum"):
        tcm2.decode(GOLDEN.replace(b"328.3", b"328.4"))
    with pytest.raises(ValueError, match="does not parse"):
        tcm2.decode(nmea.frame_sentence("C12.0Q1"))
    with pytest.raises(ValueError, match="sentence"):
        tcm2.decode(b"C12.0*00\r\n")
    with pytest.raises(ValueError, match="payload"):
        nmea.frame_sentence("a*b")


_opt = st.one_of(st.none(), st.floats(-999.94, 999.94))


@given(st.one_of(st.none(), st.floats(0, 359.94)), _opt, _opt, _opt, _opt, _opt, _opt,
       st.one_of(st.none(), st.integers(0, 7)))
def test_round_trip_within_quantisation(h, p, r, x, y, z, t, e) -> None:  # noqa: ANN001
    w = tcm2.Tcm2Word(h, p, r, x, y, z, t, e)
    if all(v is None for v in (h, p, r, x, y, z, t, e)):
        return
    got = tcm2.decode(tcm2.encode(w))
    for name, q in zip(tcm2.FIELD_NAMES, (0.1, 0.1, 0.1, 0.01, 0.01, 0.01, 0.1, 0),
                       strict=True):
        a, b = getattr(w, name), getattr(got, name)
        assert (a is None) == (b is None)
        if a is not None:
            assert abs(a - b) <= q / 2 + 1e-9
