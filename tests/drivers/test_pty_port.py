"""PtyPort and DeviceRunner on a real pty: slave path usable by pyserial, no EIO without a
client, client baud via termios, clean stop (no thread or fd left behind)."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest
import serial

from drivers.device import CommandShell, DeviceEmulator
from drivers.pty import DeviceRunner, PtyPort
from drivers.serial_link import open_serial
from drivers.truth import ScriptedTruth


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


@pytest.fixture
def no_leaks():
    fds, threads = open_fds(), threading.active_count()
    yield
    deadline = time.monotonic() + 2
    while threading.active_count() > threads and time.monotonic() < deadline:
        time.sleep(0.01)
    assert threading.active_count() == threads, "a thread was left running"
    assert open_fds() == fds, "a file descriptor was left open"


class Echo(DeviceEmulator):
    """Answers typed lines; streams a counter line every 0.1 s."""

    name = "echo"
    DEFAULTS = {**DeviceEmulator.DEFAULTS, "start_mode": "command"}

    def __init__(self, config, rng):
        super().__init__(config, rng)
        self.shell = CommandShell({"PING": lambda a: "PONG " + a})

    def ping_period_s(self):
        return 0.1

    def _ping(self, t):
        self._record(t, 6, {})
        return b"tick\r\n"


def test_port_without_client_never_raises(no_leaks):
    with PtyPort() as port:
        assert port.path.startswith("/dev/pts/")
        assert port.read() == b""
        sent = sum(port.write(b"x" * 4096) for _ in range(100))
        assert 0 < sent < 409600  # the pty buffer fills, nothing raises
        c = serial.Serial(port.path, 9600, timeout=0.1)
        c.close()
        assert port.read() == b""  # after the client left: still no EIO
    port.close()  # idempotent


def test_client_baud_is_read_from_termios(no_leaks):
    with PtyPort() as port:
        c = open_serial(port.path, 19200, "8N2")
        try:
            assert port.client_baud() == 19200
            c.baudrate = 4800
            assert port.client_baud() == 4800
        finally:
            c.close()


def test_runner_serves_commands_over_pyserial_and_stops_cleanly(no_leaks):
    dev = Echo(None, np.random.default_rng(0))
    with PtyPort() as port:
        c = open_serial(port.path, 9600, timeout=0.5)
        try:
            with DeviceRunner(dev, port, truth=ScriptedTruth()) as runner:
                c.write(b"ping 42\r")
                got = c.read_until(b">")
                assert got == b"ping 42\r\nPONG 42\r\n>"
                runner.send_break()  # injected BREAK: base wake() answers the prompt
                assert c.read_until(b">") == b"\r\n>"
            assert runner.error is None and runner.stats.bytes_in == 8
        finally:
            c.close()


def test_runner_refuses_bad_options():
    dev = Echo(None, np.random.default_rng(0))
    with PtyPort() as port:
        with pytest.raises(ValueError, match="baud_source"):
            DeviceRunner(dev, port, baud_source="wire")
        with pytest.raises(ValueError, match="tick"):
            DeviceRunner(dev, port, tick=0)
