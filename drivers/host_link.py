"""Generic host side of a streaming serial instrument: command transactions, a reader
thread feeding a sans-IO stream decoder, timestamped records and link health.

The instrument-specific host drivers (:mod:`drivers.host_adv`, :mod:`drivers.host_tcm2`,
:mod:`drivers.host_aux`) only add their configuration dialogue; the TCM2 and aux hosts,
whose instruments listen while they stream, share :class:`ListeningHost`.  Records come either from
a reader thread (:meth:`HostDriver.start_stream`, then :meth:`HostDriver.drain`) or, for a
periodic task without threads, from non-blocking :meth:`HostDriver.poll` calls.  Any
pyserial URL works (a pty slave path from ``devices serve``, ``/dev/ttyUSB0`` for a real
instrument).

Timestamps are host clock seconds (``clock``, default ``time.monotonic``) taken when the
read that completed the frame returned: the frame's arrival time, late by at most one read
(the serial timeout, 50 ms by default, and usually a few ms at the emulators' pacing).

Link health (:class:`LinkHealth`): the decoder's counters (cumulative), the record rate
over the last ``rate_window_s`` seconds of the current streaming session and the silence
since its last good record (or its start); ``silent`` is True when that silence exceeds
``silence_timeout_s``.
"""

from __future__ import annotations

import re
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from drivers.codec import StreamDecoder
from drivers.serial_link import open_serial

R = TypeVar("R")


class CommandFailed(RuntimeError):
    """The instrument answered a command with its error reply (message names the command)."""


@dataclass(frozen=True)
class Stamped(Generic[R]):
    """A decoded record and its host arrival time t (s, the driver's clock)."""

    t: float
    record: R


@dataclass(frozen=True)
class LinkHealth:
    """Snapshot of a link: decoder counters, record rate (Hz) over the window, silence (s)."""

    frames_ok: int
    frames_bad: int
    bytes_skipped: int
    bytes_total: int
    rate_hz: float
    silence_s: float
    silent: bool


