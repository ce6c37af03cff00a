"""The logger's message encoding (log format 2): one CDR message per writer task per tick.

A channel per task that writes bus fields (the field's ``writer``), topic
``/bus/<writer>``, message encoding ``cdr`` (OMG CDR, little-endian, XCDR1 as ROS 2 uses
it), schema encoding ``ros2msg`` with the definitions in the file, which Foxglove decodes
as it is. The group's schema ``phoenix_hil/msg/<Writer>`` (the writer in CamelCase) is::

    int64 tick                          # executive tick of this log entry
    float64 time                        # executive time of the tick, s
    phoenix_hil/<Sample> <member>       # one per field the task writes: its scalar
                                        # fields in bus order, then its array fields

and each field is a nested ``phoenix_hil/msg/Sample<Type>[x<N>]`` (``SampleFloat64``,
``SampleUint8x512``, ...; one definition per value type, appended to the schema after
``===`` / ``MSG:`` lines), the members of the bus's ``Sample`` in its order::

    T value         # or T[N]: T from the dtype (f8 float64, i4 int32, u1 uint8, b1 bool,
                    # ...), N the product of the shape (row-major)
    uint64 seq      # completed writes of the field
    int64 tick      # executive tick of the last write (-1: left half-written, repaired)
    float64 stamp   # executive time of the last write, s (meaningful when valid)
    bool valid      # written and not torn

CDR aligns every primitive to its size counted from the end of the 4-byte encapsulation
header ``00 01 00 00``, so the packing pads before a value and before ``seq`` (offsets
fixed per group: one precompiled ``struct`` per group, the scalar samples packed straight
from the bus's tuples). The member name is the field's name in lower case (ros2msg member
names are lower-case: ``est_F`` is ``est_f``); the field's own name, unit, dtype, shape
and doc are in the member's comment, and the channel metadata ``fields`` lists the
group's field names (JSON) in message order. Plotting in Foxglove: ``/bus/dcc.est_x.value``.

The version: the ``phoenix-hil/bus`` metadata record carries ``log_format`` (:data:`LOG_FORMAT`).
Format 1 (no ``log_format``) had a channel per field (``/bus/<field>``, 66 messages per
tick of the Phoenix bus); :func:`check_format` refuses it and any other version.

Why per writer: a task writes its fields in one bus write, so they share a tick and a
stamp; the MCAP library's per-message cost (a Python record builder) was most of the
logger's CPU with one message per field. Every Phoenix task writes every tick, so a group
is logged every tick, seq changed or not: each message stands alone and each tick is
whole (see firmware_sim.logger).
"""

from __future__ import annotations

import json
import math
import operator
import re
import struct
from collections.abc import Mapping, Sequence
from itertools import chain
from typing import Any

import numpy as np

from firmware_sim.bus import Sample
from firmware_sim.schema import Field

LOG_FORMAT = 2
"""The version of this encoding, stored as ``log_format`` in the ``phoenix-hil/bus``
metadata record."""
TOPIC_PREFIX = "/bus/"
MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
CDR_LE = b"\x00\x01\x00\x00"
"""The CDR encapsulation header: plain CDR, little-endian."""
PACKAGE = "phoenix_hil"
_MEMBER_RE = re.compile(r"^(?!.*__)(?!.*_$)[a-z][a-z0-9_]*$")  # ros2msg member names
_SEP = "=" * 80

# numpy dtype -> (ros2msg type, struct code)
_TYPES = {"f8": ("float64", "d"), "f4": ("float32", "f"), "i8": ("int64", "q"),
          "i4": ("int32", "i"), "i2": ("int16", "h"), "i1": ("int8", "b"),
          "u8": ("uint64", "Q"), "u4": ("uint32", "I"), "u2": ("uint16", "H"),
          "u1": ("uint8", "B"), "b1": ("bool", "?")}


class LogFormatError(ValueError):
    """A file or a bus this encoding cannot handle (wrong version, unloggable field)."""


