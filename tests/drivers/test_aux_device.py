"""Depth, leak and battery emulators (sans-IO): measurement models and commands."""

from __future__ import annotations

import numpy as np
import pytest

from drivers import aux
from drivers.aux_device import BatteryEmulator, DepthEmulator, LeakEmulator
from drivers.truth import InstrumentTruth


def _poll(e: object, t0: float, t1: float) -> list[aux.AuxReading]:
    out = b"".join(e.poll(float(t)) for t in np.arange(t0, t1, 0.01))  # type: ignore[attr-defined]
    dec = aux.AuxDecoder()
    recs = dec.feed(out)
    assert dec.stats.frames_bad == 0 and dec.stats.bytes_skipped == 0
    return recs


def test_depth_noise_rate_and_over_range() -> None:
    e = DepthEmulator({}, np.random.default_rng(0))
    e.set_truth(InstrumentTruth(0.0, depth_m=3.0))
    recs = _poll(e, 0.0, 100.03)
    assert len(recs) == 1000  # 10 Hz default
    d = np.array([r.depth_m for r in recs])  # type: ignore[union-attr]
    # 1000 draws of N(3, 0.01^2) (+ 1 mm quantum): mean within 4 s.e., std within 10 %
    assert abs(d.mean() - 3.0) < 4 * 0.01 / np.sqrt(1000)
    assert d.std(ddof=1) == pytest.approx(np.sqrt(0.01**2 + 1e-6 / 12), rel=0.1)
    e.set_truth(InstrumentTruth(0.0, depth_m=150.0))
    (r,) = _poll(e, 100.03, 100.13)
    assert r == aux.DepthReading(100.0, valid=False)


def test_leak_and_battery_follow_truth() -> None:
    leak = LeakEmulator({"wet_probes": 2}, np.random.default_rng(0))
    leak.set_truth(InstrumentTruth(0.0))
    assert _poll(leak, 0.0, 2.05) == [aux.LeakReading(False, 0)] * 2  # 1 Hz default
    leak.set_truth(InstrumentTruth(0.0, leak=True))
    assert _poll(leak, 2.05, 3.05) == [aux.LeakReading(True, 2)]
    bat = BatteryEmulator({"noise_v": 0.0}, np.random.default_rng(0))
    bat.set_truth(InstrumentTruth(0.0, battery_v=21.347))
    assert _poll(bat, 0.0, 1.05) == [aux.BatteryReading(21.35)]


def test_commands() -> None:
    e = BatteryEmulator({}, np.random.default_rng(0))
    e.set_truth(InstrumentTruth(0.0))
    assert e.receive(b"RATE 4\r", 0.0) == b"OK\r\n"
    assert e.receive(b"rate?\r", 0.0) == b"RATE 4\r\n"
    assert e.receive(b"RATE 0\r", 0.0) == b"ERR '0' outside [0.1, 50] Hz\r\n"
    assert e.receive(b"FLY\r", 0.0) == b"ERR Unknown command: FLY\r\n"
    assert e.receive(b"ID?\r", 0.0) == b"battery (emulated)\r\n"
    assert isinstance(aux.decode(e.receive(b"S?\r", 0.0)), aux.BatteryReading)
    assert len(_poll(e, 0.0, 5.03)) == 20  # 4 Hz
    assert e.receive(b"STOP\r", 5.03) == b"OK\r\n" and _poll(e, 5.03, 7.0) == []
    assert e.receive(b"GO\r", 7.0) == b"OK\r\n" and len(_poll(e, 7.0, 8.03)) == 4


@pytest.mark.parametrize(("cls", "key", "value"), [
    (DepthEmulator, "noise_m", -0.1), (DepthEmulator, "rate_hz", 99.0),
    (DepthEmulator, "noise_m", "loud"), (DepthEmulator, "full_scale_m", 0.0),
    (LeakEmulator, "wet_probes", 12), (BatteryEmulator, "full_scale_m", 1.0)])
def test_bad_config(cls: type, key: str, value: object) -> None:
    with pytest.raises(ValueError, match=key):
        cls({key: value}, np.random.default_rng(0))


@pytest.mark.parametrize(("cls", "key", "attr"), [
    (DepthEmulator, "depth_m", "depth_m"), (LeakEmulator, "leak", "leak"),
    (BatteryEmulator, "battery_v", "volts")])
def test_emitted_truth_log_matches_the_wire(cls: type, key: str, attr: str) -> None:
    e = cls({"rate_hz": 5.0}, np.random.default_rng(1))
    e.set_truth(InstrumentTruth(0.0, depth_m=4.2, leak=True, battery_v=22.5))
    recs = _poll(e, 0.0, 2.03)
    frames = e.pop_emitted()
    assert len(recs) == len(frames) == 10
    assert [float(getattr(r, attr)) for r in recs] == [f.encoded[key] for f in frames]
