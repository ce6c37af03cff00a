"""FaultyDevice on real emulator bytes read back by the real decoders, and FaultyBus on a
python-can bus: every fault kind shows its effect, none leaks outside its window, and the
bytes are the same for the same seed."""

from __future__ import annotations

import math

import can
import numpy as np
import pytest

from drivers import adv, aux, pd0, tcm2
from drivers.adv_device import AdvEmulator
from drivers.aux_device import DepthEmulator
from drivers.device import poll_stream
from drivers.dvl import WorkhorseNavigator
from drivers.fault_injection import FaultyBus, FaultyDevice, flip_bits
from drivers.tcm2_device import Tcm2Emulator
from drivers.truth import InstrumentTruth
from hil.faults import plan


def _truth(t: float) -> InstrumentTruth:
    return InstrumentTruth(
        t, ground_velocity_body=(0.3 * math.sin(0.5 * t), 0.05, 0.0),
        water_velocity_body=(0.2 + 0.1 * math.sin(t), -0.05, 0.02), altitude_m=5.0,
        depth_m=10.0 + 0.5 * math.sin(0.2 * t), heading_deg=(20.0 * t) % 360.0)


def _stream(dev, t1: float, dt: float = 0.01) -> list[tuple[float, bytes]]:
    return poll_stream(dev, _truth, t1, dt)


def _faulty(cls, specs, seed=0, config=None, emu_seed=1):
    fp = plan(cli=specs)
    inner = cls(config or {}, np.random.default_rng(emu_seed))
    probe = FaultyDevice(inner, fp, np.random.default_rng(0))  # only to learn the target
    return FaultyDevice(inner, fp, fp.rng_for(probe.target, seed))


def _bytes(stream, lo=-1.0, hi=math.inf) -> bytes:
    return b"".join(b for t, b in stream if lo <= t < hi)


def test_adv_garbage_one_percent_corrupts_frames_and_is_deterministic() -> None:
    spec = ["garbage:target=adv,start_s=2,duration_s=20,rate=0.01"]
    dev = _faulty(AdvEmulator, spec, seed=5)
    s = _stream(dev, 30.0)
    dec = adv.AdvDecoder(dev.velocity_scale)
    dec.feed(_bytes(s, 0, 2.0))
    assert dec.stats.frames_bad == 0  # clean before the fault
    nbytes = len(_bytes(s, 2.0, 22.0))
    flipped = dev.counters["bits_flipped"]
    assert 0.5 * 0.01 * nbytes < flipped < 1.5 * 0.01 * nbytes
    dec2 = adv.AdvDecoder(dev.velocity_scale)
    recs = dec2.feed(_bytes(s, 2.0, 22.0))
    assert dec2.stats.frames_bad > 0 and len(recs) < 120  # 6 Hz x 20 s when clean
    dec3 = adv.AdvDecoder(dev.velocity_scale)
    dec3.feed(_bytes(s, 22.0))
    assert dec3.stats.frames_bad == 0 and dec3.stats.frames_ok >= 45  # clean again
    again = _stream(_faulty(AdvEmulator, spec, seed=5), 30.0)
    other = _stream(_faulty(AdvEmulator, spec, seed=6), 30.0)
    assert _bytes(again) == _bytes(s) and _bytes(other) != _bytes(s)


def test_dvl_off_is_silent_in_its_window_only() -> None:
    dev = _faulty(WorkhorseNavigator, ["off:target=dvl,start_s=5,duration_s=30"])
    s = _stream(dev, 45.0)
    assert _bytes(s, 5.0, 35.0) == b""
    dec = pd0.Pd0Decoder()
    assert len(dec.feed(_bytes(s, 35.0))) >= 18  # 2 Hz resumes
    assert dev.counters["frames_dropped"] == 60
    assert dev.receive(b"===", 10.0) == b""  # an off device does not answer either


def test_dvl_wrong_sign_flips_the_decoded_velocity() -> None:
    clean = _stream(_faulty(WorkhorseNavigator, ["wrong:target=dvl,bias=0.1,start_s=1000"]), 20)
    bad = _stream(_faulty(WorkhorseNavigator, ["wrong:target=dvl,sign=true"]), 20.0)
    v0 = np.array([e.bottom.velocity_m_s[:3] for e in pd0.Pd0Decoder().feed(_bytes(clean))])
    v1 = np.array([e.bottom.velocity_m_s[:3] for e in pd0.Pd0Decoder().feed(_bytes(bad))])
    assert len(v0) == len(v1) >= 38 and np.ptp(v0, axis=0).max() > 0.3
    np.testing.assert_allclose(v1, -v0, atol=0.02)  # same truth, opposite sign (+ noise)


def test_dvl_bottom_lock_lost_gives_bad_velocities() -> None:
    dev = _faulty(WorkhorseNavigator, ["dvl_bottom_lock_lost:start_s=10,duration_s=10"])
    s = _stream(dev, 30.0)
    ens = [(e.bottom.velocity_m_s[0]) for e in pd0.Pd0Decoder().feed(_bytes(s, 10.0, 20.0))]
    assert len(ens) >= 19 and all(math.isnan(v) for v in ens)
    after = [e.bottom.velocity_m_s[0] for e in pd0.Pd0Decoder().feed(_bytes(s, 20.5))]
    assert after and not any(math.isnan(v) for v in after)


