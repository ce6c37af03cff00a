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
def dvl_on_pty(**cfg) -> Iterator[tuple[DeviceRunner, object]]:
    """A DVL runner on a pty and a pyserial client; checks nothing is left behind."""
    fds, threads = len(os.listdir("/proc/self/fd")), threading.active_count()
    dev = WorkhorseNavigator(cfg, np.random.default_rng(1))
    port = PtyPort()
    client = open_serial(port.path, dev.baud, dev.settings["framing"], timeout=0.05)
    runner = DeviceRunner(dev, port, truth=ScriptedTruth()).start()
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


def bursts(chunks: list[tuple[float, bytes]], gap: float = 0.05) -> list[list[tuple[float, bytes]]]:
    """Group chunks separated by less than ``gap`` s (one frame each at these rates)."""
    groups: list[list[tuple[float, bytes]]] = []
    for t, b in chunks:
        if groups and t - groups[-1][-1][0] < gap:
            groups[-1].append((t, b))
        else:
            groups.append([(t, b)])
    return groups


def test_scripted_session_soft_break_rate_format_start():
    with dvl_on_pty() as (runner, c):
        time.sleep(0.6)  # pinging PD0 at 2 Hz from power-on
        c.reset_input_buffer()
        c.timeout = 1.0
        c.write(b"===")
        got = c.read_until(b"All Rights Reserved.\r\n>")
        # the banner may follow the tail of an ensemble that was on the line
        assert got.endswith(BANNER.encode() + b">")
        c.reset_input_buffer()
        script = [(b"TP00:00.25\r", b"TP00:00.25\r\n>"), (b"PD4\r", b"PD4\r\n>"),
                  (b"TP?\r", b"TP?\r\nTP 00:00.25 --------- Time per Ping (min:sec.sec/100)\r\n>"),
                  (b"PD9\r", b"PD9\r\nERR 006:  VALUE OUT OF RANGE\r\n>"),
                  (b"CS\r", b"CS\r\n")]
        for cmd, answer in script:
            c.write(cmd)
            assert c.read_until(answer[-2:] if answer.endswith(b">") else b"\r\n") == answer
        chunks = read_timed(c, 2.1)
    frames = bursts(chunks)
    data = b"".join(b for _, b in chunks)
    dec = pd4.Pd4Decoder()
    recs = dec.feed(data)
    assert len(recs) in (8, 9) and dec.stats.bytes_skipped == 0 and dec.buffered == 0
    assert all(not r.pd5 for r in recs)
    starts = [g[0][0] for g in frames]
    period = statistics.median(np.diff(starts))
    assert period == pytest.approx(0.25, abs=0.01)  # the new TP


@pytest.mark.parametrize(("cb", "baud", "bits"), [(None, 9600, 10), ("CB412", 9600, 11),
                                                   ("CB511", 19200, 10)])
def test_pd0_bytes_take_as_long_as_the_baud_rate_says(cb, baud, bits):
    """225 bytes at 9600 8N1 take 234 ms. The first chunk's bytes are already there when it
    arrives, so the span first -> last chunk must equal (225 - first chunk) x bits / baud.
    Tolerance: 8 ms + 3 % (the runner writes every 2-5 ms; scheduler jitter)."""
    with dvl_on_pty() as (runner, c):
        if cb:
            c.write(b"===")
            c.read_until(b">")
            c.write(cb.encode() + b"\r")
            c.read_until(b"\r\n>")
            c.baudrate = baud
            c.write(b"CS\r")
            c.read_until(b"\r\n")
        chunks = read_timed(c, 1.6)
    groups = [g for g in bursts(chunks) if sum(len(b) for _, b in g) == 225]
    assert len(groups) >= 2
    for g in groups:
        assert pd0.decode(b"".join(b for _, b in g)).bottom is not None
        span = g[-1][0] - g[0][0]
        expected = (225 - len(g[0][1])) * bits / baud
        assert span == pytest.approx(expected, abs=0.008 + 0.03 * expected)
    assert expected > 0.2 if baud == 9600 else expected > 0.1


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
            assert len(samples) in (3, 4, 5) and h.frames_ok == len(samples)
            assert h.rate_hz == pytest.approx(2.0, abs=0.5) and not h.silent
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
