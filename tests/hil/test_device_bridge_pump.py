"""The device bridge's lockstep pump on real ptys (hil.device_bridge.LockstepPump): typed
commands answered at the frozen sim time, frames on the line at their ping ticks, and
emulators without frame records sending the same bytes as with them."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import queue
import select
from collections.abc import Iterator
from typing import Any

import numpy as np

from drivers.catalog import emulator_class
from drivers.pty import PtyPort
from drivers.truth import ScriptedTruth
from hil.device_bridge import LinkGate, LockstepPump, TruthLink, make_devices

T = 0.125


def _client(port: PtyPort) -> int:
    return os.open(port.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)


def _truth_msg(truth: ScriptedTruth, k: int) -> dict:
    """Plant step ``k``'s truth message (as the bridge's feed holds it) from a script."""
    tr = truth(k * T)
    return {"step": k, **{f.name: getattr(tr, f.name) for f in dataclasses.fields(tr)}}


def _read_all(fd: int, wait: float = 1.0) -> bytes:
    out = b""
    while select.select([fd], [], [], wait)[0]:
        try:
            data = os.read(fd, 4096)
        except BlockingIOError:
            break
        if not data:
            break
        out += data
        wait = 0.05
    return out


def test_typed_command_is_answered_at_the_tick_and_quiet_devices_stay_quiet():
    link = TruthLink((), 1)
    tcm2 = emulator_class("tcm2")({"start_mode": "command"}, np.random.default_rng(1))
    depth = emulator_class("depth")({"rate_hz": 2.0}, np.random.default_rng(2))
    ports = {"tcm2": PtyPort(), "depth": PtyPort()}
    fds = {n: _client(p) for n, p in ports.items()}
    try:
        pump = LockstepPump({"tcm2": LinkGate(tcm2, link), "depth": LinkGate(depth, link)},
                            ports, T, queue.SimpleQueue(), link)
        os.write(fds["tcm2"], b"sp?\r")
        assert select.select([ports["tcm2"].master], [], [], 2.0)[0]  # it reached the master
        assert pump.tick(0) == [0, 0]  # the answer is dialogue, not a tick's frame
        reply = _read_all(fds["tcm2"])
        assert b"sp=8" in reply
        assert pump.bytes_in["tcm2"] == 4 and pump.bytes_out["tcm2"] == len(reply)
        assert _read_all(fds["depth"], 0.05) == b""
    finally:
        for fd in fds.values():
            os.close(fd)
        for p in ports.values():
            p.close()


@contextlib.contextmanager
def _depth_pump() -> Iterator[tuple[LockstepPump, Any, int, queue.SimpleQueue]]:
    """A pump of one depth sensor (no frame records) on a pty: (pump, the emulator, the
    client's fd, the truth queue), closed afterwards."""
    link = TruthLink((), 1)
    dev = make_devices({}, 3, keep_emitted=False)["depth"]
    port = PtyPort()
    fd = _client(port)
    truths: queue.SimpleQueue = queue.SimpleQueue()
    try:
        yield LockstepPump({"depth": LinkGate(dev, link)}, {"depth": port}, T, truths,
                           link), dev, fd, truths
    finally:
        os.close(fd)
        port.close()


def test_frames_fall_on_their_ping_ticks_with_truth_from_the_wire():
    truth = ScriptedTruth()
    with _depth_pump() as (pump, dev, fd, truths):
        counts = []
        for k in range(17):
            if k:
                truths.put(_truth_msg(truth, k))
            counts.append(pump.tick(k)[0])
        got = _read_all(fd)
    # depth at 10 Hz, at most one frame per 8 Hz tick: the first one period after the first
    # truth (tick 1, t = 0.125 s), then one on every tick
    assert counts[:2] == [0, 0] and all(c > 0 for c in counts[2:])
    assert sum(counts) == len(got) == pump.bytes_out["depth"]
    assert got.count(b"\r\n") == 15 and dev.frames == 15
    assert dev.pop_emitted() == []  # no records kept


def test_without_frame_records_the_bytes_are_the_same():
    truth = ScriptedTruth()
    for name in ("dvl", "adv", "tcm2", "depth", "leak", "battery"):
        a = emulator_class(name)({}, np.random.default_rng(5))
        b = emulator_class(name)({}, np.random.default_rng(5))
        b.keep_emitted = False
        out_a, out_b = b"", b""
        for k in range(40):
            t = k * T
            a.set_truth(truth(t))
            b.set_truth(truth(t))
            out_a += a.poll(t)
            out_b += b.poll(t)
        assert out_a and out_a == out_b, name
        assert a.frames == b.frames > 0, name
        assert len(a.pop_emitted()) == a.frames and b.pop_emitted() == [], name


def test_a_ticks_counts_come_before_its_bytes():
    """poll reports the counts and holds the bytes; flush writes exactly them (the bridge
    answers the runner between the two, so the writes overlap the tick's release)."""
    truth = ScriptedTruth()
    with _depth_pump() as (pump, _, fd, truths):
        for k in (0, 1):  # depth's first frame falls at tick 2
            if k:
                truths.put(_truth_msg(truth, k))
            pump.tick(k)
        _read_all(fd, 0.05)
        truths.put(_truth_msg(truth, 2))
        before = pump.bytes_out["depth"]
        (n,) = pump.poll(2)
        assert n > 0 and _read_all(fd, 0.1) == b""  # counted, not yet on the line
        pump.flush()
        got = _read_all(fd)
        assert len(got) == n == pump.bytes_out["depth"] - before and got.endswith(b"\r\n")
        pump.flush()  # nothing held twice
        assert _read_all(fd, 0.05) == b""
