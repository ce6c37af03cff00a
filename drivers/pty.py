"""Virtual serial ports: a pty pair per device, and a runner pacing bytes at the baud rate.

The device side holds the pty master; any client (pyserial, minicom, a real driver) opens
:attr:`PtyPort.path`, the slave. A pty does not throttle by baud rate, so
:class:`PacedWriter` releases byte k of the output no earlier than the time it would have
finished crossing a real line: ``t_start + (k + 1) * bits_per_byte / baud``.

Limits of a pty (Linux): a hardware BREAK sent by the client (pyserial ``send_break``,
``tcsendbreak``) is not delivered to the master in any form, not even in packet mode, so
emulated devices wake on their in-band sequence (RDI ``===``, SonTek ``+++``);
:meth:`DeviceRunner.send_break` injects a BREAK from inside the process. pyserial's ``open``
flushes the input queue: bytes written before the client opened are lost (as on a real
line with nobody listening). Modem lines (DTR, CTS) raise ENOTTY on a pty.
"""

from __future__ import annotations

import errno
import os
import select
import termios
import threading
import time
import tty
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from drivers.device import DeviceEmulator
from drivers.serial_link import DevicePort
from drivers.truth import InstrumentTruth

_SPEEDS = {getattr(termios, f"B{b}"): b for b in (
    50, 75, 110, 134, 150, 200, 300, 600, 1200, 1800, 2400, 4800, 9600, 19200, 38400, 57600,
    115200, 230400, 460800, 921600) if hasattr(termios, f"B{b}")}


class PtyPort:
    """A pty pair: the device reads/writes the master; clients open :attr:`path` (slave).

    The slave fd stays open for the port's life so master reads never fail with EIO when no
    client is attached. Both ends are raw (no echo, no line buffering). Non-blocking master.
    """

    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        tty.setraw(self.master)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self._slave)
        self.closed = False

    def fileno(self) -> int:
        """The master fd (for select)."""
        return self.master

    def read(self, n: int = 4096) -> bytes:
        """Bytes the client wrote, or b'' if none are waiting (never blocks)."""
        try:
            return os.read(self.master, n)
        except BlockingIOError:
            return b""
        except OSError as exc:
            if exc.errno == errno.EIO:
                return b""
            raise

    def write(self, data: bytes) -> int:
        """Write to the client; returns bytes accepted (the rest did not fit the pty buffer:
        nobody is reading, as a real line drops bytes into a receiver that is not there)."""
        try:
            return os.write(self.master, data)
        except BlockingIOError:
            return 0
        except OSError as exc:
            if exc.errno == errno.EIO:
                return 0
            raise

    def wait(self, timeout: float, write: bool = False) -> None:
        """Return when the client wrote something (room for output if ``write``) or after
        ``timeout`` s."""
        select.select([] if write else [self.master], [self.master] if write else [], [],
                      max(0.0, timeout))

    def client_baud(self) -> int | None:
        """The output baud rate the client set on the slave (termios), None if unknown."""
        try:
            speed = termios.tcgetattr(self._slave)[5]
        except termios.error:
            return None
        return _SPEEDS.get(speed)

    def close(self) -> None:
        """Close both ends (idempotent)."""
        if self.closed:
            return
        self.closed = True
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> PtyPort:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PacedWriter:
    """Sans-IO pacing of a byte stream at a baud rate (no clock of its own).

    ``push(data, now)`` queues bytes: they start on the line when it is free;
    ``due(now, baud, bits)`` returns the bytes that have completely crossed the line by
    ``now`` (s). The line stays busy across pushes, so back-to-back frames are paced too.
    """

    def __init__(self) -> None:
        self._q: deque[bytearray] = deque()
        self._free_at = 0.0  # s: when the last queued byte finishes
        self._head_start = 0.0  # s: when the first queued byte started
        self.queued = 0

    def push(self, data: bytes, now: float, baud: int, bits: int) -> None:
        if not data:
            return
        tb = bits / baud
        if not self._q:
            self._head_start = max(now, self._free_at)
            self._free_at = self._head_start
        self._q.append(bytearray(data))
        self._free_at += len(data) * tb
        self.queued += len(data)

    def due(self, now: float, baud: int, bits: int) -> bytes:
        if not self._q:
            return b""
        tb = bits / baud
        n = int((now - self._head_start) / tb + 1e-9)
        if n <= 0:
            return b""
        n = min(n, self.queued)
        out = bytearray()
        while len(out) < n:
            head = self._q[0]
            take = n - len(out)
            if take >= len(head):
                out += head
                self._q.popleft()
            else:
                out += head[:take]
                del head[:take]
        self.queued -= n
        self._head_start += n * tb
        return bytes(out)

    def clear(self) -> int:
        """Drop every queued byte; returns how many."""
        n = self.queued
        self._q.clear()
        self.queued = 0
        self._free_at = self._head_start  # the line is free after the byte being sent
        return n

    def next_due(self, baud: int, bits: int) -> float | None:
        """Time the next queued byte completes, None if empty."""
        return self._head_start + bits / baud if self._q else None