def check_format(meta: Mapping[str, str], where: str) -> None:
    """Refuse a ``phoenix-hil/bus`` metadata record of another log format."""
    got = meta.get("log_format")
    if got != str(LOG_FORMAT):
        old = ("format 1 (one channel per field)" if got is None else f"format {got}")
        raise LogFormatError(f"{where}: a phoenix-hil log of {old}; this version reads "
                             f"format {LOG_FORMAT} only: rerun the run to log it again")


def _kind(f: Field) -> tuple[str, str]:
    dt = np.dtype(f.dtype)
    key = "b1" if dt.kind == "b" else f"{dt.kind}{dt.itemsize}"
    if key not in _TYPES:
        raise LogFormatError(f"field {f.name!r}: dtype {f.dtype!r} has no ros2msg type")
    return _TYPES[key]


def _camel(name: str, lead: str) -> str:
    camel = "".join(p[:1].upper() + p[1:] for p in name.split("_") if p)
    return camel if camel[:1].isalpha() else lead + camel


def _count(f: Field) -> int:
    """Elements of an array field (0 for a scalar)."""
    return int(np.prod(f.shape)) if f.shape else 0


def sample_type(f: Field) -> str:
    """The nested ros2msg type of one field: ``Sample<Type>`` or ``Sample<Type>x<N>``."""
    ros, _ = _kind(f)
    n = _count(f)
    return f"Sample{_camel(ros, 'T')}{f'x{n}' if f.shape else ''}"


def member_name(f: Field) -> str:
    """The field's member name in its group message (ros2msg: lower case)."""
    m = f.name.lower()
    if not _MEMBER_RE.match(m):
        raise LogFormatError(f"field {f.name!r}: {m!r} is no ros2msg member name (lower-"
                             f"case letters, digits, single underscores, not ending in _)")
    return m


def group_schema_name(writer: str) -> str:
    """The ros2msg type of one writer's messages: ``phoenix_hil/msg/<CamelCase writer>``."""
    return f"{PACKAGE}/msg/{_camel(writer, 'W')}"


def _sample_msgdef(f: Field) -> str:
    ros, _ = _kind(f)
    return "\n".join([
        f"MSG: {PACKAGE}/msg/{sample_type(f)}",
        "# one bus field as the logger read it at the tick",
        f"{ros}{f'[{_count(f)}]' if f.shape else ''} value"
        + ("  # row-major array" if f.shape else ""),
        "uint64 seq  # completed writes of the field",
        "int64 tick  # executive tick of the last write (-1: left half-written, repaired)",
        "float64 stamp  # executive time of the last write, s (meaningful when valid)",
        "bool valid  # written and not torn"])


