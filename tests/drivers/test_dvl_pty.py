"""The DVL on a pty through pyserial: a scripted command-mode session, frames at the new
rate, byte timing at the baud rate, and the host driver's configure/stream/health."""

from __future__ import annotations

import os
import statistics
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from drivers import pd0, pd4
from drivers.dvl import BANNER, WorkhorseNavigator
from drivers.dvl_host import DvlHost
from drivers.host_link import CommandFailed
from drivers.pty import DeviceRunner, PtyPort
from drivers.serial_link import open_serial
from drivers.truth import ScriptedTruth


@contextmanager
def dvl_on_pty(client_baud: int | None = None, baud_source: str = "device",
               **cfg) -> Iterator[tuple[DeviceRunner, object]]:
    """A DVL runner on a pty and a pyserial client; checks nothing is left behind."""
    fds, threads = len(os.listdir("/proc/self/fd")), threading.active_count()
    dev = WorkhorseNavigator(cfg, np.random.default_rng(1))
    port = PtyPort()
    client = open_serial(port.path, client_baud or dev.baud, dev.settings["framing"],
                         timeout=0.05)
    runner = DeviceRunner(dev, port, truth=ScriptedTruth(), baud_source=baud_source).start()
    try:
        yield runner, client
    finally:
        runner.stop()
        client.close()
        port.close()
        assert runner.error is None
        assert threading.active_count() == threads
        assert len(os.listdir("/proc/self/fd")) == fds


def read_timed(client, duration: float) -> list[tuple[float, bytes]]:
    """(arrival time, chunk) for everything read during ``duration`` s."""
    out = []
    end = time.monotonic() + duration
    while time.monotonic() < end:
        n = client.in_waiting
        if n:
            out.append((time.monotonic(), client.read(n)))
        else:
            time.sleep(0.0005)
    return out


def test_scripted_session_soft_break_rate_format_start():
    with dvl_on_pty() as (runner, c):
        time.sleep(0.6)  # pinging PD0 at 2 Hz from power-on
        c.reset_input_buffer()
        c.timeout = 1.0
        c.write(b"===")
        got = c.read_until(b"All Rights Reserved.\r\n>")
        # the banner may follow the first bytes of an ensemble that was on the line (the
        # rest of it is dropped at the wake-up)
        assert got.endswith(BANNER.encode() + b">") and len(got) < len(BANNER) + 1 + 225
        c.reset_input_buffer()
        script = [(b"TP00:00.25\r", b"TP00:00.25\r\n>"), (b"PD4\r", b"PD4\r\n>"),
                  (b"TP?\r", b"TP?\r\nTP 00:00.25 --------- Time per Ping (min:sec.sec/100)\r\n>"),
                  (b"PD9\r", b"PD9\r\nERR 006:  VALUE OUT OF RANGE\r\n>"),
                  (b"CS\r", b"CS\r\n")]
        for cmd, answer in script:
            c.write(cmd)
            assert c.read_until(answer[-2:] if answer.endswith(b">") else b"\r\n") == answer
        chunks = read_timed(c, 2.1)
    when, data = [], b""
    for t, b in chunks:
        when += [t] * len(b)
        data += b
    dec = pd4.Pd4Decoder()
    recs = dec.feed(data)
    # 2.1 s at 4 Hz: 8 or 9 (fewer if this machine starves the runner thread: the
    # emulator then drops the pings it missed, as a busy instrument would)
    assert 6 <= len(recs) <= 9 and dec.stats.bytes_skipped == 0 and dec.buffered == 0
    assert all(not r.pd5 for r in recs)
    starts = when[::47]  # PD4 records are 47 bytes, back to back from the first byte
    period = statistics.median(np.diff(starts))
    assert period == pytest.approx(0.25, abs=0.01)  # the new TP


@pytest.mark.parametrize(("cb", "baud", "bits", "client"), [
    (None, 9600, 10, None), ("CB412", 9600, 11, None), ("CB511", 19200, 10, None),
    (None, 4800, 10, 4800)])
