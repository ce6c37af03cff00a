"""Property tests: encode -> decode is the identity within quantisation (PD0, PD4/PD5, PD6),
and the stream decoders return the same records whatever the chunking."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from drivers import pd0, pd4, pd6


def vel():
    return st.one_of(st.just(math.nan), st.floats(-32.767, 32.767))


def close(a: float, b: float, quantum: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= quantum / 2 + 1e-9 * max(1.0, abs(a))


def tup(n, s):
    return st.tuples(*([s] * n))


u8 = st.integers(0, 255)

fixed_st = st.builds(
    pd0.FixedLeader, firmware_version=u8, firmware_revision=u8,
    system_config=st.integers(0, 0xFFFF), n_cells=u8, pings_per_ensemble=st.integers(0, 0xFFFF),
    time_per_ping=st.tuples(u8, u8, u8), coord_transform=st.integers(0, 31),
    heading_alignment_deg=st.floats(-179.99, 180.0), heading_bias_deg=st.floats(-179.99, 180.0),
    cpu_serial=st.binary(min_size=8, max_size=8), serial_number=st.integers(0, 2**32 - 1))

rtc_st = st.tuples(st.integers(0, 99), st.integers(1, 12), st.integers(1, 28),
                   st.integers(0, 23), st.integers(0, 59), st.integers(0, 59), st.integers(0, 99))

variable_st = st.builds(
    pd0.VariableLeader, ensemble_number=st.integers(0, 2**24 - 1), rtc=rtc_st,
    heading_deg=st.floats(0, 359.99), pitch_deg=st.floats(-327.67, 327.67),
    roll_deg=st.floats(-327.67, 327.67), temperature_c=st.floats(-327.67, 327.67),
    transducer_depth_m=st.floats(0, 6553.5), salinity_ppt=st.integers(0, 65535).map(float),
    sound_speed_m_s=st.integers(1400, 1600).map(float), bit_result=st.integers(0, 0xFFFF),
    error_status=st.integers(0, 2**32 - 1), pressure_pa=st.floats(0, 4.2e10),
    y2k_rtc=st.tuples(st.integers(19, 20), *([u8] * 7)))

bottom_st = st.builds(
    pd0.BottomTrack, velocity_m_s=tup(4, vel()),
    range_m=tup(4, st.one_of(st.just(math.nan), st.floats(0.01, 167772.15))),
    correlation=tup(4, u8), amplitude=tup(4, u8), percent_good=tup(4, u8),
    ref_velocity_m_s=tup(4, vel()), max_depth_m=st.floats(0, 6553.5),
    error_velocity_max_m_s=st.floats(0, 65.535), rssi=tup(4, u8), gain=u8)

ensemble_st = st.builds(pd0.Pd0Ensemble, fixed=fixed_st, variable=variable_st,
                        bottom=st.one_of(st.none(), bottom_st))


def assert_pd0_close(a: pd0.Pd0Ensemble, b: pd0.Pd0Ensemble) -> None:
    fa, fb = a.fixed, b.fixed
    assert close(fa.heading_alignment_deg, fb.heading_alignment_deg, 0.01)
    assert close(fa.heading_bias_deg, fb.heading_bias_deg, 0.01)
    for name in ("firmware_version", "system_config", "n_cells", "time_per_ping",
                 "coord_transform", "cpu_serial", "serial_number", "pings_per_ensemble"):
        assert getattr(fa, name) == getattr(fb, name), name
    va, vb = a.variable, b.variable
    assert (va.ensemble_number, va.rtc, va.y2k_rtc, va.bit_result, va.error_status) == \
        (vb.ensemble_number, vb.rtc, vb.y2k_rtc, vb.bit_result, vb.error_status)
    for name, q in (("heading_deg", 0.01), ("pitch_deg", 0.01), ("roll_deg", 0.01),
                    ("temperature_c", 0.01), ("transducer_depth_m", 0.1), ("salinity_ppt", 1),
                    ("sound_speed_m_s", 1), ("pressure_pa", 10)):
        assert close(getattr(va, name), getattr(vb, name), q), name
    assert (a.bottom is None) == (b.bottom is None)
    if a.bottom is not None:
        ba, bb = a.bottom, b.bottom
        for x, y in zip(ba.velocity_m_s + ba.ref_velocity_m_s,
                        bb.velocity_m_s + bb.ref_velocity_m_s, strict=True):
            assert close(x, y, 1e-3)
        for x, y in zip(ba.range_m, bb.range_m, strict=True):
            assert close(x, y, 0.01)
        assert close(ba.max_depth_m, bb.max_depth_m, 0.1)
        assert (ba.correlation, ba.amplitude, ba.percent_good, ba.rssi, ba.gain) == \
            (bb.correlation, bb.amplitude, bb.percent_good, bb.rssi, bb.gain)


@settings(max_examples=150, deadline=None)
@given(ensemble_st)
def test_pd0_round_trip(ens):
    frame = pd0.encode(ens)
    assert len(frame) == (225 if ens.bottom else 138)  # 6 + 2N + blocks + 2 + 2
    assert_pd0_close(ens, pd0.decode(frame))


@settings(max_examples=40, deadline=None)
@given(st.lists(ensemble_st, min_size=1, max_size=6), st.data())
def test_pd0_stream_decoder_any_chunking(ensembles, data):
    stream = b"".join(pd0.encode(e) for e in ensembles)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=12)))
    dec = pd0.Pd0Decoder()
    out = []
    prev = 0
    for c in [*cuts, len(stream)]:
        out += dec.feed(stream[prev:c])
        prev = c
    assert len(out) == len(ensembles)
    for a, b in zip(ensembles, out, strict=True):
        assert_pd0_close(a, b)
    assert dec.stats.frames_ok == len(ensembles) and dec.stats.bytes_skipped == 0


pd4_st = st.builds(
    pd4.Pd4Record, system_config=u8, velocity_m_s=tup(4, vel()),
    range_m=tup(4, st.one_of(st.just(math.nan), st.floats(0.01, 655.35))), bottom_status=u8,
    ref_velocity_m_s=tup(4, vel()), ref_layer_m=tup(2, st.floats(0, 6553.5)), ref_status=u8,
    first_ping_time=tup(4, u8), bit=st.integers(0, 65535),
    sound_speed_m_s=st.integers(0, 65535).map(float), temperature_c=st.floats(-327.67, 327.67),
    pd5=st.booleans(), salinity_ppt=st.integers(0, 255).map(float), depth_m=st.floats(0, 6553.5),
    pitch_deg=st.floats(-327.67, 327.67), roll_deg=st.floats(-327.67, 327.67),
    heading_deg=st.floats(0, 359.99), bottom_dmg_m=tup(4, st.floats(-2e8, 2e8)),
    water_dmg_m=tup(4, st.floats(-2e8, 2e8)))


@settings(max_examples=150, deadline=None)
@given(pd4_st)
def test_pd4_pd5_round_trip(rec):
    frame = pd4.encode(rec)
    assert len(frame) == (88 if rec.pd5 else 47)
    back = pd4.decode(frame)
    assert back.pd5 == rec.pd5 and back.system_config == rec.system_config
    for x, y in zip(rec.velocity_m_s + rec.ref_velocity_m_s,
                    back.velocity_m_s + back.ref_velocity_m_s, strict=True):
        assert close(x, y, 1e-3)
    for x, y in zip(rec.range_m, back.range_m, strict=True):
        assert close(x, y, 0.01)
    assert close(rec.temperature_c, back.temperature_c, 0.01)
    assert back.first_ping_time == rec.first_ping_time and back.bit == rec.bit
    if rec.pd5:
        for name, q in (("depth_m", 0.1), ("pitch_deg", 0.01), ("roll_deg", 0.01),
                        ("heading_deg", 0.01), ("salinity_ppt", 1)):
            assert close(getattr(rec, name), getattr(back, name), q), name
        for x, y in zip(rec.bottom_dmg_m + rec.water_dmg_m,
                        back.bottom_dmg_m + back.water_dmg_m, strict=True):
            assert close(x, y, 0.1)


pd6_vel = st.one_of(st.just(math.nan), st.floats(-32.767, 32.767))
pd6_st = st.one_of(
    st.builds(pd6.Pd6Line, st.just("SA"),
              st.tuples(st.floats(-99.99, 99.99), st.floats(-99.99, 99.99),
                        st.floats(0, 359.99))),
    st.builds(pd6.Pd6Line, st.just("TS"),
              st.tuples(st.floats(0, 99.9), st.floats(-99.9, 99.9), st.floats(0, 9999.9),
                        st.floats(1400, 1600), st.integers(0, 255).map(float)),
              time=rtc_st.map(lambda r: "".join(f"{x:02d}" for x in r))),
    st.builds(pd6.Pd6Line, st.sampled_from(["BI", "WI"]), tup(4, pd6_vel), good=st.booleans()),
    st.builds(pd6.Pd6Line, st.sampled_from(["BS", "WS", "BE", "WE"]), tup(3, pd6_vel),
              good=st.booleans()),
    st.builds(pd6.Pd6Line, st.sampled_from(["BD", "WD"]),
              st.tuples(*([st.floats(-9.9e7, 9.9e7)] * 3), st.floats(0, 9999.99),
                        st.floats(0, 999.99))),
)
PD6_QUANTUM = {"SA": (0.01, 0.01, 0.01), "TS": (0.1, 0.1, 0.1, 0.1, 1.0),
               "BD": (0.01,) * 5, "WD": (0.01,) * 5}


@settings(max_examples=200, deadline=None)
@given(pd6_st)
def test_pd6_round_trip(line):
    text = pd6.format_line(line)
    assert text.endswith(b"\r\n") and text.count(b":") == 1
    back = pd6.parse_line(text[:-2])
    assert (back.kind, back.good, back.time) == (line.kind, line.good, line.time)
    quanta = PD6_QUANTUM.get(line.kind, (1e-3,) * len(line.values))
    for x, y, q in zip(line.values, back.values, quanta, strict=True):
        assert close(x, y, q), (line, back)


@settings(max_examples=50, deadline=None)
@given(ensemble_st.filter(lambda e: e.bottom is not None))
def test_navigator_fast_path_equals_the_generic_offsets_walk(ens):
    frame = pd0.encode(ens)
    assert frame.startswith(pd0._NAVIGATOR_HEAD)  # the fast path's layout
    fast = pd0.decode(frame)
    saved = pd0._NAVIGATOR_HEAD
    pd0._NAVIGATOR_HEAD = b"\x00"  # never matches: the generic walk decodes
    try:
        generic = pd0.decode(frame)
    finally:
        pd0._NAVIGATOR_HEAD = saved
    assert repr(fast) == repr(generic)