class GroupCodec:
    """Packs and unpacks the CDR messages of one writer's fields (module docstring);
    ``fields`` in message order (scalars, then arrays, each in the given order)."""

    def __init__(self, writer: str, fields: Sequence[Field]) -> None:
        if not fields:
            raise LogFormatError(f"writer {writer!r}: no fields to log")
        self.writer = writer
        self.fields = (*(f for f in fields if not f.shape), *(f for f in fields if f.shape))
        self.members = [member_name(f) for f in self.fields]
        dup = {m for m in self.members if self.members.count(m) > 1}
        if dup:
            raise LogFormatError(f"writer {writer!r}: fields {[f.name for f in self.fields]} "
                                 f"share the member name(s) {sorted(dup)} (lower case)")
        fmt, off = ["<4sqd"], 16  # tick, time; offsets count from after the header
        for f in self.fields:
            _, code = _kind(f)
            size = np.dtype(f.dtype).itemsize
            n = _count(f)
            pad = -off % size
            nbytes = size * max(n, 1)
            off += pad + nbytes
            tail = -off % 8  # seq, tick, stamp
            off += tail + 25
            fmt.append(f"{pad or ''}{'x' if pad else ''}{f'{nbytes}s' if n else code}"
                       f"{tail or ''}{'x' if tail else ''}Qqd?")
        self._struct = struct.Struct("".join(fmt))
        self.size = self._struct.size
        scalars = [f.name for f in self.fields if not f.shape]
        self._scalars = (operator.itemgetter(*scalars) if len(scalars) > 1
                         else (lambda d: (d[scalars[0]],)) if scalars else (lambda d: ()))
        # the array fields: (name, little-endian dtype, value bytes)
        self._arrays = [(f.name, np.dtype(f.dtype).newbyteorder("<"),
                         np.dtype(f.dtype).itemsize * _count(f)) for f in self.fields if f.shape]

    def msgdef(self) -> str:
        """The group's ros2msg definition with its nested sample types appended."""
        lines = [f"# {TOPIC_PREFIX}{self.writer}: the bus fields task {self.writer} writes, "
                 f"one message per executive tick (phoenix-hil log format {LOG_FORMAT})",
                 "int64 tick  # executive tick of this log entry",
                 "float64 time  # executive time of the tick, s"]
        nested: dict[str, str] = {}
        for f, m in zip(self.fields, self.members, strict=True):
            doc = f" {f.doc}" if f.doc else ""
            lines.append(f"{PACKAGE}/{sample_type(f)} {m}  # {f.name} [unit: {f.unit or '-'}"
                         f"; dtype {f.dtype}; shape {list(f.shape)}]{doc}")
            nested.setdefault(sample_type(f), _sample_msgdef(f))
        return "\n".join([*lines, *(f"{_SEP}\n{d}" for d in nested.values()), ""])

    def metadata(self) -> dict[str, str]:
        """The channel metadata: the writer and its field names in message order."""
        return {"writer": self.writer, "fields": json.dumps([f.name for f in self.fields])}

    def pack(self, tick: int, time: float, inputs: Mapping[str, Sample]) -> bytes:
        """One message: the group's fields as read at ``tick`` (executive time ``time``, s),
        each ``inputs[name]`` a :class:`~firmware_sim.bus.Sample`."""
        args: list[Any] = [CDR_LE, tick, time, *chain.from_iterable(self._scalars(inputs))]
        for name, dt, nbytes in self._arrays:
            value, *rest = inputs[name]
            v = np.asarray(value, dtype=dt).tobytes()
            if len(v) != nbytes:
                raise ValueError(f"field {name!r}: an array value of {len(v)} bytes where "
                                 f"the field has {nbytes}")
            args += (v, *rest)
        return self._struct.pack(*args)

    def unpack(self, data: bytes) -> tuple[int, float, dict[str, dict[str, Any]]]:
        """(tick, time, {field: {"tick", "time", "seq", "stamp", "valid", "value"}}) of one
        message: ``tick``/``time`` the log entry's, ``stamp`` None unless valid and finite,
        a non-finite scalar value None, arrays nested lists in the field's shape."""
        if len(data) != self.size:
            raise LogFormatError(f"{TOPIC_PREFIX}{self.writer}: message of {len(data)} bytes,"
                                 f" the group's layout has {self.size}")
        _, tick, time, *vals = self._struct.unpack(data)
        out = {}
        for i, f in enumerate(self.fields):
            value, seq, _, stamp, valid = vals[5 * i:5 * i + 5]
            if f.shape:
                value = np.frombuffer(value, np.dtype(f.dtype).newbyteorder("<")).reshape(
                    f.shape).tolist()
            elif isinstance(value, float) and not math.isfinite(value):
                value = None
            out[f.name] = {"tick": tick, "time": time, "seq": seq,
                           "stamp": stamp if valid and math.isfinite(stamp) else None,
                           "valid": bool(valid), "value": value}
        return tick, time, out


def writer_groups(fields: Sequence[Field]) -> list[tuple[str, list[Field]]]:
    """The bus fields grouped by writer: writers in order of their first field, fields in
    bus order."""
    groups: dict[str, list[Field]] = {}
    for f in fields:
        groups.setdefault(f.writer, []).append(f)
    return list(groups.items())
