"""ADVOcean emulator (sans-IO): command mode answers, sample schedule, range clipping,
noise model sigma = 1 % range * sqrt(rate / 25 Hz) * excess_noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers import adv
from drivers.adv_device import AdvEmulator, noise_std_m_s
from drivers.truth import InstrumentTruth

WATER = (0.1, -0.05, 0.02)


def _emu(seed: int = 0, **config: object) -> AdvEmulator:
    e = AdvEmulator(config, np.random.default_rng(seed))
    e.set_truth(InstrumentTruth(0.0, water_velocity_body=WATER))
    return e


def _run(e: AdvEmulator, t0: float, t1: float, dt: float = 0.01) -> bytes:
    return b"".join(e.poll(float(t)) for t in np.arange(t0, t1, dt))


def test_default_is_6_hz_binary_0x85() -> None:
    e = _emu()
    out = _run(e, 0.0, 10.03)
    dec = adv.AdvDecoder(e.velocity_scale)
    recs = dec.feed(out)
    assert len(recs) == 60  # 6 Hz for 10 s (first frame one period after the first poll)
    assert [r.sample_number for r in recs] == list(range(60))
    assert all(r.record_id == adv.ID_TEMP_PRESSURE for r in recs)
    assert dec.stats.frames_bad == 0 and dec.stats.bytes_skipped == 0


def test_command_mode_session_answers() -> None:
    e = _emu()
    _run(e, 0.0, 1.0)
    # '+++' split across two reads still wakes it; banner ends with the prompt
    assert e.receive(b"++", 1.0) == b""
    banner = e.receive(b"+", 1.0)
    assert banner.endswith(b"\r\n>") and b"SonTek" in banner
    assert e.in_command_mode and _run(e, 1.0, 3.0) == b""  # no sampling in command mode
    assert e.receive(b"SampleRate 12\r", 3.0) == b"SampleRate 12\r\nOK\r\n>"
    assert e.receive(b"samplerate\r", 3.0) == b"samplerate\r\n12.0\r\nOK\r\n>"
    assert e.receive(b"OutFormat ASCII\r", 3.0) == b"OutFormat ASCII\r\nOK\r\n>"
    assert e.receive(b"VelRange 50\r", 3.0) == b"VelRange 50\r\nOK\r\n>"
    assert e.receive(b"VelRange 7\r", 3.0).startswith(b"VelRange 7\r\nERROR: Invalid Argument")
    assert e.receive(b"SampleRate 30\r", 3.0).endswith(b"25.0 Hz)\r\n>")
    assert e.receive(b"Bogus\r", 3.0) == b"Bogus\r\nERROR: Unknown command: Bogus\r\n>"
    assert e.receive(b"Deploy\r", 3.0) == b"Deploy\r\nERROR: no recorder\r\n>"
    assert e.receive(b"Setup\r", 3.0) == (
        b"Setup\r\nOutFormat ASCII\r\nSampleRate 12.0\r\nVelRange 50\r\nOK\r\n>")
    assert e.receive(b"SaveSetup\r", 3.0).endswith(b"OK\r\n>") and e.saved["sample_rate_hz"] == 12
    assert e.receive(b"Start\r", 3.0) == b"Start\r\nOK\r\n"  # no prompt: data follows
    dec = adv.AdvAsciiDecoder()
    recs = dec.feed(_run(e, 3.0, 13.03))
    assert len(recs) == 120  # 12 Hz for 10 s
    assert dec.stats.frames_bad == 0


def test_break_wakes_like_plus_plus_plus() -> None:
    e = _emu()
    assert e.send_break(0.5).endswith(b"\r\n>") and e.in_command_mode


def test_start_refuses_a_rate_the_line_cannot_carry() -> None:
    e = _emu(out_format="ASCII", sample_rate_hz=25.0, start_mode="command")
    assert e.line_capacity_hz() == pytest.approx(9600 / (11 * 68))
    ans = e.receive(b"Start\r", 0.0)
    assert b"ERROR: SampleRate 25 Hz exceeds 12.8 Hz" in ans and e.in_command_mode
    fast = _emu(out_format="ASCII", sample_rate_hz=25.0, start_mode="command", baud=19200)
    assert fast.receive(b"Start\r", 0.0) == b"Start\r\nOK\r\n"


def test_clipping_at_the_range_is_flagged() -> None:
    e = _emu(velocity_range_cm_s=20)
    e.set_truth(InstrumentTruth(0.0, water_velocity_body=(0.35, -0.5, 0.05)))
    recs = adv.AdvDecoder(e.velocity_scale).feed(_run(e, 0.0, 5.0))
    assert len(recs) >= 29
    for r in recs:
        assert r.velocity_m_s[0] == pytest.approx(0.2, abs=1e-12)
        assert r.velocity_m_s[1] == pytest.approx(-0.2, abs=1e-12)
        assert abs(r.velocity_m_s[2] - 0.05) < 5 * noise_std_m_s(20, 6.0)
        assert r.clipped == (True, True, False) and r.correlation == (0, 0, 95)
    frames = e.pop_emitted()
    assert frames[0].encoded["clipped_x"] == 1.0 and frames[0].encoded["clipped_z"] == 0.0
    a = _emu(velocity_range_cm_s=20, out_format="ASCII")
    a.set_truth(InstrumentTruth(0.0, water_velocity_body=(0.35, -0.5, 0.05)))
    assert b"\t20.00\t-20.00\t" in _run(a, 0.0, 0.5)


def _sample_std(seed: int, n: int, **config: object) -> tuple[np.ndarray, np.ndarray]:
    e = _emu(seed, **config)
    v = np.array([e.measure().velocity_m_s for _ in range(n)])
    return v.mean(axis=0), v.std(axis=0, ddof=1)


N = 4000
# relative standard error of a sample std of N normal draws: 1 / sqrt(2 (N - 1)) = 1.1 %;
# the 5 % tolerance is 4.5 standard errors
TOL = 0.05


@pytest.mark.parametrize(("rate", "vrange"), [(25.0, 200), (6.0, 200), (1.0, 50), (6.0, 20)])
def test_noise_std_matches_formula(rate: float, vrange: int) -> None:
    sigma = 0.01 * vrange / 100 * math.sqrt(rate / 25.0)
    assert noise_std_m_s(vrange, rate) == pytest.approx(sigma)
    mean, std = _sample_std(1, N, sample_rate_hz=rate, velocity_range_cm_s=vrange)
    # quantisation (1e-4 m/s) adds q^2/12 to the variance: included
    expected = math.sqrt(sigma**2 + 1e-8 / 12)
    np.testing.assert_allclose(std, expected, rtol=TOL)
    np.testing.assert_allclose(mean, WATER, atol=4.5 * sigma / math.sqrt(N))


def test_spec_anchor_and_rate_scaling() -> None:
    assert noise_std_m_s(200, 25.0) == pytest.approx(0.02)  # 1 % of 200 cm/s at 25 Hz
    assert noise_std_m_s(200, 6.0) == pytest.approx(0.0098, rel=1e-3)  # 0.98 cm/s at 6 Hz
    _, s25 = _sample_std(2, N, sample_rate_hz=25.0)
    _, s625 = _sample_std(3, N, sample_rate_hz=6.25)
    np.testing.assert_allclose(s25 / s625, 2.0, rtol=2 * TOL)


def test_excess_noise_factor_scales_the_noise() -> None:
    _, s1 = _sample_std(4, N, velocity_range_cm_s=50)
    _, s8 = _sample_std(5, N, velocity_range_cm_s=50, excess_noise=8.0)
    np.testing.assert_allclose(s8 / s1, 8.0, rtol=2 * TOL)
    np.testing.assert_allclose(s8, noise_std_m_s(50, 6.0, 8.0), rtol=TOL)


def test_same_seed_same_bytes() -> None:
    assert _run(_emu(9), 0.0, 3.0) == _run(_emu(9), 0.0, 3.0)
    assert _run(_emu(9), 0.0, 3.0) != _run(_emu(10), 0.0, 3.0)


def test_compass_record_carries_attitude() -> None:
    e = _emu(record_id=adv.ID_COMPASS)
    e.set_truth(InstrumentTruth(0.0, heading_deg=271.26, pitch_deg=-3.04, roll_deg=5.56))
    (r,) = adv.AdvDecoder().feed(_run(e, 0.0, 0.2))
    assert (r.heading_deg, r.pitch_deg, r.roll_deg) == pytest.approx((271.3, -3.0, 5.6))


@pytest.mark.parametrize(("key", "value"), [
    ("velocity_range_cm_s", 100), ("sample_rate_hz", 30.0), ("out_format", "HEX"),
    ("excess_noise", -1.0), ("record_id", 0x84), ("bogus", 1)])
def test_bad_config_names_the_setting(key: str, value: object) -> None:
    with pytest.raises(ValueError, match=key if key != "velocity_range_cm_s" else "range"):
        AdvEmulator({key: value}, np.random.default_rng(0))


@pytest.mark.parametrize("fmt", ["BINARY", "ASCII"])
def test_emitted_truth_log_matches_the_wire(fmt: str) -> None:
    """capture's truth.csv values (EmittedFrame.encoded) are what the bytes decode to."""
    e = _emu(3, out_format=fmt, velocity_range_cm_s=20)
    e.set_truth(InstrumentTruth(0.0, water_velocity_body=(0.15, -0.3, 0.0)))
    wire = _run(e, 0.0, 3.0)
    recs = adv.make_decoder(fmt, 20).feed(wire)
    frames = e.pop_emitted()
    assert len(recs) == len(frames) == 17
    assert sum(f.nbytes for f in frames) == len(wire)
    for r, f in zip(recs, frames, strict=True):
        assert r.velocity_m_s == pytest.approx(
            (f.encoded["velocity_x"], f.encoded["velocity_y"], f.encoded["velocity_z"]),
            abs=1e-9)
        assert r.clipped == (bool(f.encoded["clipped_x"]), bool(f.encoded["clipped_y"]),
                             bool(f.encoded["clipped_z"]))
        assert r.sample_number == f.encoded["sample_number"]
