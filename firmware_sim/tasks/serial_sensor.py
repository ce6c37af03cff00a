"""Base of the sensor acquisition tasks: serial ports -> host driver -> decoded records.

A :class:`SerialSensorTask` owns one or more :class:`Link` s (one serial port each, opened
by pyserial URL through the instrument's host driver from :mod:`drivers`). In ``setup`` it
opens each port, configures the instrument through its command mode (unless
``configure=False``: replay, or a real instrument set up beforehand) and discards whatever
the dialogue left on the line. Every run it reads the bytes of this tick, feeds them to the
driver's stream decoder and hands the decoded records to :meth:`SerialSensorTask.measure`,
which turns them into bus fields.

How many bytes a run reads (the two time modes, one code path):

* ``realtime``: whatever has arrived (non-blocking), at most the raw capacity of the link;
  bytes beyond it stay in the port for the next tick. What streamed in between set-up and
  the first tick is discarded (stale).
* ``lockstep``: exactly the number the HIL device bridge reports having written for this
  tick (bus field ``link_expect``, element ``index`` of the link, written by the HIL runner
  before it releases the tick), read blocking with ``read_timeout_s``. Every run of a seed
  therefore decodes the same bytes at the same tick. Fewer bytes than announced within the
  timeout, or more than the raw capacity, is a fault naming the link.

For replay and for the log, each link also publishes the raw bytes it read this tick
(``<link>_raw`` u1[capacity], zero-padded, and ``<link>_raw_n``) plus cumulative link
counters (``<link>_frames_ok``, ``<link>_frames_bad``, ``<link>_bytes``). Outputs never
depend on the wall clock: record times are the tick's executive time, so feeding the logged
bytes back reproduces every output bit for bit (``phoenix-hil replay``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from firmware_sim.bus import Sample
from firmware_sim.task import Task, Tick

LINK_EXPECT = "link_expect"
#: order of the links in the ``link_expect`` field (the device bridge reports in this order)
LINK_NAMES = ("dvl", "adv", "tcm2", "depth", "leak", "battery")
MODES = ("realtime", "lockstep")


def link_fields(name: str) -> tuple[str, ...]:
    """The bus fields every link publishes (see the module docstring)."""
    return (f"{name}_raw", f"{name}_raw_n", f"{name}_frames_ok", f"{name}_frames_bad",
            f"{name}_bytes")


@dataclass
class Link:
    """One serial link of a task: its name, the open serial object, the function decoding
    ``(bytes, t)`` into records, the decoder whose ``stats`` count frames, its index in
    ``link_expect`` and the raw capacity (bytes per tick)."""

    name: str
    serial: Any
    decode: Callable[[bytes, float], list]
    decoder: Any
    index: int
    capacity: int
    closer: Callable[[], None]
    total: int = 0
    fields: tuple[str, ...] = field(init=False, default=())  # link_fields(name), named once

    def __post_init__(self) -> None:
        self.fields = link_fields(self.name)


class LinkFault(RuntimeError):
    """A link broke the lockstep contract (short read, overflow)."""


class SerialSensorTask(Task):
    """Base class; subclasses implement :meth:`open_links` and :meth:`measure`.

    ``mode``: "realtime" or "lockstep" (see module docstring); ``configure``: run the
    instrument's command-mode set-up in ``setup``; ``read_timeout_s``: lockstep read limit;
    ``capacity``: raw bytes per tick and link (the ``<link>_raw`` field's size).
    """

    def __init__(self, mode: str = "realtime", configure: bool = True,
                 read_timeout_s: float = 2.0, settle_s: float = 0.05) -> None:
        if mode not in MODES:
            raise ValueError(f"mode: {mode!r} is not one of {MODES}")
        if not read_timeout_s > 0:
            raise ValueError(f"read_timeout_s: must be > 0, got {read_timeout_s!r}")
        self.mode = mode
        self.configure = bool(configure)
        self.read_timeout_s = float(read_timeout_s)
        self.settle_s = float(settle_s)
        self.links: list[Link] = []
        self._started = False

    # ------------------------------------------------------------------ subclass API
    def open_links(self) -> list[Link]:
        """Open (and, if ``self.configure``, configure) every port; return the links."""
        raise NotImplementedError

    def measure(self, records: Mapping[str, list], tick: Tick,
                inputs: Mapping[str, Sample]) -> dict[str, Any]:
        """Bus fields from this tick's decoded records (only the links' names as keys)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ framework hooks
    def setup(self) -> None:
        self.links = self.open_links()
        for link in self.links:
            self._discard_leftovers(link)

    def _discard_leftovers(self, link: Link) -> None:
        """Drop what the set-up dialogue left on the line (until ``settle_s`` of quiet)."""
        if not self.configure:
            return
        ser = link.serial
        old = ser.timeout
        ser.timeout = self.settle_s
        try:
            while ser.read(4096):
                pass
        finally:
            ser.timeout = old

    def _expected(self, tick: Tick) -> np.ndarray | None:
        if self.mode != "lockstep":
            return None
        s = self.bus.read_one(LINK_EXPECT)
        if not s.valid or s.tick != tick.number:
            raise LinkFault(f"{self.name}: no byte counts from the device bridge for tick "
                            f"{tick.number} (link_expect last written at tick {s.tick})")
        return np.asarray(s.value)

    def _read(self, link: Link, expect: np.ndarray | None) -> bytes:
        ser = link.serial
        if expect is None:
            n = min(ser.in_waiting, link.capacity)
            return ser.read(n) if n else b""
        n = int(expect[link.index])
        if n > link.capacity:
            raise LinkFault(f"{self.name}: link {link.name!r} announced {n} bytes for one tick, "
                            f"more than its raw capacity {link.capacity}")
        if n == 0:
            return b""
        if ser.timeout != self.read_timeout_s:  # pyserial reconfigures the port on every set
            ser.timeout = self.read_timeout_s
        data = ser.read(n)
        if len(data) != n:
            raise LinkFault(f"{self.name}: link {link.name!r} read {len(data)} of {n} bytes "
                            f"within {self.read_timeout_s} s")
        return data

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        expect = self._expected(tick)
        if expect is None and not self._started:  # realtime: what streamed in while the
            for link in self.links:  # executive was still starting is stale, not data
                link.serial.reset_input_buffer()
        self._started = True
        out: dict[str, Any] = {}
        records: dict[str, list] = {}
        for link in self.links:
            data = self._read(link, expect)
            n = len(data)
            link.total += n
            raw = np.zeros(link.capacity, np.uint8)
            if n:
                records[link.name] = link.decode(data, tick.time)
                raw[:n] = np.frombuffer(data, np.uint8)
            else:
                records[link.name] = []
            st = link.decoder.stats
            f_raw, f_n, f_ok, f_bad, f_bytes = link.fields
            out[f_raw], out[f_n], out[f_bytes] = raw, n, link.total
            out[f_ok], out[f_bad] = int(st.frames_ok), int(st.frames_bad)
        out.update(self.measure(records, tick, inputs))
        return out

    def teardown(self) -> None:
        for link in self.links:
            try:
                link.closer()
            except Exception:
                pass
        self.links = []


def host_link(name: str, host: Any, index: int, capacity: int) -> Link:
    """A :class:`Link` over a :class:`drivers.host_link.HostDriver` (ADV, TCM2, aux): the
    decoder's records, stamped by the caller with the tick time."""
    dec = host.decoder

    def decode(data: bytes, t: float) -> list:
        return list(host.decoder.feed(data))

    return Link(name, host.serial, decode, dec, index, capacity, host.close)


def names(links: Sequence[str], extra: Sequence[str]) -> tuple[str, ...]:
    """``produces`` of a task: its links' fields plus ``extra``."""
    out: list[str] = []
    for n in links:
        out += link_fields(n)
    return tuple(out) + tuple(extra)
