"""Instrument emulators as sans-IO state machines (the ArduPilot SITL serial-device pattern).

A :class:`DeviceEmulator` never touches a file descriptor or a clock: the transport hands it
host->device bytes with :meth:`DeviceEmulator.receive` and asks for the device->host bytes due
at time ``t`` with :meth:`DeviceEmulator.poll`; the world is given with
:meth:`DeviceEmulator.set_truth`. Time ``t`` is in seconds on any monotone clock (sim time in
``capture``, wall time since start in ``serve``).

Subclasses set ``name``, ``wake_sequences``, ``DEFAULTS`` and ``FORMATS`` (for
``devices capture``), build a :class:`CommandShell` with their command table in
``__init__`` and implement :meth:`ping_period_s` and :meth:`_ping` (one output frame from
the current truth, recorded with :meth:`_record` so ``capture`` can write truth.csv).
A wake-up sets ``discard_output``: the transport drops what it still had queued for the
line (a BREAK cuts the frame being sent), then clears the flag.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drivers.truth import InstrumentTruth


def bits_per_byte(framing: str) -> int:
    """Start bit + data + parity + stop bits, e.g. '8N1' -> 10, '8N2' -> 11, '7E1' -> 10."""
    if len(framing) != 3 or not framing[0].isdigit() or framing[1] not in "NEO" \
            or framing[2] not in "12":
        raise ValueError(f"framing must look like '8N1', got {framing!r}")
    return 1 + int(framing[0]) + (0 if framing[1] == "N" else 1) + int(framing[2])


@dataclass(frozen=True)
class EmittedFrame:
    """One output frame and what it encodes, for ``capture``'s truth.csv.

    t: s, time of the measurement; index: frame counter (0-based); nbytes: frame size on the
    wire; truth: the world sample the frame was measured from; encoded: the physical values
    the frame carries after noise, limits and quantisation (SI units, keys per device; NaN
    where the frame carries a bad-value marker).
    """

    t: float
    index: int
    nbytes: int
    truth: InstrumentTruth
    encoded: Mapping[str, float] = field(default_factory=dict)


class CommandError(Exception):
    """Raised by a command handler: the shell answers with the device's error format."""


@dataclass
class Reply:
    """A command handler's answer. text: lines (without the final prompt); prompt: whether
    the shell sends its prompt after it (False when the command leaves command mode)."""

    text: str = ""
    prompt: bool = True


Handler = Callable[[str], "str | Reply | None"]


class CommandShell:
    """Line assembly, echo, prompt and dispatch for a device's command mode.

    ``commands`` maps a command name to ``handler(argument) -> str | Reply | None``; a line
    is dispatched to the LONGEST name it starts with (case-insensitive unless
    ``case_sensitive``), the rest of the line (stripped) is the argument. Unknown commands and
    handlers raising :class:`CommandError` are answered with ``error(message)``. Characters
    are echoed as they arrive when ``echo``; ``terminators`` end a line; backspace (0x08,
    0x7F) edits it. Output lines end with ``eol``; the prompt follows every answer.
    """

    def __init__(
        self,
        commands: Mapping[str, Handler],
        *,
        prompt: bytes = b">",
        echo: bool = True,
        eol: bytes = b"\r\n",
        terminators: bytes = b"\r\n",
        error: Callable[[str], str] = lambda msg: f"ERR {msg}",
        case_sensitive: bool = False,
        max_line: int = 128,
    ) -> None:
        self.commands = dict(commands)
        self.prompt = prompt
        self.echo = echo
        self.eol = eol
        self.terminators = terminators
        self.error = error
        self.case_sensitive = case_sensitive
        self.max_line = max_line
        self._line = bytearray()
        self._names = sorted(self.commands, key=len, reverse=True)

    def reset(self) -> None:
        """Forget a partly typed line."""
        self._line.clear()

    def feed(self, data: bytes) -> bytes:
        """Consume typed bytes; return echo plus answers (each followed by the prompt)."""
        out = bytearray()
        for b in data:
            if b in self.terminators:
                if not self._line:
                    if b == self.terminators[0]:
                        out += self.eol + self.prompt  # empty line: fresh prompt
                    continue
                line = self._line.decode("ascii", "replace")
                self._line.clear()
                if self.echo:
                    out += self.eol
                out += self.execute(line)
            elif b in (0x08, 0x7F):
                if self._line:
                    self._line.pop()
                    if self.echo:
                        out += b"\x08 \x08"
            elif len(self._line) < self.max_line:
                self._line.append(b)
                if self.echo:
                    out.append(b)
        return bytes(out)

    def execute(self, line: str) -> bytes:
        """Dispatch one complete line; return the answer bytes with the prompt."""
        text = line.strip()
        key = text if self.case_sensitive else text.upper()
        for name in self._names:
            n = name if self.case_sensitive else name.upper()
            if key.startswith(n):
                try:
                    reply = self.commands[name](text[len(name):].strip())
                except CommandError as exc:
                    reply = Reply(self.error(str(exc)))
                break
        else:
            reply = Reply(self.error(f"Unknown command: {text}"))
        if reply is None:
            reply = Reply()
        elif isinstance(reply, str):
            reply = Reply(reply)
        body = b""
        if reply.text:
            body = reply.text.replace("\n", "\r\n" if self.eol == b"\r\n" else "\n").encode(
                "ascii", "replace")
            if not body.endswith(self.eol):
                body += self.eol
        return body + (self.prompt if reply.prompt else b"")


