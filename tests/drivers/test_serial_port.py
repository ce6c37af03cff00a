"""SerialPort: the device side on a pyserial URL (here tcplisten://, the host on
socket://), with the PtyPort interface: dropped bytes without a far end, loss logged,
reopened when the far end returns; a DeviceRunner pumps an emulator on it and the host
driver configures and reads it exactly as on a pty."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest
import serial

from drivers.adv_device import AdvEmulator
from drivers.host_adv import AdvHost
from drivers.pty import DeviceRunner
from drivers.serial_link import SerialPort
from drivers.truth import ScriptedTruth
from drivers.zenoh_config import free_tcp_port


def _until(pred, timeout: float = 3.0) -> None:
    end = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < end, "condition not met in time"
        time.sleep(0.01)


def test_tcplisten_line_drops_without_peer_and_reopens_after_loss():
    logs: list[str] = []
    port = free_tcp_port()
    url = f"tcplisten://127.0.0.1:{port}"
    with SerialPort(url, 9600, "8N1", log=logs.append) as sp:
        assert sp.write(b"nobody there") == 0  # a line with no far end loses its bytes
        assert sp.read() == b""
        c = socket.create_connection(("127.0.0.1", port), timeout=2)
        c.sendall(b"===")
        buf = bytearray()
        _until(lambda: buf.extend(sp.read()) or bytes(buf) == b"===")
        c.settimeout(2)
        assert sp.write(b"banner>") == 7 and c.recv(64) == b"banner>"
        c.close()  # the far end goes away
        _until(lambda: (sp.read(), sp.losses)[1] == 1)
        assert not sp.connected and "lost" in logs[-1] and url in logs[-1]
        assert sp.write(b"x") == 0  # unplugged: dropped, no exception
        time.sleep(SerialPort.REOPEN_S + 0.1)
        sp.read()  # the retry time has come: listening again
        _until(lambda: (sp.read(), sp.connected)[1])
        c2 = socket.create_connection(("127.0.0.1", port), timeout=2)
        c2.settimeout(2)
        _until(lambda: sp.write(b"back") == 4)
        assert c2.recv(64) == b"back"
        assert sp.reopens == 1 and logs[-1].endswith("reopened")
        c2.close()


def test_busy_tcp_port_and_bad_url_raise_naming_the_port():
    lst = socket.create_server(("127.0.0.1", 0))
    taken = f"tcplisten://127.0.0.1:{lst.getsockname()[1]}"
    try:
        with pytest.raises(serial.SerialException, match=taken.split("//")[1]):
            SerialPort(taken)
    finally:
        lst.close()
    with pytest.raises(serial.SerialException):
        SerialPort(f"socket://127.0.0.1:{free_tcp_port()}")  # nothing listens


def test_device_runner_on_serial_port_serves_the_dialogue_and_stream():
    """The same DeviceRunner and host driver as on a pty, over TCP."""
    before = set(threading.enumerate())
    port = free_tcp_port()
    sp = SerialPort(f"tcplisten://127.0.0.1:{port}", 9600, "8N2")
    runner = DeviceRunner(AdvEmulator({}, np.random.default_rng(3)), sp,
                          truth=ScriptedTruth()).start()
    host = AdvHost(f"socket://127.0.0.1:{port}")
    try:
        host.configure(out_format="BINARY", sample_rate_hz=10.0, velocity_range_cm_s=50,
                       thread=True)
        recs = host.wait_records(10, timeout=5.0)
        assert len(recs) >= 10
        rate = (len(recs) - 1) / (recs[-1].t - recs[0].t)
        assert 7.0 < rate < 13.0  # the configured 10 Hz
        assert runner.stats.bytes_in > 0 and runner.error is None
    finally:
        host.close()
        runner.stop()
        sp.close()
    assert set(threading.enumerate()) <= before
