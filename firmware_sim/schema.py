"""The bus schema: named fields with dtype, shape, unit and writer task, and their layout.

A :class:`Field` is one named value on the shared-memory bus (a scalar or a fixed-shape
array of a numeric dtype). Each field has exactly one writer task. The byte layout of the
whole shared-memory block (header, schema text, one slot per field, one stats slot per
process role) is computed here so every process derives the same offsets from the same
schema JSON, which is itself stored in the block (the bus is self-describing).

Slot of a field (64-byte aligned): ``seq`` (u8, raw sequence: 2 x number of completed
writes, odd while a write is in progress), ``tick`` (i8, executive tick of the last write),
``stamp`` (f8, executive time of the last write in s since run start), ``value``.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_ALIGN = 64

#: Samples of lateness / execution time kept per process role in the stats block.
STATS_RING = 8192
#: Bytes of free text (fault message) per stats slot.
STATS_MSG = 160

HEADER_DTYPE = np.dtype(
    [
        ("magic", "<u8"),
        ("version", "<u4"),
        ("schema_len", "<u4"),
        ("lock_holder", "<i8"),  # pid holding the bus lock, 0 if none
        ("recoveries", "<u8"),  # lock take-overs from dead holders
        ("torn_repairs", "<u8"),  # fields found mid-write after a take-over
        ("state", "<i4"),  # see bus.STATE_*
        ("mode", "<i4"),  # 0 realtime, 1 lockstep
        ("tick", "<i8"),  # current tick number (released), -1 before the first
        ("time", "<f8"),  # executive time of the current tick, s since start
        ("release_ns", "<i8"),  # CLOCK_MONOTONIC ns when the current tick was released
        ("period_ns", "<i8"),
        ("t0_ns", "<i8"),  # CLOCK_MONOTONIC ns of tick 0's deadline (realtime)
        ("ticks_done", "<i8"),  # last tick whose every stage completed
        ("step_ns", "<i8"),  # CLOCK_MONOTONIC ns of the last lockstep step request
    ],
    align=True,
)
HEADER_SIZE = 256
MAGIC = 0x50484F454E495842  # "PHOENIXB"
VERSION = 1

STATS_DTYPE = np.dtype(
    [
        ("pid", "<i8"),
        ("state", "<i4"),  # see task.STATE_*
        ("last_tick", "<i8"),  # last tick this role completed
        ("release_ns", "<i8"),  # written by the clock: when it released this role
        ("runs", "<u8"),
        ("overruns", "<u8"),  # ticks skipped because the previous run was still going
        ("missed", "<u8"),  # runs finished after the next release of this role
        ("n", "<u8"),  # samples written into the rings
        ("late_max", "<f8"),  # s
        ("exec_max", "<f8"),  # s
        ("late", "<f4", (STATS_RING,)),  # s, wake - release (clock: wake - deadline)
        ("exec", "<f4", (STATS_RING,)),  # s, time spent in the hooks + bus I/O
        ("gc_n", "<u8"),  # garbage collections in the loop (rt.GcWatch), all generations
        ("gc_max", "<f8"),  # s, the longest of them
        ("missed_host", "<u8"),  # clock: missed ticks with host steal (rt.HOST_MISS_STEAL_NS)
        ("steal_missed", "<f8"),  # s, clock: host steal during those ticks, summed
        ("msg", f"S{STATS_MSG}"),
    ],
    align=True,
)


def _round_up(n: int, a: int = _ALIGN) -> int:
    return (n + a - 1) // a * a


@dataclass(frozen=True)
class Field:
    """One bus field.

    ``dtype`` is a numpy numeric dtype string (``"f8"``, ``"i4"``, ``"u1"``, ``"b1"``...),
    ``shape`` a fixed shape (``()`` for a scalar), ``unit`` the physical unit (free text,
    e.g. ``"m/s"``, ``"V"``, ``"rad"``; state frames in ``doc``), ``writer`` the name of the
    only task allowed to write it. ``safe`` (optional) is the value the supervisor makes
    sure is commanded at shutdown (actuator commands: propeller voltage 0).
    """

    name: str
    dtype: str = "f8"
    shape: tuple[int, ...] = ()
    unit: str = ""
    writer: str = ""
    doc: str = ""
    safe: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "shape", tuple(int(s) for s in self.shape))
        if not NAME_RE.match(self.name):
            raise ValueError(f"field {self.name!r}: name must match {NAME_RE.pattern}")
        try:
            dt = np.dtype(self.dtype)
        except TypeError:
            raise ValueError(f"field {self.name!r}: unknown dtype {self.dtype!r}") from None
        if dt.kind not in "biuf":
            raise ValueError(f"field {self.name!r}: dtype {self.dtype!r} is not numeric/bool")
        if any(s <= 0 for s in self.shape):
            raise ValueError(f"field {self.name!r}: shape {self.shape} has a non-positive size")
        if not self.writer:
            raise ValueError(f"field {self.name!r}: no writer task declared")

    @property
    def np_dtype(self) -> np.dtype:
        return np.dtype(self.dtype)

    def safe_value(self) -> float | np.ndarray:
        """The safe value broadcast to the field's shape (None if it declares none)."""
        if self.safe is None:
            return None
        return np.full(self.shape, self.safe, dtype=self.dtype) if self.shape else self.safe

    def slot_dtype(self) -> np.dtype:
        return np.dtype(
            [("seq", "<u8"), ("tick", "<i8"), ("stamp", "<f8"),
             ("value", self.np_dtype, self.shape)],
            align=True,
        )

    def to_json(self) -> dict:
        d = asdict(self)
        d["shape"] = list(self.shape)
        return d

    @classmethod
    def from_json(cls, d: dict) -> Field:
        return cls(**{**d, "shape": tuple(d.get("shape", ()))})


