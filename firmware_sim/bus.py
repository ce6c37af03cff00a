"""The shared-memory bus: one named POSIX segment and named semaphores (posix_ipc).

Why posix_ipc and not multiprocessing.shared_memory: every task is a separate, *unrelated*
process (started with subprocess, a fresh interpreter, so no fork-after-threads and no
inherited scheduling policy). posix_ipc opens segments and semaphores by name from any
process; multiprocessing semaphores can only be handed over at Process creation, and its
SharedMemory unlinks segments it merely attached to at exit (resource tracker, 3.11).

Why one bus-wide semaphore (a mutex around every read and write) and not a seqlock:
CPython gives no memory barriers, so a lock-free seqlock reader would rely on x86 store
ordering; the critical sections are a few microseconds (a copy of a few hundred bytes) at
8 Hz, so contention is negligible; one lock makes any set of fields (a snapshot) mutually
consistent, which per-field locks would not without lock ordering. A per-field raw sequence
number that is odd while a write is in progress is kept anyway: it lets a process that takes
the lock over from a dead holder find the fields that holder left half-written.

Crash recovery: the holder writes its pid into the header after acquiring. ``acquire`` has
a timeout; on timeout, if the recorded holder is dead (or a zombie), the caller takes the
lock over (under a second, "recovery" semaphore so two callers cannot both take over),
counts a recovery, and marks every half-written field ``tick = -1, stamp = NaN`` (invalid)
before going on. A live holder past the timeout raises :class:`BusTimeout`.

Names: ``/phx.<creator pid>.<random>.<what>`` (unique per run, so parallel tests do not
collide); ``clean_leftovers`` removes names whose creator pid is dead.
"""

from __future__ import annotations

import mmap
import os
import re
import secrets
import struct
import sys
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import posix_ipc

from firmware_sim.schema import (
    HEADER_DTYPE,
    MAGIC,
    STATS_DTYPE,
    STATS_MSG,
    STATS_RING,
    VERSION,
    Layout,
    Schema,
)

STATE_INIT, STATE_RUNNING, STATE_STOPPING, STATE_STOPPED = 0, 1, 2, 3
STATE_NAMES = {0: "init", 1: "running", 2: "stopping", 3: "stopped"}
SHM_DIR = "/dev/shm"
_BASE = "phx"
_PREFIX_RE = re.compile(rf"^(?:sem\.)?({_BASE}\.(\d+)\.[0-9a-f]+)\.")


class BusError(RuntimeError):
    """A bus misuse (unknown field, wrong owner, schema mismatch)."""


class BusTimeout(BusError):
    """The bus lock could not be taken in time and its holder is alive."""


class Sample(NamedTuple):
    """One field as read: value (float/int/bool for scalars, ndarray copy otherwise), the
    number of completed writes ``seq``, the tick and executive time (s) of the last write,
    and ``valid`` (False if never written or left half-written by a killed writer)."""

    value: Any
    seq: int
    tick: int
    stamp: float
    valid: bool


def new_prefix() -> str:
    """A fresh, unique name prefix for one run: ``/phx.<pid>.<hex>``."""
    return f"/{_BASE}.{os.getpid()}.{secrets.token_hex(4)}"


def pid_alive(pid: int) -> bool:
    """True if ``pid`` exists and is not a zombie."""
    if pid <= 0:
        return False
    try:
        with open(f"/proc/{pid}/stat") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


def leftovers(prefix: str | None = None) -> list[str]:
    """Entries in /dev/shm belonging to ``prefix`` (or to any phoenix-hil run if None)."""
    try:
        entries = os.listdir(SHM_DIR)
    except FileNotFoundError:
        return []
    out = []
    for e in entries:
        m = _PREFIX_RE.match(e)
        if m and (prefix is None or "/" + m.group(1) == prefix):
            out.append(e)
    return sorted(out)


def _unlink_entry(entry: str) -> None:
    try:
        if entry.startswith("sem."):
            posix_ipc.unlink_semaphore("/" + entry[4:])
        else:
            posix_ipc.unlink_shared_memory("/" + entry)
    except posix_ipc.ExistentialError:
        pass


def clean_leftovers() -> list[str]:
    """Unlink segments/semaphores of runs whose creator process is dead; return them."""
    removed = []
    for e in leftovers():
        m = _PREFIX_RE.match(e)
        if m and not pid_alive(int(m.group(2))):
            _unlink_entry(e)
            removed.append(e)
    return removed