def test_pd0_bytes_take_as_long_as_the_baud_rate_says(cb, baud, bits, client):
    """225 bytes at 9600 8N1 take 234 ms. A frame's bytes that came in its first chunk were
    already there, so the span from its first to its last chunk must equal
    (225 - bytes in the first chunk) x bits / baud, over frames whose first chunk holds at
    most 45 bytes (20 %). Tolerance: 8 ms + 3 % for the best of the 3-5 frames read, 25 ms
    + 10 % for their median (the runner writes every 2-5 ms; a CPU-starved thread delays
    chunks). Last case: the runner paces at the
    baud the client set on the pty (termios), 4800, not the device's 9600."""
    with dvl_on_pty(client_baud=client, baud_source="client" if client else "device",
                    start_mode="command" if cb else "pinging") as (runner, c):
        if cb:
            c.timeout = 2.0  # command answers complete even on a loaded machine
            c.write(cb.encode() + b"\r")
            c.read_until(b"\r\n>")
            c.baudrate = baud
            c.write(b"CS\r")
            assert c.read_until(b"\r\n") == b"CS\r\n"
            c.timeout = 0.05
        chunks = read_timed(c, 2.3 if baud > 4800 else 2.6)
    # frames are back to back from the first byte: frame k is bytes [225 k, 225 k + 225)
    when, data = [], b""
    for t, b in chunks:
        when += [t] * len(b)
        data += b
    n = len(data) // 225
    assert n >= 3
    errors, firsts = [], []
    for k in range(n):
        frame = data[225 * k:225 * (k + 1)]
        assert pd0.decode(frame).bottom is not None
        first, last = when[225 * k], when[225 * k + 224]
        in_first = sum(1 for x in when[225 * k:225 * (k + 1)] if x == first)
        expected = (225 - in_first) * bits / baud
        errors.append((last - first) - expected)
        firsts.append(in_first)
    # a starved thread only ever makes a frame look late: the best frame must match the
    # baud rate closely, the median loosely (without pacing every error is -expected)
    # only frames that really arrived spread out count (unpaced, a frame comes in one chunk)
    frame_s = 225 * bits / baud
    spread = [e for e, f in zip(errors, firsts, strict=True) if f <= 45]
    assert spread, f"no frame arrived paced: bytes in first chunk {firsts}"
    assert min(abs(e) for e in spread) < 0.008 + 0.03 * frame_s, errors
    assert abs(statistics.median(spread)) < 0.025 + 0.1 * frame_s, errors
    assert 225 * bits / baud > (0.2 if baud == 9600 else 0.1)


@pytest.mark.parametrize("thread", [False, True])
def test_host_driver_configures_streams_and_reports_health(thread):
    with dvl_on_pty() as (runner, c):
        c.close()  # the host opens its own connection
        host = DvlHost(runner.port.path, output_format="PD0", commands=["TP00:00.50", "BX0300"],
                       silence_timeout_s=0.5, rate_window_s=2.0)
        try:
            banner = host.configure(start=False)
            assert "WorkHorse Broadband ADCP Version 50.40" in banner
            assert runner.device.settings["max_depth_dm"] == 300
            assert host.command("TP?").startswith("TP 00:00.50")
            with pytest.raises(CommandFailed, match="ERR 006"):
                host.command("BX5")  # out of range: the instrument's ERR answer
            host.start(thread)
            samples = []
            end = time.monotonic() + 2.1
            while time.monotonic() < end:
                samples += host.drain() if thread else host.poll()
                time.sleep(0.02)
            h = host.health()
            assert 3 <= len(samples) <= 5 and h.frames_ok == len(samples)
            assert h.rate_hz == pytest.approx(2.0, abs=0.6) and not h.silent
            assert all(s.record.valid for s in samples)
            assert all(b.t > a.t for a, b in zip(samples, samples[1:], strict=False))
            # the vehicle's velocity from ScriptedTruth at each ping
            em = {e.index + 1: e for e in runner.device.pop_emitted()}
            for s in samples:
                true = em[s.record.ensemble].truth.ground_velocity_body
                assert s.record.velocity_body == pytest.approx(true, abs=0.012)  # 4 sigma
            runner.stop()
            time.sleep(0.7)
            if not thread:
                host.poll()
            assert host.health().silent
        finally:
            host.close()