@dataclass(frozen=True)
class Schema:
    """An ordered set of fields plus the process roles that get a stats slot.

    ``roles`` are the names of the processes that keep timing statistics (the clock and
    every task); ``extra`` is free JSON carried in the block (the executive configuration).
    """

    fields: tuple[Field, ...]
    roles: tuple[str, ...] = ()
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "fields", tuple(self.fields))
        object.__setattr__(self, "roles", tuple(self.roles))
        seen: set[str] = set()
        for f in self.fields:
            if f.name in seen:
                raise ValueError(f"field {f.name!r} declared twice")
            seen.add(f.name)
        if len(set(self.roles)) != len(self.roles):
            raise ValueError(f"duplicate role names in {self.roles}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    def by_name(self) -> dict[str, Field]:
        return {f.name: f for f in self.fields}

    def to_json(self) -> str:
        return json.dumps(
            {"fields": [f.to_json() for f in self.fields], "roles": list(self.roles),
             "extra": self.extra},
            sort_keys=True, separators=(",", ":"),
        )

    @classmethod
    def from_json(cls, text: str | bytes) -> Schema:
        d = json.loads(text)
        return cls(tuple(Field.from_json(f) for f in d["fields"]), tuple(d["roles"]),
                   d.get("extra", {}))

    def digest(self) -> str:
        return hashlib.sha256(self.to_json().encode()).hexdigest()[:16]

    def layout(self) -> Layout:
        return Layout.of(self)


@dataclass(frozen=True)
class Layout:
    """Byte offsets inside the shared-memory block."""

    schema_off: int
    schema_len: int
    field_offs: tuple[int, ...]
    data_off: int
    data_end: int
    stats_offs: tuple[int, ...]
    size: int

    @classmethod
    def of(cls, schema: Schema) -> Layout:
        text = schema.to_json().encode()
        off = HEADER_SIZE
        schema_off = off
        off = _round_up(off + len(text))
        data_off = off
        offs = []
        for f in schema.fields:
            offs.append(off)
            off = _round_up(off + f.slot_dtype().itemsize)
        data_end = off
        stats = []
        for _ in schema.roles:
            stats.append(off)
            off = _round_up(off + STATS_DTYPE.itemsize)
        return cls(schema_off, len(text), tuple(offs), data_off, data_end, tuple(stats),
                   max(off, HEADER_SIZE + _ALIGN))


def field_list(fields: Iterable[Field | dict]) -> tuple[Field, ...]:
    """Accept Field objects or their JSON dicts."""
    return tuple(f if isinstance(f, Field) else Field.from_json(f) for f in fields)


def unknown(names: Sequence[str], schema: Schema) -> list[str]:
    """Names in ``names`` that are not fields of ``schema``."""
    known = set(schema.names)
    return [n for n in names if n not in known]