def unlink_all(prefix: str) -> list[str]:
    """Unlink every name of ``prefix``; return what was removed."""
    names = leftovers(prefix)
    for e in names:
        _unlink_entry(e)
    return names


def _sem_name(prefix: str, what: str) -> str:
    return f"{prefix}.{what}"


_HDR = struct.Struct("<Qqd")  # seq, tick, stamp at the start of every slot
_SEQ = struct.Struct("<Q")
_I64 = struct.Struct("<q")
_TICK_TIME = struct.Struct("<qd")  # the header's tick and time, adjacent
_TICK_TIME_REL = struct.Struct("<qdq")  # ... and release_ns after them
_VALUE_OFF = 24
_CODES = {("f", 8): "d", ("f", 4): "f", ("f", 2): "e", ("i", 1): "b", ("i", 2): "h",
          ("i", 4): "i", ("i", 8): "q", ("u", 1): "B", ("u", 2): "H", ("u", 4): "I",
          ("u", 8): "Q", ("b", 1): "?"}


def _element(mm: mmap.mmap, off: int, dt: np.dtype) -> memoryview:
    """A one-element view of the scalar word at ``off``: ``v[0] = x`` is one aligned store
    and ``v[0]`` one load, so a reader without the lock sees the old value or the new one.
    Never struct for a word shared without the lock: ``pack_into`` zeroes the bytes before
    it writes them (the watchdog once read a task's ``last_tick`` as 0), and the
    little-endian codecs read and write byte by byte. The block is little-endian, as the
    machines it runs on (checked at import)."""
    return memoryview(mm)[off:off + dt.itemsize].cast(_CODES[(dt.kind, dt.itemsize)])


assert sys.byteorder == "little", "the bus block's words are little-endian"


@dataclass
class _Slot:
    """One field's slot: numpy views (arrays, recovery) and struct codecs (fast path)."""

    off: int
    seq: np.ndarray
    tick: np.ndarray
    stamp: np.ndarray
    value: np.ndarray
    scalar: bool
    writer: str
    kind: str
    full: struct.Struct | None  # scalar: seq, tick, stamp, value in one record
    val: struct.Struct | None
    nbytes: int
    exact: type | None = None
    """A scalar of this Python type is written as it is, unchecked: float for f8, bool
    for bool, int for integers (within ``lo``..``hi``); None: always checked."""
    lo: int = 0
    hi: int = 0
    items: struct.Struct | None = None
    """An array whose elements have an ``exact`` type: all its elements in one record. A
    list of exactly that many values of that type is packed with it, as it is (an integer
    out of range, which struct refuses, is then checked as any other value); None: always
    checked."""