@dataclass
class RunnerStats:
    """Transport counters of one device runner (bytes)."""

    bytes_in: int = 0
    bytes_out: int = 0
    bytes_dropped: int = 0  # written while the pty buffer was full (nobody reading)
    bytes_overrun: int = 0  # device output dropped because the line was max_backlog_s behind
    bytes_discarded: int = 0  # queued output dropped when the device woke (BREAK / ===)


class DeviceRunner:
    """Pumps one :class:`DeviceEmulator` on one port in a thread: a :class:`PtyPort` or any
    :class:`drivers.serial_link.DevicePort` (:class:`drivers.serial_link.SerialPort`: a real
    serial port or a pyserial URL).

    Every ``tick`` s (or as soon as the client writes): bytes from the client go to
    ``device.receive``; ``truth(t)`` (if given) goes to ``device.set_truth``; ``device.poll``'s
    output is queued; bytes are written paced at the device's baud (``baud_source='client'``
    paces at the baud the client set instead). ``t`` is seconds since :meth:`start`.
    ``tap(data, t)`` sees every byte written (for capture). When more than ``max_backlog_s``
    of bytes wait for the line (output rate above the line's capacity), new frames are
    dropped and counted in ``stats.bytes_overrun``. :meth:`stop` joins the thread.
    """

    #: s, shortest wait between paced writes while bytes are queued
    MIN_CHUNK_S = 0.002

    def __init__(
        self,
        device: DeviceEmulator,
        port: DevicePort,
        *,
        truth: Callable[[float], InstrumentTruth] | None = None,
        tick: float = 0.005,
        baud_source: str = "device",
        tap: Callable[[bytes, float], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
        max_backlog_s: float = 1.0,
    ) -> None:
        if baud_source not in ("device", "client"):
            raise ValueError(f"baud_source must be 'device' or 'client', got {baud_source!r}")
        if not tick > 0:
            raise ValueError(f"tick must be > 0 s, got {tick}")
        self.device = device
        self.port = port
        self.truth = truth
        self.tick = tick
        self.baud_source = baud_source
        self.tap = tap
        self.clock = clock
        self.max_backlog_s = max_backlog_s
        self.stats = RunnerStats()
        self.writer = PacedWriter()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._t0 = 0.0
        self._break_requested = False
        self._stop_pinging = False
        self.error: BaseException | None = None

    def baud(self) -> int:
        if self.baud_source == "client":
            return self.port.client_baud() or self.device.baud
        return self.device.baud

    def now(self) -> float:
        """Seconds since start."""
        return self.clock() - self._t0

    def start(self) -> DeviceRunner:
        self._t0 = self.clock()
        self._thread = threading.Thread(target=self._run, name=f"dev-{self.device.name}",
                                        daemon=True)
        self._thread.start()
        return self

    def send_break(self) -> None:
        """Inject a hardware BREAK (a pty cannot carry one from the client)."""
        with self._lock:
            self._break_requested = True

    def stop_pinging(self) -> None:
        """Stop the device's ping schedule at the runner's next pass (within ``tick`` s):
        bytes already queued still cross the line, no new frame starts."""
        with self._lock:
            self._stop_pinging = True

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                raise RuntimeError(f"runner for {self.device.name} did not stop")
            self._thread = None

    def __enter__(self) -> DeviceRunner:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        dev, port, w = self.device, self.port, self.writer
        try:
            while not self._stop.is_set():
                t = self.now()
                bits = dev.bits_per_byte
                out = bytearray()
                with self._lock:
                    brk, self._break_requested = self._break_requested, False
                    halt, self._stop_pinging = self._stop_pinging, False
                if halt:
                    dev.stop()
                if brk:
                    out += dev.send_break(t)
                data = port.read()
                if data:
                    self.stats.bytes_in += len(data)
                    out += dev.receive(data, t)
                if dev.discard_output:  # woken: the frame being sent stops mid-way
                    self.stats.bytes_discarded += w.clear()
                    dev.discard_output = False
                if self.truth is not None:
                    dev.set_truth(self.truth(t))
                polled = dev.poll(t)
                baud = self.baud()
                if polled and w.queued * bits / baud > self.max_backlog_s:
                    # the line cannot keep up with the output rate: drop the new frame
                    self.stats.bytes_overrun += len(polled)
                    polled = b""
                out += polled
                w.push(bytes(out), t, baud, bits)
                chunk = w.due(self.now(), baud, bits)
                if chunk:
                    n = port.write(chunk)
                    self.stats.bytes_out += n
                    self.stats.bytes_dropped += len(chunk) - n
                    if self.tap is not None:
                        self.tap(chunk[:n], t)
                wait = self.tick
                nd = w.next_due(baud, bits)
                if nd is not None:  # a few ms of bytes per write, not one wake-up per byte
                    wait = min(wait, max(self.MIN_CHUNK_S, nd - self.now()))
                ne = dev.next_event_time()
                if ne is not None:
                    wait = min(wait, max(0.0, ne - self.now()))
                if wait > 0:
                    port.wait(wait)
        except BaseException as exc:  # reported by the owner (serve prints it)
            self.error = exc