def test_compass_stuck_freezes_heading_while_truth_turns() -> None:
    dev = _faulty(Tcm2Emulator, ["stuck:target=compass,start_s=3,duration_s=4"])
    s = _stream(dev, 10.0)
    inside = [w.heading_deg for w in tcm2.Tcm2Decoder().feed(_bytes(s, 3.2, 7.0))]
    before = [w.heading_deg for w in tcm2.Tcm2Decoder().feed(_bytes(s, 0.0, 3.0))]
    after = [w.heading_deg for w in tcm2.Tcm2Decoder().feed(_bytes(s, 7.2))]
    assert len(inside) >= 25 and np.ptp(inside) == 0.0  # truth turns 80 deg meanwhile
    assert np.ptp(before) > 30 and np.ptp(after) > 30
    assert inside[0] == pytest.approx(60.0, abs=3.0)  # frozen at its value at t = 3 s


def test_compass_wrong_bias_and_depth_scale() -> None:
    dev = _faulty(Tcm2Emulator, ["wrong:target=compass,bias=350"])
    dev.set_truth(_truth(1.0))
    assert dev.inner.truth.heading_deg == pytest.approx(10.0)  # 20 + 350 wrapped
    d = _faulty(DepthEmulator, ["wrong:target=depth,scale=2"])
    readings = aux.AuxDecoder().feed(_bytes(_stream(d, 3.0)))
    assert readings and all(r.depth_m > 19.0 for r in readings)


def test_intermittent_and_slow_drop_the_expected_share_of_frames() -> None:
    inter = _faulty(AdvEmulator, ["intermittent:target=adv,p=0.5"], seed=2)
    n = len(adv.AdvDecoder(inter.velocity_scale).feed(_bytes(_stream(inter, 100.0))))
    assert 240 < n < 360  # 600 frames, half dropped (binomial sd ~12)
    slow = _faulty(AdvEmulator, ["slow:target=adv,factor=3"])
    m = len(adv.AdvDecoder(slow.velocity_scale).feed(_bytes(_stream(slow, 30.0))))
    assert slow.inner.frames >= 179 and m == slow.inner.frames // 3  # every third frame


def test_delayed_holds_output_back_by_the_latency() -> None:
    dev = _faulty(DepthEmulator, ["delayed:target=depth,latency_s=0.5"])
    ref = _faulty(DepthEmulator, ["delayed:target=depth,latency_s=0.5,start_s=1000"])
    s, r = _stream(dev, 3.0), _stream(ref, 3.0)
    assert [round(t - 0.5, 6) for t, _ in s] == [round(t, 6) for t, _ in r if t <= 2.5]
    assert [b for _, b in s] == [b for t, b in r if t <= 2.5]


def test_adv_noise_factor_scales_the_decoded_noise() -> None:
    def noise(specs):
        dev = _faulty(AdvEmulator, specs)
        stream = []
        for k in range(3001):
            t = k * 0.01
            dev.set_truth(InstrumentTruth(t, water_velocity_body=(0.2, 0.0, 0.0)))
            stream.append(dev.poll(t))
        recs = adv.AdvDecoder(dev.velocity_scale).feed(b"".join(stream))
        return np.std([r.velocity_m_s[0] for r in recs])

    ratio = noise(["adv_noise:factor=10"]) / noise(["adv_noise:factor=10,start_s=1e6"])
    assert 8.0 < ratio < 12.5


def test_flip_bits_rate_and_identity() -> None:
    data = bytes(10000)
    out, n = flip_bits(data, 0.01, np.random.default_rng(0))
    assert n == sum(bin(b).count("1") for b in out) and 70 < n < 130


def _bus_pair(specs, seed=0, t=lambda: 0.0):
    fp = plan(cli=specs)
    a = can.Bus(interface="virtual", channel="fi-test", receive_own_messages=False)
    b = can.Bus(interface="virtual", channel="fi-test")
    return FaultyBus(a, fp, fp.rng_for("can", seed), clock=t), b


def _recv_all(bus) -> list[can.Message]:
    out = []
    while (m := bus.recv(0.0)) is not None:
        out.append(m)
    return out


def test_faulty_bus_intermittent_and_garbage_on_send() -> None:
    fb, peer = _bus_pair(["intermittent:target=can,p=0.5"], seed=3)
    try:
        for i in range(200):
            fb.send(can.Message(arbitration_id=0x100, data=bytes([i % 256, 0, 0, 0]),
                                is_extended_id=False))
        got = _recv_all(peer)
        assert 70 < len(got) < 130 and fb.counters["frames_dropped"] == 200 - len(got)
    finally:
        fb.shutdown()
        peer.shutdown()
    fb, peer = _bus_pair(["garbage:target=can,rate=1"])
    try:
        fb.send(can.Message(arbitration_id=0x100, data=bytes(8), is_extended_id=False))
        (m,) = _recv_all(peer)
        assert sum(bin(x).count("1") for x in m.data) == 1 and m.arbitration_id == 0x100
    finally:
        fb.shutdown()
        peer.shutdown()


def test_faulty_bus_off_window_and_delay_on_receive() -> None:
    now = [0.0]
    fb, peer = _bus_pair(["off:target=can,start_s=1,duration_s=1",
                          "delayed:target=can,start_s=5,latency_s=0.25"], t=lambda: now[0])
    try:
        for t in (0.5, 1.5, 2.5):
            now[0] = t
            peer.send(can.Message(arbitration_id=0x200, data=b"\x01", is_extended_id=False))
            assert (fb.recv(0.1) is None) == (t == 1.5)
        now[0] = 5.0
        peer.send(can.Message(arbitration_id=0x201, data=b"\x02", is_extended_id=False))
        assert fb.recv(0.1) is None  # held back
        now[0] = 5.3
        peer.send(can.Message(arbitration_id=0x202, data=b"\x03", is_extended_id=False))
        assert fb.recv(0.1).arbitration_id == 0x201  # due at 5.25
        assert fb.recv(0.0) is None  # 0x202 held until 5.55
        now[0] = 5.6
        assert fb.recv(0.0).arbitration_id == 0x202
    finally:
        fb.shutdown()
        peer.shutdown()