class Bus:
    """A handle on the bus (creator or attached). Not thread-safe; one per process."""

    def __init__(self, prefix: str, schema: Schema, mm: mmap.mmap, creator: bool,
                 lock_timeout: float) -> None:
        self.prefix = prefix
        self.schema = schema
        self.layout: Layout = schema.layout()
        self.creator = creator
        self.lock_timeout = float(lock_timeout)
        self._mm = mm
        self._pid = os.getpid()
        flags = posix_ipc.O_CREX if creator else 0
        self._lock = posix_ipc.Semaphore(_sem_name(prefix, "lock"), flags, initial_value=1)
        self._rec = posix_ipc.Semaphore(_sem_name(prefix, "rec"), flags, initial_value=1)
        self._sems: dict[str, posix_ipc.Semaphore] = {}
        self._map_views()

    # ---------------------------------------------------------------- life cycle
    @classmethod
    def create(cls, schema: Schema, prefix: str | None = None,
               lock_timeout: float = 1.0) -> Bus:
        """Create the segment and the semaphores (exclusively) and write the header."""
        clean_leftovers()
        prefix = prefix or new_prefix()
        layout = schema.layout()
        shm = posix_ipc.SharedMemory(prefix + ".bus", posix_ipc.O_CREX, size=layout.size)
        try:
            mm = mmap.mmap(shm.fd, layout.size)
        finally:
            shm.close_fd()
        text = schema.to_json().encode()
        mm[layout.schema_off:layout.schema_off + len(text)] = text
        h = np.frombuffer(mm, HEADER_DTYPE, 1, 0)
        h["magic"], h["version"], h["schema_len"] = MAGIC, VERSION, len(text)
        h["tick"], h["ticks_done"] = -1, -1
        del h
        try:
            return cls(prefix, schema, mm, True, lock_timeout)
        except Exception:
            mm.close()
            unlink_all(prefix)
            raise

    @classmethod
    def attach(cls, prefix: str, lock_timeout: float = 1.0) -> Bus:
        """Open an existing bus by prefix; the schema is read from the block itself."""
        try:
            shm = posix_ipc.SharedMemory(prefix + ".bus")
        except posix_ipc.ExistentialError:
            raise BusError(f"no bus named {prefix!r} (not running?)") from None
        try:
            mm = mmap.mmap(shm.fd, shm.size)
        finally:
            shm.close_fd()
        h = np.frombuffer(mm, HEADER_DTYPE, 1, 0)
        if int(h["magic"][0]) != MAGIC or int(h["version"][0]) != VERSION:
            del h
            mm.close()
            raise BusError(f"{prefix!r} is not a phoenix-hil bus of version {VERSION}")
        n = int(h["schema_len"][0])
        del h
        from firmware_sim.schema import HEADER_SIZE

        schema = Schema.from_json(bytes(mm[HEADER_SIZE:HEADER_SIZE + n]))
        return cls(prefix, schema, mm, False, lock_timeout)

    def _map_views(self) -> None:
        mm, lay = self._mm, self.layout
        hv = np.frombuffer(mm, HEADER_DTYPE, 1, 0)
        self._h = {k: hv[k] for k in HEADER_DTYPE.names}
        # the header's words as one-element views: every store, and every load without
        # the lock, goes through them (read_tick and tick_info read tick, time and
        # release_ns together under the lock, with struct); a numpy scalar access costs
        # several times either
        self._hs = {k: _element(mm, HEADER_DTYPE.fields[k][1], HEADER_DTYPE[k])
                    for k in HEADER_DTYPE.names}
        off = {k: HEADER_DTYPE.fields[k][1] for k in HEADER_DTYPE.names}
        assert off["time"] == off["tick"] + 8 and off["release_ns"] == off["tick"] + 16
        self._o_holder, self._o_tick = off["lock_holder"], off["tick"]
        self._pid_bytes, self._zero_bytes = _I64.pack(self._pid), _I64.pack(0)
        self._slot_lists: dict[tuple[str, ...], list[tuple[str, _Slot]]] = {}
        self._slots: dict[str, _Slot] = {}
        for f, off in zip(self.schema.fields, lay.field_offs, strict=True):
            sd = f.slot_dtype()
            assert sd.fields["value"][1] == _VALUE_OFF
            a = np.frombuffer(mm, sd, 1, off)
            scalar = f.shape == ()
            dt = np.dtype(f.dtype)
            code = _CODES[(dt.kind, dt.itemsize)]
            exact = {"b": bool, "i": int, "u": int}.get(dt.kind, float if code == "d" else None)
            count = int(np.prod(f.shape, dtype=int))
            lo, hi = (int(np.iinfo(dt).min), int(np.iinfo(dt).max)) if dt.kind in "iu" \
                else (0, 0)
            self._slots[f.name] = _Slot(
                off, a["seq"], a["tick"], a["stamp"], a["value"] if scalar else a["value"][0],
                scalar, f.writer, dt.kind,
                struct.Struct("<Qqd" + code) if scalar else None,
                struct.Struct("<" + code), dt.itemsize * count, exact, lo, hi,
                None if scalar or exact is None else struct.Struct(f"<{count}{code}"))
        self._stats = {r: RoleStats(mm, off)
                       for r, off in zip(self.schema.roles, lay.stats_offs, strict=True)}

    def close(self) -> None:
        """Drop the mapping and the semaphore handles (names stay)."""
        if self._mm is None:
            return
        self._h = {}
        self._hs = {}
        self._slots = {}
        self._slot_lists = {}
        self._stats = {}
        try:
            self._mm.close()
        except BufferError:  # a caller still holds a RoleStats view; GC unmaps it later
            pass
        self._mm = None
        for s in [self._lock, self._rec, *self._sems.values()]:
            s.close()
        self._sems = {}

    def unlink(self) -> list[str]:
        """Remove every name of this bus (segment and semaphores); return what was removed."""
        return unlink_all(self.prefix)

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
        if self.creator:
            self.unlink()

    # ---------------------------------------------------------------- semaphores
    def sem(self, what: str) -> posix_ipc.Semaphore:
        """A named auxiliary semaphore of this bus (created by the creator on first use)."""
        s = self._sems.get(what)
        if s is None:
            flags = posix_ipc.O_CREAT if self.creator else 0
            s = posix_ipc.Semaphore(_sem_name(self.prefix, what), flags, initial_value=0)
            self._sems[what] = s
        return s

    # ---------------------------------------------------------------- the lock
    def _acquire(self) -> None:
        while True:
            try:
                self._lock.acquire(self.lock_timeout)
                break
            except posix_ipc.SignalError:  # a signal handler ran (SIGTERM flag): retry
                continue
            except posix_ipc.BusyError:
                self._take_over()
                break
        o = self._o_holder
        self._mm[o:o + 8] = self._pid_bytes

    def _release(self) -> None:
        o = self._o_holder
        self._mm[o:o + 8] = self._zero_bytes
        self._lock.release()

    def _take_over(self) -> None:
        holder = int(self._h["lock_holder"][0])
        if holder and pid_alive(holder):
            raise BusTimeout(f"bus lock {self.prefix}: held by live pid {holder} "
                             f"for more than {self.lock_timeout} s")
        self._rec.acquire(self.lock_timeout)
        try:
            try:  # somebody else may have recovered and released meanwhile
                self._lock.acquire(0)
                return
            except posix_ipc.BusyError:
                pass
            now = int(self._h["lock_holder"][0])
            if now != holder and now and pid_alive(now):
                raise BusTimeout(f"bus lock {self.prefix}: taken over by live pid {now}")
            self._h["lock_holder"][0] = self._pid
            self._h["recoveries"][0] += 1
            for s in self._slots.values():
                if int(s.seq[0]) & 1:
                    s.seq[0] += 1
                    s.tick[0] = -1
                    s.stamp[0] = np.nan
                    self._h["torn_repairs"][0] += 1
        finally:
            self._rec.release()

    # ---------------------------------------------------------------- data
    def _get(self, name: str) -> _Slot:
        try:
            return self._slots[name]
        except KeyError:
            raise BusError(f"unknown bus field {name!r}") from None

    def _sample(self, s: _Slot) -> Sample:
        if s.scalar:
            raw, tick, stamp, value = s.full.unpack_from(self._mm, s.off)
        else:
            raw, tick, stamp = _HDR.unpack_from(self._mm, s.off)
            value = s.value.copy()
        return Sample(value, raw >> 1, tick, stamp, raw > 0 and tick >= 0)

    def _slot_list(self, names: Iterable[str]) -> list[tuple[str, _Slot]]:
        """The slots of ``names``; cached for a tuple (a task's ``consumes``)."""
        if type(names) is tuple:
            slots = self._slot_lists.get(names)
            if slots is None:
                slots = self._slot_lists[names] = [(n, self._get(n)) for n in names]
            return slots
        return [(n, self._get(n)) for n in names]

    def read(self, names: Iterable[str]) -> dict[str, Sample]:
        """A consistent snapshot of ``names`` (one lock around all of them)."""
        slots = self._slot_list(names)
        self._acquire()
        try:
            return {n: self._sample(s) for n, s in slots}
        finally:
            self._release()

    def read_tick(self, names: Iterable[str], copied: bool = False
                  ) -> tuple[int, float, dict[str, Sample]]:
        """(current tick, its time, snapshot of ``names``) in one critical section.

        ``copied``: the lock is held only to copy the fields' bytes, which are decoded
        after it (the same samples): a snapshot of every field (the logger's, which
        starts with the tick's end, when the runner reads the CAN frame count for the next
        plant step) then keeps nobody waiting for its ~100 samples."""
        slots = self._slot_list(names)
        if copied:
            return self._read_tick_copied(slots)
        mm, out = self._mm, {}
        self._acquire()
        try:
            tick, t = _TICK_TIME.unpack_from(mm, self._o_tick)
            for n, s in slots:  # _sample, inlined: this is every task's every run
                if s.scalar:
                    raw, k, stamp, value = s.full.unpack_from(mm, s.off)
                else:
                    raw, k, stamp = _HDR.unpack_from(mm, s.off)
                    value = s.value.copy()
                out[n] = Sample(value, raw >> 1, k, stamp, raw > 0 and k >= 0)
        finally:
            self._release()
        return tick, t, out

    def _read_tick_copied(self, slots: list[tuple[str, _Slot]]
                          ) -> tuple[int, float, dict[str, Sample]]:
        """read_tick's loop on :meth:`raw_data`'s copy (an array through frombuffer:
        the slot's own view, which the locked loop copies, would read the live block)."""
        tick, t, raw = self.raw_data()
        base, out = self.layout.data_off, {}
        for n, s in slots:
            off = s.off - base
            if s.scalar:
                seq, k, stamp, value = s.full.unpack_from(raw, off)
            else:
                seq, k, stamp = _HDR.unpack_from(raw, off)
                value = np.frombuffer(raw, s.value.dtype, s.value.size,
                                      off + _VALUE_OFF).reshape(s.value.shape).copy()
            out[n] = Sample(value, seq >> 1, k, stamp, seq > 0 and k >= 0)
        return tick, t, out

    def read_one(self, name: str) -> Sample:
        return self.read((name,))[name]

    def snapshot(self) -> dict[str, Sample]:
        """Every field, consistently."""
        return self.read(self.schema.names)

    def raw_data(self) -> tuple[int, float, bytes]:
        """(tick, time, bytes of every field slot) copied under the lock: the cheapest
        consistent copy of the whole bus (decode with :func:`decode_raw`)."""
        lay = self.layout
        self._acquire()
        try:
            tick, t = _TICK_TIME.unpack_from(self._mm, self._o_tick)
            return tick, t, self._mm[lay.data_off:lay.data_end]
        finally:
            self._release()

    def write(self, values: Mapping[str, Any], tick: int, stamp: float,
              owner: str | None = None) -> None:
        """Write several fields atomically with respect to every reader.

        ``owner`` (a task name) is checked against each field's declared writer; the
        executive validates ownership at start-up, so this is a second line of defence.
        Shapes must match exactly and integer/bool fields refuse values they cannot hold.
        """
        staged = []
        slots = self._slots
        for n, v in values.items():
            s = slots.get(n) or self._get(n)
            if owner is not None and s.writer != owner:
                raise BusError(f"task {owner!r} may not write field {n!r} "
                               f"(writer is {s.writer!r})")
            if s.scalar:
                if not (type(v) is s.exact and (s.exact is not int or s.lo <= v <= s.hi)):
                    v = self._coerce(n, s, v)  # else the common case, as it is
            else:
                v = self._packed(n, s, v)
            staged.append((s, v))
        mm = self._mm
        self._acquire()
        try:
            for s, v in staged:
                raw = _SEQ.unpack_from(mm, s.off)[0] | 1  # odd: write in progress
                _SEQ.pack_into(mm, s.off, raw)
                if s.scalar:
                    s.val.pack_into(mm, s.off + _VALUE_OFF, v)
                else:
                    mm[s.off + _VALUE_OFF:s.off + _VALUE_OFF + s.nbytes] = v
                _HDR.pack_into(mm, s.off, raw + 1, tick, stamp)
        finally:
            self._release()

    @classmethod
    def _packed(cls, name: str, s: _Slot, v: Any) -> bytes:
        """An array's bytes: a list of the field's exact element type packed as it is
        (the bytes numpy would make: the runner's ``link_expect`` counts, the tasks' float
        pairs), anything else checked and converted by :meth:`_coerce`."""
        if (s.items is not None and type(v) is list and len(v) * s.val.size == s.nbytes
                and all(type(x) is s.exact for x in v)):
            try:
                return s.items.pack(*v)
            except struct.error:  # an integer out of range: _coerce names it
                pass
        return cls._coerce(name, s, v)

    @staticmethod
    def _coerce(name: str, s: _Slot, v: Any) -> Any:
        """Check a value against the field: scalars as Python numbers, arrays as bytes."""
        if s.scalar:
            if s.kind == "f" and type(v) is float:  # the common cases, fast
                return v
            if s.kind == "b" and type(v) is bool:
                return v
            if type(v) is not int and np.ndim(v) != 0:
                raise BusError(f"field {name!r}: value of shape {np.shape(v)}, declared ()")
            if s.kind == "f":
                return float(v)
            if s.kind == "b":
                if v not in (0, 1):
                    raise BusError(f"field {name!r}: value {v!r} is not a bool")
                return bool(v)
            iv = int(v)
            if iv != v:
                raise BusError(f"field {name!r}: value {v!r} not representable as an integer")
            try:
                s.val.pack(iv)
            except struct.error:
                raise BusError(f"field {name!r}: value {v!r} not representable as "
                               f"{s.value.dtype}") from None
            return iv
        a = np.asarray(v)
        if a.shape != s.value.shape:
            raise BusError(f"field {name!r}: value of shape {a.shape}, declared "
                           f"{s.value.shape}")
        if a.dtype == s.value.dtype:  # nothing to convert, nothing to lose
            return a.tobytes()
        c = a.astype(s.value.dtype)
        if s.kind in "biu" and not np.array_equal(c, a):
            raise BusError(f"field {name!r}: value {v!r} not representable as "
                           f"{s.value.dtype}")
        return c.tobytes()

    # ---------------------------------------------------------------- header
    def header(self) -> dict[str, Any]:
        """A copy of the header (state, tick, time, lock recoveries...)."""
        return {k: v[0].item() for k, v in self._h.items()}

    # state, tick and ticks_done are read without the lock (a task's stop check, the
    # watchdog): through the one-element views, one load each (struct's little-endian
    # codecs read byte by byte, and a read could tear across a concurrent store)
    @property
    def state(self) -> int:
        return self._hs["state"][0]

    def set_state(self, state: int) -> None:
        self.set_header(state=state)

    @property
    def tick(self) -> int:
        return self._hs["tick"][0]

    @property
    def ticks_done(self) -> int:
        return self._hs["ticks_done"][0]

    def set_header(self, **values: Any) -> None:
        """Set header words under the lock (clock: tick, time, release_ns...)."""
        hs = self._hs
        words = []
        for k, v in values.items():
            try:
                words.append((hs[k], v))
            except KeyError:
                raise BusError(f"unknown header word {k!r}") from None
        self._acquire()
        try:
            for w, v in words:
                w[0] = v
        finally:
            self._release()

    def begin_tick(self, tick: int, t: float, release_ns: int) -> None:
        """Lockstep step: set the header's tick, its time (s) and release (and step) ns."""
        hs = self._hs
        self._acquire()
        try:
            hs["tick"][0] = tick
            hs["time"][0] = t
            hs["release_ns"][0] = hs["step_ns"][0] = release_ns
        finally:
            self._release()

    def tick_info(self) -> tuple[int, float, int]:
        """(tick, time, release_ns) of the current tick, consistently."""
        self._acquire()
        try:
            return _TICK_TIME_REL.unpack_from(self._mm, self._o_tick)
        finally:
            self._release()

    def stats(self, role: str) -> RoleStats:
        try:
            return self._stats[role]
        except KeyError:
            raise BusError(f"no stats slot for role {role!r}") from None


