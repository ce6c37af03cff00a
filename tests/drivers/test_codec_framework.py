"""The shared framework: StreamDecoder counters and resync, CommandShell, DeviceEmulator
wake-up and schedule, PacedWriter arithmetic, InstrumentTruth validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers import pd0
from drivers.codec import BinaryFrameDecoder, FrameError, LineDecoder, byte_sum
from drivers.device import CommandError, CommandShell, DeviceEmulator, Reply, bits_per_byte
from drivers.pty import PacedWriter
from drivers.truth import InstrumentTruth, ScriptedTruth


class Toy(BinaryFrameDecoder[bytes]):
    """AA 55 len payload... sum8: the smallest binary protocol."""

    sync = b"\xaa\x55"
    header_len = 3

    def frame_length(self, header):
        return header[2] + 4 if header[2] <= 50 else None

    def parse(self, frame):
        if sum(frame[:-1]) & 0xFF != frame[-1]:
            raise FrameError("sum")
        return frame[3:-1]


def toy(payload: bytes) -> bytes:
    body = b"\xaa\x55" + bytes([len(payload)]) + payload
    return body + bytes([sum(body) & 0xFF])


class Words(LineDecoder[str]):
    start = b"$"
    max_line = 20

    def parse_line(self, line):
        if not line[1:].isalpha():
            raise FrameError("not a word")
        return line[1:].decode()


def test_binary_decoder_counts_exactly():
    d = Toy()
    stream = b"xx" + toy(b"one") + b"\xaa" + toy(b"two") + b"\xaa\x55\x02ab\x00" + toy(b"3")
    out = d.feed(stream)
    assert out == [b"one", b"two", b"3"]
    s = d.stats
    assert (s.frames_ok, s.frames_bad) == (3, 1)
    assert s.bytes_ok == 7 + 7 + 5 and s.bytes_skipped == 2 + 1 + 6
    assert s.bytes_total == len(stream) and d.buffered == 0


def test_binary_decoder_keeps_partial_sync_and_frames_split_anywhere():
    frames = [toy(b"abc"), toy(b""), toy(b"z" * 50)]
    stream = b"".join(frames)
    for cut in range(len(stream) + 1):
        d = Toy()
        assert d.feed(stream[:cut]) + d.feed(stream[cut:]) == [b"abc", b"", b"z" * 50]


def test_corrupt_length_does_not_stall_following_frames():
    """A bit flip turning 223 into 8415 (0x20DF) must not hold back the next ensembles."""
    good = [pd0.encode(pd0.Pd0Ensemble(pd0.FixedLeader(), pd0.VariableLeader(
        k, (99, 1, 1, 0, 0, 0, 0), 10.0, 0, 0, 10))) for k in range(4)]
    bad = bytearray(good[0])
    bad[3] ^= 0x20
    d = pd0.Pd0Decoder()
    out = d.feed(bytes(bad) + b"".join(good[1:]))
    assert [e.variable.ensemble_number for e in out] == [1, 2, 3]
    assert d.stats.frames_bad == 1 and d.buffered == 0


def test_line_decoder_resyncs_at_start_character():
    d = Words()
    out = d.feed(b"junk$abc\r\n$ab1\n" + b"q" * 50 + b"$xyz\n$" + b"w" * 30 + b"\n$ok\n$pa")
    assert out == ["abc", "xyz", "ok"]
    s = d.stats
    assert s.frames_bad == 1  # $ab1
    assert s.bytes_skipped == 4 + 5 + 50 + 32  # junk, $ab1\n, q*50, overlong $w..w\n
    assert d.buffered == 3 and s.bytes_total == s.bytes_ok + s.bytes_skipped + d.buffered
    assert d.feed(b"ss\r\n") == ["pass"]
    d.flush()
    assert d.buffered == 0


def test_decoders_never_raise_on_noise():
    rng = np.random.default_rng(0)
    for d in (Toy(), Words()):
        for _ in range(200):
            d.feed(rng.integers(0, 256, int(rng.integers(0, 64)), dtype=np.uint8).tobytes())
        s = d.stats
        assert s.bytes_total == s.bytes_ok + s.bytes_skipped + d.buffered


def test_command_shell_echo_longest_prefix_backspace_and_errors():
    calls = []
    shell = CommandShell({"S": lambda a: calls.append(("S", a)) or "short",
                          "START": lambda a: Reply("go", prompt=False),
                          "BAD": lambda a: (_ for _ in ()).throw(CommandError("nope"))},
                         prompt=b"> ", error=lambda m: f"ERR {m}")
    assert shell.feed(b"s 1") == b"s 1"
    assert shell.feed(b"\r") == b"\r\nshort\r\n> " and calls == [("S", "1")]
    assert shell.feed(b"startx\x08\r") == b"startx\x08 \x08\r\ngo\r\n"
    assert shell.feed(b"bad\r") == b"bad\r\nERR nope\r\n> "
    assert shell.feed(b"what\r") == b"what\r\nERR Unknown command: what\r\n> "
    assert shell.feed(b"\r") == b"\r\n> "


class Beeper(DeviceEmulator):
    name = "beeper"
    wake_sequences = (b"+++",)
    DEFAULTS = {**DeviceEmulator.DEFAULTS, "period": 0.25}

    def __init__(self, config, rng):
        super().__init__(config, rng)
        self.shell = CommandShell({"GO": lambda a: (self.start(), Reply("OK", False))[1]})

    def ping_period_s(self):
        return self.settings["period"]

    def _ping(self, t):
        self._record(t, 1, {"t": t})
        return b"."


def test_device_wake_sequence_split_across_chunks_and_schedule():
    dev = Beeper(None, np.random.default_rng(0))
    dev.set_truth(InstrumentTruth(t=0.0))
    got = b"".join(dev.poll(k * 0.05) for k in range(21))  # 0 .. 1.0 s
    assert got == b"...."
    assert dev.receive(b"x+", 1.0) == b"" and dev.receive(b"+", 1.0) == b""
    assert dev.receive(b"+go", 1.0) == b"\r\n>go" and dev.in_command_mode
    assert dev.poll(2.0) == b""
    assert dev.receive(b"\r", 2.0) == b"\r\nOK\r\n" and not dev.in_command_mode
    assert dev.next_event_time() == pytest.approx(2.25)
    assert [e.t for e in dev.pop_emitted()] == [0.25, 0.5, 0.75, 1.0]


def test_device_refuses_unknown_settings_and_bad_framing():
    with pytest.raises(ValueError, match="perod"):
        Beeper({"perod": 1}, np.random.default_rng(0))
    with pytest.raises(ValueError, match="framing"):
        Beeper({"framing": "8X1"}, np.random.default_rng(0))
    assert bits_per_byte("8N1") == 10 and bits_per_byte("8N2") == 11 and bits_per_byte("7E1") == 10


def test_paced_writer_releases_bytes_at_baud():
    w = PacedWriter()
    tb = 10 / 9600
    w.push(b"a" * 96, 0.0, 9600, 10)  # 96 bytes = 0.1 s
    assert w.due(0.5 * tb, 9600, 10) == b""
    assert len(w.due(10 * tb, 9600, 10)) == 10
    w.push(b"b" * 4, 0.02, 9600, 10)  # queued behind the first frame
    assert len(w.due(0.1, 9600, 10)) == 86
    assert w.due(0.1 + 3.5 * tb, 9600, 10) == b"bbb"
    assert w.due(1.0, 9600, 10) == b"b" and w.queued == 0
    w.push(b"c", 2.0, 9600, 10)  # an idle line starts fresh
    assert w.due(2.0 + 0.9 * tb, 9600, 10) == b"" and w.due(2.0 + tb, 9600, 10) == b"c"
    w.push(b"d" * 100, 3.0, 9600, 10)
    assert len(w.due(3.0 + 10 * tb, 9600, 10)) == 10 and w.clear() == 90
    w.push(b"e", 3.0 + 10.5 * tb, 9600, 10)  # right after the cut, not after 90 more bytes
    assert w.due(3.0 + 11.5 * tb, 9600, 10) == b"e"


def test_truth_validation_and_scripted_source():
    with pytest.raises(ValueError, match="ground_velocity_body"):
        InstrumentTruth(t=0, ground_velocity_body=(1, 2))
    with pytest.raises(ValueError, match="heading_deg"):
        InstrumentTruth(t=0, heading_deg=360.0)
    with pytest.raises(ValueError, match="altitude_m"):
        InstrumentTruth(t=0, altitude_m=float("nan"))
    tr = ScriptedTruth()
    a, b = tr(3.0), tr(3.0)
    assert np.array_equal(a.ground_velocity_body, b.ground_velocity_body)
    with pytest.raises(ValueError):
        a.ground_velocity_body[0] = 1.0  # read-only
    us = [tr(t).ground_velocity_body[0] for t in np.arange(0, 20, 0.1)]
    assert max(us) == pytest.approx(0.2, abs=1e-3) and min(us) == pytest.approx(-0.2, abs=1e-3)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=3000) | st.integers(0, 3000).map(lambda n: b"\xff" * n))
def test_byte_sum_is_the_exact_sum(data):
    assert byte_sum(data) == sum(data)
    assert byte_sum(memoryview(data)) == sum(data)
