"""ADV, TCM2 and aux devices through pyserial on ptys: scripted command sessions, host
drivers, frames at the configured rates, link health.  Every pty and thread is closed and
checked gone at the end of each test."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress

import numpy as np
import pytest
import serial

from drivers import adv, aux, tcm2
from drivers.adv_device import AdvEmulator
from drivers.aux_device import BatteryEmulator, DepthEmulator, LeakEmulator
from drivers.device import DeviceEmulator
from drivers.host_adv import AdvHost
from drivers.host_aux import AuxHost
from drivers.host_link import CommandFailed, HostDriver
from drivers.host_tcm2 import Tcm2Host
from drivers.pty import DeviceRunner, PtyPort
from drivers.serial_link import open_serial
from drivers.tcm2_device import Tcm2Emulator
from drivers.truth import ScriptedTruth


@contextmanager
def on_pty(*devices: DeviceEmulator) -> Iterator[list[str]]:
    """Run devices on ptys (scripted truth); yield slave paths; check cleanup after."""
    before = set(threading.enumerate())
    ports = [PtyPort() for _ in devices]
    runners = [DeviceRunner(d, p, truth=ScriptedTruth()).start()
               for d, p in zip(devices, ports, strict=True)]
    try:
        yield [p.path for p in ports]
    finally:
        for r in runners:
            r.stop()
            assert r.error is None, r.error
        for p in ports:
            p.close()
            with pytest.raises(OSError):
                os.fstat(p.master)
        assert set(threading.enumerate()) <= before


def read_until(ser: serial.SerialBase, pattern: bytes, timeout: float = 3.0) -> bytes:
    buf = bytearray()
    deadline = time.monotonic() + timeout
    while pattern not in buf:
        assert time.monotonic() < deadline, f"no {pattern!r} in {bytes(buf[-120:])!r}"
        buf += ser.read(max(1, ser.in_waiting))
    return bytes(buf)


def rate_of(stamps: list[float]) -> float:
    return (len(stamps) - 1) / (stamps[-1] - stamps[0])


def test_adv_scripted_session_through_pyserial() -> None:
    dev = AdvEmulator({}, np.random.default_rng(0))
    with on_pty(dev) as (path,):
        ser = open_serial(path, 9600, "8N2", timeout=0.05)
        try:
            time.sleep(0.8)
            dec = adv.AdvDecoder()
            assert len(dec.feed(ser.read(ser.in_waiting))) >= 3  # 6 Hz binary from power-on
            ser.write(b"+++")
            banner = read_until(ser, b"Command Mode\r\n>")
            assert b"SonTek ADVOcean" in banner
            ser.write(b"SampleRate 12\r")
            assert read_until(ser, b">") == b"SampleRate 12\r\nOK\r\n>"
            ser.write(b"OutFormat ASCII\r")
            assert read_until(ser, b">") == b"OutFormat ASCII\r\nOK\r\n>"
            ser.write(b"VelRange 500\r")
            assert read_until(ser, b">") == b"VelRange 500\r\nOK\r\n>"
            ser.write(b"Bogus\r")
            assert read_until(ser, b">") == b"Bogus\r\nERROR: Unknown command: Bogus\r\n>"
            ser.write(b"Start\r")
            first = read_until(ser, b"Start\r\nOK\r\n")
            assert first == b"Start\r\nOK\r\n"
            dec = adv.AdvAsciiDecoder()
            stamps, recs = [], []
            t_end = time.monotonic() + 2.5
            while time.monotonic() < t_end:
                got = dec.feed(ser.read(max(1, ser.in_waiting)))
                stamps += [time.monotonic()] * len(got)
                recs += got
        finally:
            ser.close()
    assert dec.stats.frames_bad == 0
    assert len(recs) >= 25
    assert np.diff([r.sample_number for r in recs]).tolist() == [1] * (len(recs) - 1)
    assert rate_of(stamps) == pytest.approx(12.0, rel=0.08)


def test_adv_host_driver_configures_and_streams() -> None:
    dev = AdvEmulator({}, np.random.default_rng(1))
    with on_pty(dev) as (path,):
        with AdvHost(path, silence_timeout_s=0.6) as host:
            host.configure(out_format="BINARY", sample_rate_hz=10.0, velocity_range_cm_s=20)
            recs = host.wait_records(20, timeout=5.0)
            health = host.health()
            assert health.frames_bad == 0 and not health.silent
            assert health.rate_hz == pytest.approx(10.0, rel=0.15)
            assert rate_of([r.t for r in recs]) == pytest.approx(10.0, rel=0.08)
            # scripted water velocity exceeds 20 cm/s at times: saturated and flagged
            vx = np.array([r.record.velocity_m_s[0] for r in recs])
            flags = np.array([r.record.clipped[0] for r in recs])
            assert np.all(np.abs(vx) <= 0.2 + 1e-12)
            # a sample flagged clipped sits at the range limit; an unflagged one may reach
            # the limit only by quantisation of an in-range value, never exceed it
            assert flags.any() and not flags.all()
            assert np.allclose(np.abs(vx[flags]), 0.2)
            assert np.all(np.abs(vx[~flags]) <= 0.2 + 1e-12)
            with pytest.raises(CommandFailed, match="SampleRate 30"):
                host.configure(sample_rate_hz=30.0)
            host.command("SampleRate 8")  # still in command mode after the refusal
            host.start()
            assert len(host.wait_records(5, timeout=3.0)) >= 5
    with AdvHost("loop://", silence_timeout_s=0.2) as quiet:  # nothing talks: silence
        quiet.start_stream()
        time.sleep(0.3)
        h = quiet.health()
        assert h.frames_ok == 0 and h.silent and h.silence_s >= 0.3


def test_link_health_reports_silence_when_the_device_stops() -> None:
    dev = DepthEmulator({}, np.random.default_rng(2))
    with on_pty(dev) as (path,):
        with AuxHost(path, silence_timeout_s=0.5) as host:
            host.configure(rate_hz=20.0)
            assert len(host.wait_records(10, 3.0)) >= 10
            assert not host.health().silent
            host.stop_stream()
            host.command("STOP")
            host.start_stream()
            time.sleep(0.9)
            h = host.health()
            assert h.silent and h.silence_s > 0.5 and h.rate_hz < 2.0


def test_tcm2_host_driver_and_queries() -> None:
    dev = Tcm2Emulator({}, np.random.default_rng(3))
    with on_pty(dev) as (path,):
        with Tcm2Host(path) as host:
            host.configure(rate_hz=16.0, start=False)
            one = host.query("s?")
            word = tcm2.decode(one.strip().split(b"\r\n")[-1] + b"\r\n")
            assert word.heading_deg is not None and word.error == 0
            assert host.query("sp?").strip() == b"sp=16"
            with pytest.raises(CommandFailed, match="E002"):
                host.command("sp=99")
            host.command("go")
            host.start_stream()
            recs = host.wait_records(30, timeout=5.0)
            assert rate_of([r.t for r in recs]) == pytest.approx(16.0, rel=0.08)
            assert host.health().frames_bad == 0
            for r in recs:  # scripted heading is 90 +/- 2 deg
                assert abs(r.record.heading_deg - 90.0) < 2.0 + 1.0
            host.configure(rate_hz=4.0, output="n")
            recs = host.wait_records(6, timeout=4.0)
            assert all(r.record.nmea for r in recs)
            assert rate_of([r.t for r in recs]) == pytest.approx(4.0, rel=0.1)


def test_three_aux_devices_at_their_rates() -> None:
    devs = [DepthEmulator({}, np.random.default_rng(4)), LeakEmulator({}, np.random.default_rng(5)),
            BatteryEmulator({}, np.random.default_rng(6))]
    rates = [10.0, 4.0, 5.0]
    with on_pty(*devs) as paths:
        hosts: list[HostDriver[aux.AuxReading]] = [AuxHost(p) for p in paths]
        try:
            for h, r in zip(hosts, rates, strict=True):
                h.command("ID?", ok=rb"\(emulated\)\r\n")
                h.configure(rate_hz=r)
            time.sleep(2.2)
            got = [h.drain() for h in hosts]
        finally:
            for h in hosts:
                with suppress(Exception):
                    h.close()
    kinds = (aux.DepthReading, aux.LeakReading, aux.BatteryReading)
    for recs, rate, kind in zip(got, rates, kinds, strict=True):
        assert recs and all(isinstance(r.record, kind) for r in recs)
        assert rate_of([r.t for r in recs]) == pytest.approx(rate, rel=0.1)
    assert all(not r.record.leak for r in got[1])  # type: ignore[union-attr]
    assert all(abs(r.record.depth_m - 2.0) < 0.5 for r in got[0])  # type: ignore[union-attr]


def test_poll_mode_without_a_reader_thread() -> None:
    """A periodic task (8 Hz) polls the ADV: every sample once, in order, no thread."""
    dev = AdvEmulator({}, np.random.default_rng(8))
    with on_pty(dev) as (path,):
        with AdvHost(path) as host:
            n_threads = threading.active_count()
            host.configure(sample_rate_hz=6.0, thread=False)
            assert threading.active_count() == n_threads
            recs = []
            t_end = time.monotonic() + 2.6
            while time.monotonic() < t_end:
                recs += host.poll()
                time.sleep(0.125)
            nums = [r.record.sample_number for r in recs]
            assert len(recs) >= 13 and np.diff(nums).tolist() == [1] * (len(nums) - 1)
            assert host.health().rate_hz == pytest.approx(6.0, rel=0.25)