def decode_raw(schema: Schema, raw: bytes) -> dict[str, Sample]:
    """Decode the bytes of :meth:`Bus.raw_data` into samples."""
    lay = schema.layout()
    out = {}
    for f, off in zip(schema.fields, lay.field_offs, strict=True):
        a = np.frombuffer(raw, f.slot_dtype(), 1, off - lay.data_off)[0]
        raw_seq, tick = int(a["seq"]), int(a["tick"])
        v = a["value"]
        value = v.item() if f.shape == () else np.array(v)
        out[f.name] = Sample(value, raw_seq >> 1, tick, float(a["stamp"]),
                             raw_seq > 0 and tick >= 0)
    return out


class RoleStats:
    """Timing statistics of one process role, in the shared block.

    Single writer (the role itself; ``release_ns`` is written by the clock), lock-free:
    readers (``bus dump``, the supervisor's watchdog) may see one update half applied -
    some counters of a run new, others not yet - which is acceptable for monitoring, but
    every word is one aligned store (:func:`_element`): never a value that was not
    written. The final summary is read after the writer has stopped. The scalar words are
    one-element views (the tick path), the rings and the message numpy views.
    """

    def __init__(self, mm: mmap.mmap, off: int) -> None:
        arr = np.frombuffer(mm, STATS_DTYPE, 1, off)
        self._mm, self._off = mm, off
        self._v = {k: arr[k] for k in STATS_DTYPE.names}
        self._late = arr["late"][0]
        self._exec = arr["exec"][0]
        self._w = {k: _element(mm, off + STATS_DTYPE.fields[k][1], STATS_DTYPE[k])
                   for k in STATS_DTYPE.names if STATS_DTYPE[k].shape == ()
                   and STATS_DTYPE[k].kind != "S"}
        ring = STATS_DTYPE["late"]
        assert ring.base == np.dtype("<f4") and STATS_DTYPE["exec"].base == ring.base
        self._late4 = memoryview(mm)[off + STATS_DTYPE.fields["late"][1]:][:ring.itemsize] \
            .cast("f")
        self._exec4 = memoryview(mm)[off + STATS_DTYPE.fields["exec"][1]:][:ring.itemsize] \
            .cast("f")
        w = self._w
        self._rel = w["release_ns"]
        self._counters = (w["last_tick"], w["runs"], w["overruns"], w["missed"], w["n"],
                          w["late_max"], w["exec_max"])

    def set(self, **values: Any) -> None:
        words = self._w
        for k, v in values.items():
            w = words.get(k)
            if w is not None:
                w[0] = v
                continue
            if k == "msg":
                v = str(v).encode("utf-8", "replace")[:STATS_MSG]
            self._v[k][0] = v

    def get(self, key: str) -> Any:
        w = self._w.get(key)
        if w is not None:
            return w[0]
        v = self._v[key][0]
        if key == "msg":
            return bytes(v).decode("utf-8", "replace")
        return v.item()

    def release_ns(self) -> int:
        return self._rel[0]

    def set_release_ns(self, ns: int) -> None:
        self._rel[0] = ns

    def record(self, tick: int, late: float, exec_s: float, missed: bool,
               overruns: int = 0) -> None:
        """One completed run: lateness and execution time in seconds."""
        last, runs, ovr, mis, n, lmax, emax = self._counters
        k = n[0]
        i = k % STATS_RING
        self._late4[i] = late
        self._exec4[i] = exec_s
        last[0] = tick
        runs[0] += 1
        if overruns:
            ovr[0] += overruns
        if missed:
            mis[0] += 1
        n[0] = k + 1
        if late > lmax[0]:
            lmax[0] = late
        if exec_s > emax[0]:
            emax[0] = exec_s

    def summary(self) -> dict[str, Any]:
        """Counts and p50/p99/max of lateness and execution time, in milliseconds.

        Percentiles are over the last ``STATS_RING`` runs (8192: 17 min at 8 Hz); counts
        and maxima over the whole run."""
        n = int(self._v["n"][0])
        k = min(n, STATS_RING)
        late = np.asarray(self._late[:k], dtype=float) * 1e3
        ex = np.asarray(self._exec[:k], dtype=float) * 1e3
        out: dict[str, Any] = {
            "pid": self.get("pid"), "state": self.get("state"),
            "last_tick": self.get("last_tick"), "runs": self.get("runs"),
            "overruns": self.get("overruns"), "missed": self.get("missed"),
            "late_max_ms": self.get("late_max") * 1e3,
            "exec_max_ms": self.get("exec_max") * 1e3,
            "gc_collections": self.get("gc_n"), "gc_max_ms": self.get("gc_max") * 1e3,
            "missed_host": self.get("missed_host"),
            "steal_in_missed_ms": self.get("steal_missed") * 1e3,
            "msg": self.get("msg"),
        }
        for key, arr in (("late", late), ("exec", ex)):
            if k:
                p50, p99 = np.percentile(arr, [50, 99])
                out[f"{key}_p50_ms"], out[f"{key}_p99_ms"] = float(p50), float(p99)
            else:
                out[f"{key}_p50_ms"] = out[f"{key}_p99_ms"] = None
        return out


def wait_gone(prefix: str, timeout: float = 1.0) -> list[str]:
    """Poll until no name of ``prefix`` is left (or timeout); return what is left."""
    end = time.monotonic() + timeout
    while True:
        left = leftovers(prefix)
        if not left or time.monotonic() > end:
            return left
        time.sleep(0.01)
