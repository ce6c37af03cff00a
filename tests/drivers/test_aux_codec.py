"""Aux sentences (depth, leak, battery): golden vectors, round trips, bad input."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers import aux

# XORs checked with an independent shell loop over the payload characters
GOLDEN = [
    (aux.DepthReading(2.003), b"$PDEP,2.003,A*6F\r\n"),
    (aux.LeakReading(True, 1), b"$PLEAK,1,1*53\r\n"),
    (aux.BatteryReading(24.01), b"$PBAT,24.01*02\r\n"),
]


@pytest.mark.parametrize(("reading", "wire"), GOLDEN)
def test_golden_sentences(reading: aux.AuxReading, wire: bytes) -> None:
    assert aux.encode(reading) == wire
    assert aux.decode(wire) == reading


def test_bad_sentences_raise() -> None:
    with pytest.raises(ValueError, match="checksum"):
        aux.decode(b"$PBAT,24.02*02\r\n")
    with pytest.raises(ValueError, match="unknown aux sentence"):
        aux.decode(b"$PLEAK,2,1*50\r\n")
    with pytest.raises(ValueError, match="wet_probes"):
        aux.encode(aux.LeakReading(True, 10))
    with pytest.raises(ValueError, match="volts"):
        aux.encode(aux.BatteryReading(-1.0))


@given(st.floats(-10, 10000), st.booleans())
def test_depth_round_trip(d: float, valid: bool) -> None:
    got = aux.decode(aux.encode(aux.DepthReading(d, valid)))
    assert isinstance(got, aux.DepthReading) and got.valid == valid
    assert abs(got.depth_m - d) <= 0.0005 + 1e-9


@given(st.floats(0, 999.99), st.booleans(), st.integers(0, 9))
def test_battery_and_leak_round_trip(v: float, leak: bool, n: int) -> None:
    got = aux.decode(aux.encode(aux.BatteryReading(v)))
    assert isinstance(got, aux.BatteryReading) and abs(got.volts - v) <= 0.005 + 1e-9
    assert aux.decode(aux.encode(aux.LeakReading(leak, n))) == aux.LeakReading(leak, n)
