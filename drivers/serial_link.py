"""Serial lines by pyserial URL, both ends.

Host side: :func:`open_serial` opens any pyserial URL (a pty path, ``/dev/ttyUSB0``,
``socket://``, ``rfc2217://``, ``loop://``, and this project's ``tcplisten://HOST:PORT``,
the listening end of ``socket://``: :mod:`drivers.urlhandler.protocol_tcplisten`) with the
framing the instrument uses. The same host driver reads an emulator on a pty and a real
instrument on a USB adapter, unchanged.

Device side: :class:`SerialPort` puts an emulator on such a URL with the interface of
:class:`drivers.pty.PtyPort` (:class:`DevicePort`: ``path``, non-blocking ``read`` and
``write``, ``wait``, ``client_baud``, ``close``), so :class:`drivers.pty.DeviceRunner` pumps
a device on a real port exactly as on a pty (the ArduPilot ``sim:`` / ``uart:`` switch).
A port that breaks while in use (a USB adapter unplugged, a TCP peer gone: pyserial raises)
is logged and reopened every :attr:`SerialPort.REOPEN_S` s until it returns; meanwhile
reads give nothing and writes are dropped (counted by the runner as bytes dropped).
"""

from __future__ import annotations

import select
import socket
import sys
import time
from collections.abc import Callable
from typing import Protocol

import serial

from drivers.device import bits_per_byte

_PARITY = {"N": serial.PARITY_NONE, "E": serial.PARITY_EVEN, "O": serial.PARITY_ODD}
_STOP = {"1": serial.STOPBITS_ONE, "2": serial.STOPBITS_TWO}
_HANDLERS = "drivers.urlhandler"


def open_serial(url: str, baud: int = 9600, framing: str = "8N1",
                timeout: float | None = 0.05, **kwargs: object) -> serial.SerialBase:
    """Open ``url`` at ``baud`` (bit/s) with ``framing`` ('8N1', '8N2', ...); ``timeout`` s
    for reads. Raises ValueError naming the bad argument, serial.SerialException if the
    port cannot be opened."""
    bits_per_byte(framing)  # validates
    if int(baud) <= 0:
        raise ValueError(f"baud must be > 0, got {baud}")
    if _HANDLERS not in serial.protocol_handler_packages:  # pyserial's registry of schemes
        serial.protocol_handler_packages.append(_HANDLERS)
    return serial.serial_for_url(
        url, baudrate=int(baud), bytesize=int(framing[0]), parity=_PARITY[framing[1]],
        stopbits=_STOP[framing[2]], timeout=timeout, **kwargs)


class DevicePort(Protocol):
    """The device side of a serial line, as :class:`drivers.pty.DeviceRunner` uses it."""

    path: str

    def read(self, n: int = 4096) -> bytes:
        """Bytes the far end wrote, b'' if none (never blocks)."""

    def write(self, data: bytes) -> int:
        """Bytes accepted of ``data`` (the rest is dropped; never blocks)."""

    def wait(self, timeout: float, write: bool = False) -> None:
        """Return when readable (writable if ``write``) or after ``timeout`` s."""

    def client_baud(self) -> int | None:
        """The baud rate the line runs at, as far as the port knows (bit/s)."""

    def close(self) -> None:
        """Close the port (idempotent)."""


class SerialPort:
    """The device side of a line opened by pyserial URL (module docstring).

    ``url``: any pyserial URL; ``baud`` (bit/s) and ``framing``: the instrument's line
    settings (ignored by ``socket://`` and ``tcplisten://``); device paths are locked
    exclusively (a port another program holds is refused as busy). ``log``: where the
    loss and return of the port are reported (default: stderr). The first open raises
    ``serial.SerialException`` (or ValueError) naming the port; later losses do not raise.
    """

    #: s between attempts to reopen a lost port
    REOPEN_S = 0.5

    def __init__(self, url: str, baud: int = 9600, framing: str = "8N1", *,
                 log: Callable[[str], None] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.path = url
        self.baud, self.framing = int(baud), framing
        self.log = log or (lambda text: print(text, file=sys.stderr, flush=True))
        self.clock = clock
        self.closed = False
        self.losses = 0
        self.reopens = 0
        self._retry_at = 0.0
        self._ser: serial.SerialBase | None = self._open()

    def _open(self) -> serial.SerialBase:
        ser = open_serial(self.path, self.baud, self.framing, timeout=0, write_timeout=0,
                          exclusive=True)
        sock = getattr(ser, "_socket", None)  # socket:// (pyserial sets no TCP_NODELAY):
        if isinstance(sock, socket.socket):  # paced bytes go out in small writes, which
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # Nagle would hold
        return ser

    @property
    def connected(self) -> bool:
        """True while the port is open (False between a loss and its return)."""
        return self._ser is not None

    def _live(self) -> serial.SerialBase | None:
        """The open port, reopening a lost one when its retry time has come."""
        if self._ser is None and not self.closed and self.clock() >= self._retry_at:
            try:
                self._ser = self._open()
            except (serial.SerialException, OSError, ValueError):
                self._retry_at = self.clock() + self.REOPEN_S
            else:
                self.reopens += 1
                self.log(f"port {self.path}: reopened")
        return self._ser

    def _lost(self, exc: BaseException) -> None:
        self.losses += 1
        self.log(f"port {self.path}: lost ({exc}); reopening every {self.REOPEN_S:g} s")
        ser, self._ser = self._ser, None
        self._retry_at = self.clock() + self.REOPEN_S
        try:
            ser.close()
        except Exception:
            pass

    def _fd(self, ser: serial.SerialBase) -> int | None:
        try:
            return ser.fileno()
        except (AttributeError, NotImplementedError, OSError, serial.SerialException):
            return None

    def read(self, n: int = 4096) -> bytes:
        ser = self._live()
        if ser is None:
            return b""
        try:
            return ser.read(n)
        except (serial.SerialException, OSError) as exc:
            self._lost(exc)
            return b""

    def write(self, data: bytes) -> int:
        ser = self._live()
        if ser is None or not data:
            return 0
        try:
            fd = self._fd(ser)
            if fd is not None and not select.select([], [fd], [], 0)[1]:
                return 0  # the far end is not taking bytes (pyserial would spin)
            return int(ser.write(data) or 0)
        except (serial.SerialException, OSError) as exc:
            self._lost(exc)
            return 0

    def wait(self, timeout: float, write: bool = False) -> None:
        ser = self._live()
        fd = None if ser is None else self._fd(ser)
        if fd is None:
            time.sleep(max(0.0, timeout))
            return
        try:
            select.select([] if write else [fd], [fd] if write else [], [], max(0.0, timeout))
        except (OSError, ValueError):
            time.sleep(max(0.0, timeout))

    def client_baud(self) -> int | None:
        return self.baud

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except Exception:
                pass

    def __enter__(self) -> SerialPort:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