class DeviceEmulator(ABC):
    """Base of every instrument emulator (sans-IO).

    config: overrides of ``DEFAULTS`` (unknown keys are a ValueError naming the key).
    rng: the only source of randomness (noise). Common settings: ``baud`` (int),
    ``framing`` ('8N1'), ``start_mode`` ('pinging' = streams from power-on, 'command' =
    waits at the prompt).
    """

    name: str = "device"
    #: in-band wake-up sequences (RDI '===', SonTek '+++'); a real BREAK is send_break()
    wake_sequences: tuple[bytes, ...] = ()
    #: default settings; subclasses extend with {**DeviceEmulator.DEFAULTS, ...}
    DEFAULTS: Mapping[str, Any] = {"baud": 9600, "framing": "8N1", "start_mode": "pinging"}
    max_burst: int = 1
    """Frames one :meth:`poll` may send when several pings fell due (a scanning sonar's
    pings come faster than the control rate: all of them, up to its limit)."""
    #: output formats selectable for ``devices capture --format``: name (also the file
    #: extension) -> config overrides that select it, e.g. {"pd0": {"output_format": "PD0"}}
    FORMATS: Mapping[str, Mapping[str, Any]] = {}
    #: how many emitted-frame records are kept for :meth:`pop_emitted`
    EMITTED_KEEP = 100_000

    def __init__(self, config: Mapping[str, Any] | None, rng: np.random.Generator) -> None:
        config = dict(config or {})
        unknown = sorted(set(config) - set(self.DEFAULTS))
        if unknown:
            raise ValueError(f"{self.name}: unknown setting(s) {', '.join(unknown)}; "
                             f"known: {', '.join(sorted(self.DEFAULTS))}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"{self.name}: rng must be a numpy.random.Generator")
        self.settings: dict[str, Any] = {**self.DEFAULTS, **config}
        bits_per_byte(self.settings["framing"])
        if self.settings["start_mode"] not in ("pinging", "command"):
            raise ValueError(f"{self.name}: start_mode must be 'pinging' or 'command', "
                             f"got {self.settings['start_mode']!r}")
        self.rng = rng
        self.truth: InstrumentTruth | None = None
        self.frames = 0
        self.in_command_mode = self.settings["start_mode"] == "command"
        self.pinging = not self.in_command_mode
        self._next_ping: float | None = None
        self._pending = bytearray()
        self._wake_tail = b""
        self._emitted: deque[EmittedFrame] = deque(maxlen=self.EMITTED_KEEP)
        #: keep :class:`EmittedFrame` records for :meth:`pop_emitted` (``capture``, tests);
        #: a transport that never reads them (the device bridge) sets it False
        self.keep_emitted = True
        self.shell: CommandShell | None = None
        #: s, time of the latest receive/poll call (command handlers read it)
        self.t_last = 0.0
        #: set by wake(): a transport drops bytes still queued for the line, then clears it
        self.discard_output = False

    # -- properties of the line -------------------------------------------------------------
    @property
    def baud(self) -> int:
        """Configured baud rate (bit/s)."""
        return int(self.settings["baud"])

    @property
    def bits_per_byte(self) -> int:
        """Bits on the wire per byte (10 for 8N1, 11 for 8N2)."""
        return bits_per_byte(self.settings["framing"])

    # -- world ------------------------------------------------------------------------------
    def set_truth(self, truth: InstrumentTruth) -> None:
        """The world sample the next measurements are made from."""
        self.truth = truth

    # -- host -> device ---------------------------------------------------------------------
    def receive(self, data: bytes, t: float) -> bytes:
        """Bytes from the host at time t; returns the immediate answer (echo, banner, prompt)."""
        self.t_last = t
        out = bytearray()
        seqs = self.wake_sequences
        if seqs:
            keep = max(len(s) for s in seqs) - 1
            scan = self._wake_tail + data
            hit = min(((scan.find(s), s) for s in seqs if scan.find(s) >= 0), default=None)
            if hit is not None:
                i, s = hit
                out += self._typed(data[:max(0, i - len(self._wake_tail))], t)
                self._wake_tail = b""
                out += self.wake(t)
                out += self.receive(scan[i + len(s):], t)
                return bytes(out)
            self._wake_tail = scan[-keep:] if keep else b""
        out += self._typed(data, t)
        return bytes(out)

    def _typed(self, data: bytes, t: float) -> bytes:
        if not data:
            return b""
        if self.in_command_mode and self.shell is not None:
            return self.shell.feed(data)
        return self.on_data_while_pinging(data, t)

    def on_data_while_pinging(self, data: bytes, t: float) -> bytes:
        """Bytes typed while the device streams (default: ignored, as most instruments do)."""
        return b""

    def send_break(self, t: float) -> bytes:
        """A hardware BREAK on the line (>= 300 ms): same as the in-band wake-up."""
        return self.wake(t)

    def wake(self, t: float) -> bytes:
        """Enter command mode: stop pinging, drop output not yet on the line (the
        transport reads ``discard_output``), return the banner and prompt."""
        self.in_command_mode = True
        self.stop()
        self.discard_output = True
        self._pending.clear()
        if self.shell is not None:
            self.shell.reset()
        return self.banner()

    def banner(self) -> bytes:
        """Wake-up text ending with the prompt (subclasses override)."""
        return b"\r\n" + (self.shell.prompt if self.shell else b">")

    def start(self, t: float | None = None) -> None:
        """Leave command mode and start the ping schedule: first frame one period after t
        (default: the time of the latest receive/poll, i.e. when the start command came)."""
        self.in_command_mode = False
        self.pinging = True
        self._next_ping = (self.t_last if t is None else t) + self.ping_period_s()

    def stop(self) -> None:
        """Stop the ping schedule and stay in data mode: no frame after this (an
        instrument's stop/halt command; a capture that has recorded for long enough)."""
        self.pinging = False
        self._next_ping = None

    # -- device -> host ---------------------------------------------------------------------
    def poll(self, t: float) -> bytes:
        """Output due at time t: queued answers plus every frame whose ping time has come.

        Pings follow the configured period from the start time; at most :attr:`max_burst`
        frames per poll (1: an instrument pinging slower than the control rate): if the
        caller fell further behind, the missed pings are dropped (the schedule restarts at t).
        """
        self.t_last = t
        nxt = self._next_ping
        if not self._pending and nxt is not None and t < nxt:
            return b""  # nothing queued and no ping due: the common case in lockstep
        out = bytearray(self._pending)
        self._pending.clear()
        if self.pinging and not self.in_command_mode and self.truth is not None:
            period = self.ping_period_s()
            if self._next_ping is None:
                self._next_ping = t + period
            n = 0
            while t >= self._next_ping and n < self.max_burst:
                out += self._ping(self._next_ping)
                # on a nanosecond grid so that k periods add up without float drift
                self._next_ping = round((self._next_ping + period) * 1e9) / 1e9
                n += 1
            if t >= self._next_ping:
                self._next_ping = t + period
        return bytes(out)

    def next_event_time(self) -> float | None:
        """Time of the next scheduled frame (None if not pinging), for event-driven callers."""
        if not self.pinging or self.in_command_mode:
            return None
        return self._next_ping

    def queue(self, data: bytes) -> None:
        """Bytes to send at the next poll (asynchronous messages)."""
        self._pending += data

    @abstractmethod
    def ping_period_s(self) -> float:
        """Seconds between output frames under the current settings."""

    @abstractmethod
    def _ping(self, t: float) -> bytes:
        """Measure the current truth at time t and return one frame (call _record)."""

    # -- truth log --------------------------------------------------------------------------
    def _record(self, t: float, nbytes: int, encoded: Mapping[str, float]) -> None:
        """Log one emitted frame (called by _ping) and advance the frame counter."""
        assert self.truth is not None
        if self.keep_emitted:
            self._emitted.append(EmittedFrame(t, self.frames, nbytes, self.truth,
                                              dict(encoded)))
        self.frames += 1

    def pop_emitted(self) -> list[EmittedFrame]:
        """Frames emitted since the last call, oldest first."""
        out = list(self._emitted)
        self._emitted.clear()
        return out


def poll_stream(dev: Any, truth_at: Callable[[float], InstrumentTruth], t1: float,
                dt: float = 0.01) -> list[tuple[float, bytes]]:
    """Drive an emulator (or a wrapper such as a FaultyDevice) without a transport: at
    t = 0, dt, ..., t1 s set ``truth_at(t)`` and poll; the (t, bytes) of the non-empty
    polls, in order (conformance tests and the device-level drills)."""
    out = []
    for k in range(int(round(t1 / dt)) + 1):
        t = k * dt
        dev.set_truth(truth_at(t))
        b = dev.poll(t)
        if b:
            out.append((t, b))
    return out
