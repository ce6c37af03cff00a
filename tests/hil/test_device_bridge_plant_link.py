"""plant_link faults in the device bridge's truth feed (hil.device_bridge.TruthLink and
LinkGate): which truth the emulators measure, when the lines go silent, the counters."""

from __future__ import annotations

import queue
from types import SimpleNamespace

import numpy as np
import pytest

from hil.device_bridge import LinkGate, LockstepPump, TruthLink
from hil.faults import plan

T = 0.125


def _feed(specs, n=80, seed=1):
    """Feed truths 0..n-1 (the truth 'is' its step number) at t = k T; per step the truth
    the emulators would measure (-1: none yet) and whether the link is silent."""
    link = TruthLink(plan(cli=specs).for_target("plant_link"), seed)
    seen, silent = [], []
    for k in range(n):
        tr = link.feed(k * T, k)
        seen.append(-1 if tr is None else tr)
        silent.append(link.silent)
    return np.array(seen), np.array(silent), link


def test_clean_link_passes_every_truth():
    seen, silent, link = _feed([])
    assert np.array_equal(seen, np.arange(80)) and not silent.any()
    assert link.counters == {"frames_dropped": 0, "bits_flipped": 0, "frames_delayed": 0,
                             "truth_messages": 80}


def test_off_window_silences_and_holds_the_truth():
    seen, silent, link = _feed(["off:target=plant_link,start_s=2,duration_s=3"])
    on = (np.arange(80) >= 16) & (np.arange(80) < 40)
    assert np.array_equal(silent, on)
    assert np.all(seen[on] == 15) and np.array_equal(seen[~on], np.arange(80)[~on])
    assert link.counters["frames_dropped"] == 24


def test_slow_uses_one_truth_in_factor():
    seen, _, link = _feed(["slow:target=plant_link,factor=4"])
    assert np.array_equal(seen, [max((j for j in range(k + 1) if (j + 1) % 4 == 0), default=-1)
                                 for k in range(80)])
    assert link.counters["frames_dropped"] == 60


def test_intermittent_is_deterministic_per_seed_and_drops_about_p():
    spec = ["intermittent:target=plant_link,p=0.3"]
    a, _, la = _feed(spec, 400, seed=2)
    b, _, _ = _feed(spec, 400, seed=2)
    c, _, _ = _feed(spec, 400, seed=3)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert 80 < la.counters["frames_dropped"] < 160  # 0.3 x 400 = 120
    used = np.unique(a[a >= 0])
    assert len(used) == 400 - la.counters["frames_dropped"]  # each kept truth is seen


def test_delayed_shows_the_truth_of_t_minus_latency():
    seen, silent, link = _feed(["delayed:target=plant_link,start_s=1,latency_s=0.5"])
    k = np.arange(80)
    assert np.array_equal(seen[:8], k[:8])
    assert np.all(seen[8:12] == 7)  # the first delayed truth is due at 1.5 s
    assert np.array_equal(seen[12:], k[12:] - 4) and not silent.any()
    assert link.counters["frames_delayed"] == 72


def test_other_kinds_on_the_plant_link_are_refused():
    bad = SimpleNamespace(kind="garbage", target="plant_link", params={}, active=lambda t: True)
    with pytest.raises(ValueError, match="garbage"):
        TruthLink([bad], 1)


class _Dev:
    """An emulator stand-in: one frame 'k' per poll, records the truth set."""

    name, frames = "dvl", 0

    def __init__(self) -> None:
        self.truths = []

    def set_truth(self, truth) -> None:
        self.truths.append(truth)

    def poll(self, t: float) -> bytes:
        self.frames += 1
        return b"frame"

    def receive(self, data: bytes, t: float) -> bytes:
        return b""


class _Port:
    path = "/dev/null"

    def __init__(self) -> None:
        self.out = bytearray()

    def read(self) -> bytes:
        return b""

    def write(self, data: bytes) -> int:
        self.out += data
        return len(data)


def test_lockstep_pump_answers_every_tick_with_zeros_while_off():
    link = TruthLink(plan(cli=["off:target=plant_link,start_s=1,duration_s=1"])
                     .for_target("plant_link"), 1)
    dev, port = _Dev(), _Port()
    truths: queue.SimpleQueue = queue.SimpleQueue()
    from drivers.truth import InstrumentTruth

    for k in range(1, 25):
        truths.put({"step": k, **{n: 0.0 for n in ("t", "altitude_m", "depth_m",
                    "heading_deg", "pitch_deg", "roll_deg", "temperature_c", "salinity_ppt",
                    "battery_v")}, "t": k * T, "ground_velocity_body": [0.0] * 3,
                    "water_velocity_body": [0.0] * 3, "position_ned": [0.0] * 3,
                    "leak": False})
    pump = LockstepPump({"dvl": LinkGate(dev, link)}, {"dvl": port}, T, truths, link)
    counts = [pump.tick(k)[0] for k in range(25)]
    assert counts == [5] * 8 + [0] * 8 + [5] * 9  # ticks 8..15 (1 s .. 2 s) silent
    assert all(isinstance(t, InstrumentTruth) for t in dev.truths)
    assert dev.truths[8].t == dev.truths[14].t == 7 * T  # the held world while off
    st = pump.stats()
    assert st["plant_link"]["frames_dropped"] == 8 and st["dvl"]["bytes_out"] == 17 * 5