class HostDriver(Generic[R]):
    """One instrument on one serial URL.

    url: pyserial URL; decoder: the stream decoder of the instrument's output; baud, framing:
    line settings; silence_timeout_s: silence that makes the link ``silent``; rate_window_s:
    window of the rate estimate; keep: records held for :meth:`drain` (oldest dropped).
    Use as a context manager or call :meth:`close`; :meth:`close` joins the reader thread.
    """

    def __init__(self, url: str, decoder: StreamDecoder[R], *, baud: int = 9600,
                 framing: str = "8N1", silence_timeout_s: float = 2.0,
                 rate_window_s: float = 5.0, keep: int = 10_000,
                 clock: Callable[[], float] = time.monotonic,
                 on_record: Callable[[Stamped[R]], None] | None = None) -> None:
        if not silence_timeout_s > 0:
            raise ValueError(f"silence_timeout_s must be > 0, got {silence_timeout_s}")
        if not rate_window_s > 0:
            raise ValueError(f"rate_window_s must be > 0, got {rate_window_s}")
        self.url = url
        self.decoder = decoder
        self.silence_timeout_s = silence_timeout_s
        self.rate_window_s = rate_window_s
        self.clock = clock
        self.on_record = on_record
        self.serial = open_serial(url, baud, framing, timeout=0.05)
        self._rx = bytearray()  # bytes read by a transaction after its answer
        self._records: deque[Stamped[R]] = deque(maxlen=keep)
        self._times: deque[float] = deque()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._opened = clock()
        self._last: float | None = None
        self.error: BaseException | None = None

    # -- command dialogue (reader thread stopped) -------------------------------------------
    def transact(self, data: bytes, ok: bytes, err: bytes | None = None,
                 timeout: float = 2.0, flush: bool = True) -> bytes:
        """Send data, read until regex ``ok`` (returns everything up to its end) or ``err``
        (raises CommandFailed). Bytes read after the match are kept and fed to the decoder
        when streaming starts. ``flush`` drops unread input first (stale stream bytes)."""
        if self._thread is not None:
            raise RuntimeError("transact() while streaming: call stop_stream() first")
        if flush:
            self.serial.reset_input_buffer()
            self._rx.clear()
        self.serial.write(data)
        self.serial.flush()
        ok_re, err_re = re.compile(ok), re.compile(err) if err else None
        deadline = self.clock() + timeout
        buf = self._rx
        while True:
            m_ok = ok_re.search(buf)
            m_err = err_re.search(buf) if err_re else None
            if m_err and (not m_ok or m_err.start() < m_ok.start()):
                text = m_err.group().decode("ascii", "replace").strip()
                del buf[:m_err.end()]
                raise CommandFailed(f"{data.decode('ascii', 'replace').strip()!r}: {text}")
            if m_ok:
                answer = bytes(buf[:m_ok.end()])
                del buf[:m_ok.end()]
                return answer
            if self.clock() > deadline:
                raise TimeoutError(f"{data.decode('ascii', 'replace').strip()!r}: no answer "
                                   f"matching {ok!r} in {timeout} s; got {bytes(buf[-80:])!r}")
            buf += self.serial.read(max(1, self.serial.in_waiting))

    # -- streaming ---------------------------------------------------------------------------
    def start_stream(self) -> None:
        """Start the reader thread (feeds bytes left over by the last transaction first)."""
        if self._thread is not None:
            return
        self._stop.clear()
        with self._lock:  # rate and silence are measured per streaming session
            self._last = None
            self._times.clear()
            self._opened = self.clock()
        self._thread = threading.Thread(target=self._run, name=f"host-{self.url}", daemon=True)
        self._thread.start()

    def stop_stream(self, timeout: float = 2.0) -> None:
        """Stop and join the reader thread."""
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise RuntimeError(f"reader thread of {self.url} did not stop")
        self._thread = None

    def _feed(self, data: bytes, t: float, keep: bool) -> list[Stamped[R]]:
        out = [Stamped(t, rec) for rec in self.decoder.feed(data)]
        if not out:
            return out
        with self._lock:
            for st in out:
                if keep:
                    self._records.append(st)
                self._times.append(t)
                if self.on_record is not None:
                    self.on_record(st)
            self._last = t
        return out

    def poll(self) -> list[Stamped[R]]:
        """Without a reader thread (a periodic task's call): read what has arrived, without
        blocking, and return the records it completes (bytes a transaction left over first)."""
        if self._thread is not None:
            raise RuntimeError("poll() while the reader thread streams: use drain()")
        data = bytes(self._rx)
        self._rx.clear()
        n = self.serial.in_waiting
        if n:
            data += self.serial.read(n)
        return self._feed(data, self.clock(), keep=False) if data else []

    def _run(self) -> None:
        try:
            if self._rx:
                pending = bytes(self._rx)
                self._rx.clear()
                self._feed(pending, self.clock(), keep=True)
            while not self._stop.is_set():
                data = self.serial.read(max(1, self.serial.in_waiting))
                if data:
                    self._feed(data, self.clock(), keep=True)
        except BaseException as exc:  # reported through health()/error, thread ends
            self.error = exc

    def drain(self) -> list[Stamped[R]]:
        """Records received since the last call, oldest first."""
        with self._lock:
            out = list(self._records)
            self._records.clear()
        return out

    def wait_records(self, n: int, timeout: float) -> list[Stamped[R]]:
        """Drain until at least n records arrived or timeout s passed (returns what came)."""
        out: list[Stamped[R]] = []
        deadline = self.clock() + timeout
        while len(out) < n and self.clock() < deadline:
            out += self.drain()
            if self.error is not None:
                raise RuntimeError(f"reader of {self.url} failed") from self.error
            time.sleep(0.01)
        return out + self.drain()

    def health(self) -> LinkHealth:
        """Counters, rate and silence now."""
        now = self.clock()
        with self._lock:
            while self._times and self._times[0] < now - self.rate_window_s:
                self._times.popleft()
            window = min(self.rate_window_s, now - self._opened)
            rate = len(self._times) / window if window > 0 else 0.0
            silence = now - (self._last if self._last is not None else self._opened)
            st = self.decoder.stats
            return LinkHealth(st.frames_ok, st.frames_bad, st.bytes_skipped, st.bytes_total,
                              rate, silence, silence > self.silence_timeout_s)

    # -- lifetime ----------------------------------------------------------------------------
    def close(self) -> None:
        """Stop streaming and close the port (idempotent)."""
        try:
            self.stop_stream()
        finally:
            self.serial.close()

    def __enter__(self) -> HostDriver[R]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ListeningHost(HostDriver[R]):
    """Host of an instrument that takes commands while it streams (TCM2, aux sensors):
    no wake-up, a CR-terminated command answers ``ok_pattern`` or ``err_pattern``.

    Subclasses set the two patterns (regexes on the answer bytes) and call
    :meth:`restream` from their ``configure``.
    """

    ok_pattern: bytes
    err_pattern: bytes

    def command(self, text: str, ok: bytes | None = None, timeout: float = 2.0) -> bytes:
        """Send ``text`` + CR; returns the answer up to ``ok`` (default ``ok_pattern``);
        CommandFailed on ``err_pattern``, TimeoutError after ``timeout`` s."""
        return self.transact(text.encode("ascii") + b"\r", self.ok_pattern if ok is None else ok,
                             self.err_pattern, timeout)

    def restream(self, halt: str, settings: list[str], go: str, start: bool = True,
                 thread: bool = True) -> None:
        """Stop the reader, send ``halt`` then each of ``settings``; then (``start``) ``go``
        and stream on the reader thread (``thread=False``: read with :meth:`poll`)."""
        self.stop_stream()
        for text in (halt, *settings):
            self.command(text)
        if start:
            self.command(go)
            if thread:
                self.start_stream()
