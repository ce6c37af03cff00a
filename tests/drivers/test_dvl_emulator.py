"""WorkHorse Navigator emulator, sans-IO: command mode, ping schedule, bottom-lock limits,
sign conventions, frames, noise figures, and the host driver's inversion of every frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers import pd0, pd4, pd6
from drivers.dvl import BANNER, WorkhorseNavigator
from drivers.dvl_host import DvlDecoder, DvlHost
from drivers.truth import InstrumentTruth

PD0_BT = 136  # bottom track offset in the emulator's ensembles (12 + 59 + 65)


def truth(**kw) -> InstrumentTruth:
    base = dict(t=0.0, ground_velocity_body=(1.0, 0.0, 0.0), altitude_m=5.0, heading_deg=0.0)
    base.update(kw)
    return InstrumentTruth(**base)


def make(seed: int = 0, **cfg) -> WorkhorseNavigator:
    return WorkhorseNavigator(cfg, np.random.default_rng(seed))


def run(dev: WorkhorseNavigator, t0: float, t1: float, tr: InstrumentTruth | None = None,
        dt: float = 0.01) -> list[tuple[float, bytes]]:
    """Poll every dt from t0 to t1 (inclusive); return (t, bytes) of non-empty polls."""
    out = []
    for k in range(round((t1 - t0) / dt) + 1):
        t = t0 + k * dt
        dev.set_truth(tr if tr is not None else truth(t=t))
        b = dev.poll(t)
        if b:
            out.append((t, b))
    return out


def session(dev: WorkhorseNavigator, *lines: str, t: float = 0.0) -> list[bytes]:
    return [dev.receive(line.encode() + b"\r", t) for line in lines]


def test_default_is_pd0_at_2_hz():
    dev = make()
    polls = run(dev, 0.0, 10.0)
    times = [t for t, _ in polls]
    assert len(times) == 20
    assert np.allclose(np.diff(times), 0.5)
    assert all(b[:2] == b"\x7f\x7f" and len(b) == 225 for _, b in polls)


def test_soft_break_banner_and_prompt_then_no_frames():
    dev = make()
    run(dev, 0.0, 1.0)
    reply = dev.receive(b"==", 1.0) + dev.receive(b"=", 1.0)  # split across chunks
    assert reply == BANNER.encode() + b">"
    assert reply.startswith(b"[BREAK Wakeup A]\r\nWorkHorse Broadband ADCP Version 50.40")
    assert dev.in_command_mode
    assert run(dev, 1.0, 5.0) == []


def test_commands_echo_answer_and_err():
    dev = make(start_mode="command")
    r = session(dev, "TP?", "TP00:00.20", "TP?", "XX", "BP1000", "TP1:2", "EX0101", "PD7",
                "CR1", "TP?")
    assert r[0] == b"TP?\r\nTP 00:00.50 --------- Time per Ping (min:sec.sec/100)\r\n>"
    assert r[1] == b"TP00:00.20\r\n>"
    assert b"TP 00:00.20" in r[2]
    assert r[3] == b"XX\r\nERR 010:  UNRECOGNIZED COMMAND\r\n>"
    assert r[4] == b"BP1000\r\nERR 006:  VALUE OUT OF RANGE\r\n>"
    assert all(x.split(b"\r\n")[1].startswith(b"ERR") and x.endswith(b">") for x in r[5:8])
    assert r[8] == b"CR1\r\n[Parameters set to FACTORY defaults]\r\n>"
    assert b"TP 00:00.50" in r[9]


def test_ck_saves_user_defaults_and_cr0_restores_them():
    dev = make(start_mode="command")
    session(dev, "BX0300", "CK", "BX0500", "CR0")
    assert dev.settings["max_depth_dm"] == 300
    session(dev, "CR1")
    assert dev.settings["max_depth_dm"] == 1000


def test_cb_sets_baud_and_framing():
    dev = make(start_mode="command")
    r = session(dev, "CB?", "CB512", "CB?", "CB912")
    assert b"CB 411" in r[0]
    assert dev.baud == 19200 and dev.settings["framing"] == "8N2" and dev.bits_per_byte == 11
    assert b"CB 512" in r[2] and b"ERR" in r[3]


@pytest.mark.parametrize(("cmds", "period"), [
    (["TP00:00.20"], 0.2), (["TP00:00.20", "BP3"], 0.6), (["TE00:00:01.00"], 1.0),
    (["TP00:00.00"], 0.1), (["TP00:01.00"], 1.0)])
def test_rate_commands_then_cs(cmds, period):
    dev = make(start_mode="command")
    replies = session(dev, *cmds, "CS", t=0.0)
    assert replies[-1] == b"CS\r\n"  # CS: echo, no prompt, pinging starts
    polls = run(dev, 0.0, 6.0)
    times = [e.t for e in dev.pop_emitted()]  # the ping times of the frames
    assert len(times) == len(polls) == math.floor(6.0 / period + 1e-9)
    assert times[0] == pytest.approx(period)
    assert np.allclose(np.diff(times), period)


def test_pd_selects_the_output_format():
    heads = {}
    for fmt in ("PD0", "PD4", "PD5", "PD6"):
        dev = make(start_mode="command")
        session(dev, fmt, "CS")
        heads[fmt] = run(dev, 0.0, 0.5)[0][1]
    assert heads["PD0"][:2] == b"\x7f\x7f" and len(heads["PD4"]) == 47
    assert heads["PD5"][:2] == b"\x7d\x01" and len(heads["PD5"]) == 88
    lines = heads["PD6"].split(b"\r\n")[:-1]
    assert [ln[:3].decode() for ln in lines] == [":" + k for k in pd6.LINE_ORDER]


@pytest.mark.parametrize(("alt", "bx", "locked"), [
    (0.2, 1000, False), (0.31, 1000, True), (29.9, 1000, True), (30.5, 1000, False),
    (12.0, 100, False), (9.0, 100, True)])
def test_bottom_lock_limits_give_bad_markers(alt, bx, locked):
    dev = make(max_depth_dm=bx)
    frame = run(dev, 0.0, 0.5, truth(altitude_m=alt))[0][1]
    vel = frame[PD0_BT + 24:PD0_BT + 32]
    ranges = frame[PD0_BT + 16:PD0_BT + 24]
    if locked:
        assert b"\x00\x80" not in [vel[i:i + 2] for i in range(0, 8, 2)]
        assert pd0.decode(frame).bottom.range_m == pytest.approx((alt,) * 4, abs=0.006)
    else:
        assert vel == b"\x00\x80" * 4 and ranges == bytes(8)
        assert frame[PD0_BT + 77:PD0_BT + 81] == bytes(4)


def test_sign_convention_pd0_bottom_relative_pd4_pd6_instrument_over_bottom():
    tr = truth(ground_velocity_body=(1.0, 0.5, 0.1))  # forward, starboard, down
    out = {}
    for fmt in ("PD0", "PD4", "PD6"):
        dev = make(output_format=fmt, noise_std_m_s=0.0)
        out[fmt] = run(dev, 0.0, 0.5, tr)[0][1]
    # instrument frame X starboard, Y forward, Z up
    assert pd0.decode(out["PD0"]).bottom.velocity_m_s == pytest.approx((-0.5, -1.0, 0.1, 0.0))
    assert pd4.decode(out["PD4"]).velocity_m_s == pytest.approx((0.5, 1.0, -0.1, 0.0))
    assert b":BI,+00500,+01000,-00100,+00000,A\r\n" in out["PD6"]


def test_earth_frame_uses_heading():
    dev = make(ex="11111", noise_std_m_s=0.0)
    frame = run(dev, 0.0, 0.5, truth(heading_deg=90.0))[0][1]
    # heading east, 1 m/s forward: the bottom moves west relative to the instrument
    assert pd0.decode(frame).bottom.velocity_m_s == pytest.approx((-1.0, 0.0, 0.0, 0.0),
                                                                   abs=1e-3)
    assert pd0.decode(frame).fixed.frame == 3


def test_ranges_follow_tilt():
    dev = make(noise_std_m_s=0.0)
    e = pd0.decode(run(dev, 0.0, 0.5, truth(altitude_m=10.0, pitch_deg=10.0))[0][1])
    r = e.bottom.range_m
    # vertical range = slant range x cos 30; bow up 10 deg tilts the forward beam (3) to
    # 40 deg from the vertical and the aft beam (4) to 20 deg; the athwartship beams see
    # slant = alt / (cos 30 cos 10)
    c30 = math.cos(math.radians(30))
    assert r[2] == pytest.approx(10.0 * c30 / math.cos(math.radians(40)), abs=0.006)
    assert r[3] == pytest.approx(10.0 * c30 / math.cos(math.radians(20)), abs=0.006)
    assert r[0] == pytest.approx(10.0 / math.cos(math.radians(10)), abs=0.006)
    assert r[1] == pytest.approx(r[0], abs=0.006)


def test_noise_matches_vendor_short_term_figure_and_averages_over_pings():
    tr = truth(ground_velocity_body=(1.0, 0.0, 0.0))
    stds = {}
    for bp in (1, 4):
        dev = make(seed=3, bottom_pings=bp, tp_s=0.1)
        v = np.array([pd0.decode(b).bottom.velocity_m_s for _, b in run(dev, 0, 400 * bp * 0.1,
                                                                         tr, dt=0.1)])
        assert len(v) >= 390
        assert np.mean(v[:, 1]) == pytest.approx(-1.0, abs=4 * 0.003 / math.sqrt(len(v)) + 5e-4)
        stds[bp] = np.std(v[:, :2], axis=0)
    # 0.3 cm/s single ping at 1 m/s (phoenix-facts 6), quantised to 1 mm/s
    assert stds[1] == pytest.approx([0.003, 0.003], rel=0.15)
    assert stds[4] == pytest.approx([0.0015, 0.0015], rel=0.2)


def test_seeded_and_deterministic():
    a = b"".join(b for _, b in run(make(seed=5), 0, 5))
    b = b"".join(b for _, b in run(make(seed=5), 0, 5))
    c = b"".join(b for _, b in run(make(seed=6), 0, 5))
    assert a == b and a != c


def test_emitted_frames_record_truth_and_encoded_values():
    dev = make()
    polls = run(dev, 0, 2)
    em = dev.pop_emitted()
    assert [e.index for e in em] == [0, 1, 2, 3] and [e.nbytes for e in em] == [225] * 4
    assert [e.t for e in em] == [t for t, _ in polls]
    assert em[0].encoded["vel_2"] == pd0.decode(polls[0][1]).bottom.velocity_m_s[1]
    assert dev.pop_emitted() == []


def test_bad_config_is_refused_naming_the_key():
    with pytest.raises(ValueError, match="tp_z"):
        make(tp_z=1)
    with pytest.raises(ValueError, match="output_format"):
        make(output_format="PD9")
    with pytest.raises(ValueError, match="ex"):
        make(ex="0101")


@pytest.mark.parametrize("fmt", ["PD0", "PD4", "PD5", "PD6"])
@pytest.mark.parametrize("ex", ["00011", "01011", "10011", "11111"])
def test_host_decoder_recovers_body_velocity_in_every_frame(fmt, ex):
    """Emulator -> bytes -> DvlDecoder (the host driver's sans-IO part): the body-axis
    velocity comes back whatever the format, frame (beam, instrument, ship, earth) and
    heading alignment EA. PD4 + earth frame cannot (no attitude): NaN, refused by DvlHost."""
    ea = 30.0
    dev = make(output_format=fmt, ex=ex, ea_deg=ea, noise_std_m_s=0.0)
    dec = DvlDecoder(fmt, ea_deg=ea)
    tr = truth(ground_velocity_body=(0.8, -0.3, 0.05), heading_deg=200.0, pitch_deg=3.0,
               roll_deg=-4.0, altitude_m=6.0)
    samples = []
    for _, b in run(dev, 0, 1.0, tr):
        samples += dec.feed(b)
    assert len(samples) == 2 and dec.stats.frames_bad == 0
    s = samples[-1]
    if fmt == "PD4" and ex == "11111":
        assert not s.valid
        return
    tol = 2e-3 if ex[:2] != "00" else 3e-3
    assert s.valid and s.velocity_body == pytest.approx([0.8, -0.3, 0.05], abs=tol)
    assert s.altitude_m == pytest.approx(6.0, rel=0.03)


def test_host_refuses_pd4_with_earth_frame():
    with pytest.raises(ValueError, match="PD4"):
        DvlHost("loop://", output_format="PD4", commands=["EX11111"])
