"""TCM2 emulator (sans-IO): field model, tilt-compensated heading, error flags, commands."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers import tcm2
from drivers.tcm2_device import Tcm2Emulator, rotation_nb
from drivers.truth import InstrumentTruth

QUIET = {"mag_noise_ut": 0.0, "tilt_noise_deg": 0.0}
H = 49.5 * math.cos(math.radians(61.5))  # 23.62 uT horizontal
Z = 49.5 * math.sin(math.radians(61.5))  # 43.50 uT down


def _emu(seed: int = 0, **config: object) -> Tcm2Emulator:
    return Tcm2Emulator(config, np.random.default_rng(seed))


def _word(e: Tcm2Emulator, **truth: float) -> tcm2.Tcm2Word:
    e.set_truth(InstrumentTruth(0.0, **truth))  # type: ignore[arg-type]
    return e.measure()


def test_hand_checked_field_components() -> None:
    e = _emu(**QUIET)
    w = _word(e, heading_deg=0.0)
    assert (w.bx_ut, w.by_ut, w.bz_ut) == pytest.approx((23.62, 0.0, 43.50), abs=0.006)
    w = _word(e, heading_deg=90.0)  # facing east: north is to port (negative starboard)
    assert (w.bx_ut, w.by_ut, w.bz_ut) == pytest.approx((0.0, -23.62, 43.50), abs=0.006)
    assert w.heading_deg == 90.0 and w.error == 0


def test_rotation_is_orthonormal_zyx() -> None:
    r = rotation_nb(30.0, 10.0, -20.0)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    # pitch up 90 deg: the body x axis points up (NED -z)
    np.testing.assert_allclose(rotation_nb(0.0, 90.0, 0.0) @ [1, 0, 0], [0, 0, -1], atol=1e-12)


@pytest.mark.parametrize("pitch", [-30.0, 0.0, 20.0])
@pytest.mark.parametrize("roll", [-25.0, 0.0, 40.0])
def test_heading_recovers_truth_at_any_tilt(pitch: float, roll: float) -> None:
    e = _emu(**QUIET)
    for hdg in np.arange(0.0, 360.0, 7.5):
        w = _word(e, heading_deg=float(hdg), pitch_deg=pitch, roll_deg=roll)
        err = (w.heading_deg - hdg + 180.0) % 360.0 - 180.0
        assert abs(err) <= 0.05 + 1e-9  # 0.1 deg output resolution
        assert (w.pitch_deg, w.roll_deg) == (pitch, roll)
        b = math.sqrt(w.bx_ut**2 + w.by_ut**2 + w.bz_ut**2)
        assert b == pytest.approx(49.5, abs=0.02) and w.error == 0


def test_hard_iron_bends_heading_and_big_distortion_is_flagged() -> None:
    # 8 uT forward at heading 90: levelled field (8, -23.62) -> atan2(23.62, 8) = 71.3 deg,
    # |B| and dip change by 1.3 % and 1.3 deg: under the flag thresholds (5 %, 5 deg)
    w = _word(_emu(hard_iron_ut=(8.0, 0.0, 0.0), **QUIET), heading_deg=90.0)
    assert w.heading_deg == pytest.approx(math.degrees(math.atan2(H, 8.0)), abs=0.06)
    assert not w.distortion
    # 10 uT down: |B| = 58.5 uT, 18 % high -> distortion flag
    w = _word(_emu(hard_iron_ut=(0.0, 0.0, 10.0), **QUIET), heading_deg=90.0)
    assert w.distortion and w.error == tcm2.ERR_DISTORTION


def test_tilt_and_magnetometer_range_flags() -> None:
    w = _word(_emu(**QUIET), heading_deg=10.0, pitch_deg=55.0)
    assert w.inclinometer_out_of_range and w.pitch_deg == 50.0
    w = _word(_emu(mag_range_ut=40.0, **QUIET), heading_deg=10.0)
    assert w.magnetometer_out_of_range and w.bz_ut == 40.0  # 43.5 uT saturates


def test_heading_noise_from_magnetometer_and_inclinometer_noise() -> None:
    # level, heading 0: sigma_h^2 = (sigma_B / H)^2 + (Z / H * sigma_roll)^2 (small-angle
    # levelling error), plus the 0.1 deg output quantum (q^2 / 12)
    e = _emu(7)
    e.set_truth(InstrumentTruth(0.0, heading_deg=0.0))
    h = np.array([(e.measure().heading_deg + 180.0) % 360.0 - 180.0 for _ in range(3000)])
    sig = math.degrees(math.hypot(0.05 / H, Z / H * math.radians(0.05)))
    # 3000 draws: sample std within 1.3 % (1 s.e.); tolerance 8 %
    assert h.std(ddof=1) == pytest.approx(math.sqrt(sig**2 + 0.01 / 12), rel=0.08)


def test_commands_and_answers() -> None:
    e = _emu(**QUIET)
    e.set_truth(InstrumentTruth(0.0, heading_deg=45.0))
    assert e.receive(b"h\r", 0.0) == b":\r\n"
    assert e.receive(b"sp=20\r\n", 0.0) == b":\r\n"
    assert e.receive(b"sp?\r", 0.0) == b"sp=20\r\n"
    assert e.receive(b"sp=99\r", 0.0) == b":E002\r\n"
    assert e.receive(b"zz\r", 0.0) == b":E001\r\n"
    one = e.receive(b"s?\r", 0.0)
    assert tcm2.decode(one).heading_deg == 45.0 and one.startswith(b"$C45.0P0.0R0.0X")
    assert tcm2.decode(e.receive(b"c?\r", 0.0)) == tcm2.Tcm2Word(heading_deg=45.0, error=0)
    assert e.receive(b"em=d\r", 0.0) == b":\r\n"
    assert tcm2.decode(e.receive(b"s?\r", 0.0)).bx_ut is None
    assert e.receive(b"sdo=n\r", 0.0) == b":\r\n"
    assert e.receive(b"s?\r", 0.0).startswith(b"$HCHDM,45.0,M*")
    assert e.receive(b"sdo=t\rgo\r", 1.0) == b":\r\n:\r\n"
    out = b"".join(e.poll(float(t)) for t in np.arange(1.0, 6.02, 0.01))
    dec = tcm2.Tcm2Decoder()
    words = dec.feed(out)
    assert len(words) == 100 and dec.stats.frames_bad == 0  # 20 Hz for 5 s
    assert all(w.bx_ut is None and w.heading_deg == 45.0 for w in words)


def test_halt_stops_output_and_commands_work_while_streaming() -> None:
    e = _emu()
    e.set_truth(InstrumentTruth(0.0))
    assert len(tcm2.Tcm2Decoder().feed(b"".join(e.poll(t / 100) for t in range(100)))) == 7
    assert e.receive(b"h\r", 1.0) == b":\r\n"
    assert b"".join(e.poll(1 + t / 100) for t in range(100)) == b""


@pytest.mark.parametrize(("key", "value"), [("rate_hz", 0.0), ("output", "x"),
                                            ("hard_iron_ut", (1.0, 2.0)), ("mag_noise_ut", -1),
                                            ("mag_noise_ut", "abc"),
                                            ("field_total_ut", float("nan"))])
def test_bad_config_names_the_setting(key: str, value: object) -> None:
    with pytest.raises(ValueError, match=key.split("_")[0]):
        Tcm2Emulator({key: value}, np.random.default_rng(0))


def test_emitted_truth_log_matches_the_wire() -> None:
    e = _emu(5)
    e.set_truth(InstrumentTruth(0.0, heading_deg=200.0, pitch_deg=3.0, roll_deg=-4.0))
    wire = b"".join(e.poll(t / 100) for t in range(300))
    words = tcm2.Tcm2Decoder().feed(wire)
    frames = e.pop_emitted()
    assert len(words) == len(frames) == 23 and sum(f.nbytes for f in frames) == len(wire)
    for w, f in zip(words, frames, strict=True):
        assert (w.heading_deg, w.pitch_deg, w.roll_deg, w.bx_ut, w.by_ut, w.bz_ut) == (
            f.encoded["heading_deg"], f.encoded["pitch_deg"], f.encoded["roll_deg"],
            f.encoded["bx_ut"], f.encoded["by_ut"], f.encoded["bz_ut"])
