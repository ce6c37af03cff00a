"""The logger task: every bus field, every tick, to a self-describing, compressed MCAP file.

Encoding: one MCAP channel per bus field, topic ``/bus/<field>``, message encoding ``cdr``
(OMG CDR, little-endian), schema encoding ``ros2msg`` with the message definition in the
file (schema ``phoenix_hil/msg/<Field>``, the field's name in CamelCase), which Foxglove
decodes as it is. Each message is
packed as (offsets after the 4-byte CDR encapsulation header ``00 01 00 00``; every
member is at an offset aligned to its size, so CDR needs no padding)::

    offset  ros2msg type   name    meaning
         0  int64          tick    executive tick of this log entry
         8  float64        time    executive time of the tick, s
        16  uint64         seq     completed writes of the field
        24  float64        stamp   executive time of the last write, s (NaN: never written)
        32  T or T[N]      value   the field's value; T from its dtype (f8 float64, i4
                                   int32, u1 uint8, b1 bool, ...), N = the product of its
                                   shape (row-major; the shape is in the channel metadata)
    32 + size  bool        valid   written and not torn

The field's unit, dtype, shape, writer and doc are in the channel metadata and in the
message definition's comments; the whole bus schema and the run's plan are in a metadata
record ``phoenix-hil/bus`` (run-local parameters, :data:`RUN_LOCAL`, blanked). log_time =
tick time in ns, publish_time = the field's stamp in ns, so a lockstep run's file depends
only on its inputs (byte-identical when repeated with the same seed).

Size: chunks of ``chunk_ticks`` ticks (default 8, one second at 8 Hz) compressed with zstd
(or lz4), and no per-message index (the chunk index still lets a reader seek by time, and
Foxglove reads such a file): about 0.3 kB per tick of the Phoenix bus instead of 3.8 kB
as one JSON chunk per tick.

Crash safety: ``Writer.flush()`` after every ``chunk_ticks`` ticks closes the chunk and
flushes the stream to the kernel (no fsync, so a process kill loses only the ticks of the
open chunk, at most ``chunk_ticks - 1``; a power cut may lose more). A killed logger
leaves a file with no summary/footer and possibly a partial last chunk; :func:`read_log`
reads it sequentially and stops at the first incomplete record, which is at a chunk (so a
tick) boundary, so every tick it returns is complete (mcap's own
``NonSeekingReader(f).iter_messages(log_time_order=False)`` also yields every message
before the cut, then raises). A cleanly stopped logger writes the summary section (chunk
index, statistics), so Foxglove opens it indexed.
"""

from __future__ import annotations

import csv
import json
import math
import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata
from mcap.records import Schema as McapSchema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

from firmware_sim.bus import Sample
from firmware_sim.schema import Field
from firmware_sim.task import Task, Tick

TOPIC_PREFIX = "/bus/"
METADATA_NAME = "phoenix-hil/bus"
MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
CDR_LE = b"\x00\x01\x00\x00"
"""The CDR encapsulation header: plain CDR, little-endian."""

RUN_LOCAL = ("url", "urls", "path", "events_path", "stats_path", "connect", "listen")
"""Task parameter keys (at any depth) that name where a run's ptys, files and Zenoh
endpoints were; the logged plan shows them as ``(run-local)``."""


def _blank_local(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: "(run-local)" if k in RUN_LOCAL and v is not None else _blank_local(v)
                for k, v in obj.items()}
    if isinstance(obj, list):
        return [_blank_local(v) for v in obj]
    return obj


# numpy dtype -> (ros2msg type, struct code)
_TYPES = {"f8": ("float64", "d"), "f4": ("float32", "f"), "i8": ("int64", "q"),
          "i4": ("int32", "i"), "i2": ("int16", "h"), "i1": ("int8", "b"),
          "u8": ("uint64", "Q"), "u4": ("uint32", "I"), "u2": ("uint16", "H"),
          "u1": ("uint8", "B"), "b1": ("bool", "?")}


def _kind(f: Field) -> tuple[str, str]:
    dt = np.dtype(f.dtype)
    key = "b1" if dt.kind == "b" else f"{dt.kind}{dt.itemsize}"
    if key not in _TYPES:
        raise ValueError(f"field {f.name!r}: dtype {f.dtype!r} has no ros2msg type")
    return _TYPES[key]


def schema_name(f: Field) -> str:
    """The ros2msg type of one field's messages: ``phoenix_hil/msg/<CamelCase name>``."""
    camel = "".join(p[:1].upper() + p[1:] for p in f.name.split("_") if p)
    return f"phoenix_hil/msg/{camel if camel[:1].isalpha() else 'F' + camel}"


def field_msgdef(f: Field) -> str:
    """The ros2msg definition of one field's messages (units and writer in comments)."""
    ros, _ = _kind(f)
    n = int(np.prod(f.shape)) if f.shape else 0
    doc = f"{f.doc} " if f.doc else ""
    return "\n".join([
        f"# {f.name}: {doc}[unit: {f.unit or '-'}; dtype {f.dtype}; shape {list(f.shape)}; "
        f"writer {f.writer}]",
        "int64 tick  # executive tick of this log entry",
        "float64 time  # executive time of the tick, s",
        "uint64 seq  # completed writes of the field",
        "float64 stamp  # executive time of the last write, s (NaN: never written)",
        f"{ros}{f'[{n}]' if f.shape else ''} value  # unit: {f.unit or '-'}"
        + (f"; row-major, shape {list(f.shape)}" if len(f.shape) > 1 else ""),
        "bool valid  # written and not torn",
        ""])


class FieldCodec:
    """Packs and unpacks one field's CDR messages (layout in the module docstring)."""

    def __init__(self, f: Field) -> None:
        self.field = f
        _, code = _kind(f)
        self.n = int(np.prod(f.shape)) if f.shape else 0
        self.head = struct.Struct("<4sqdQd")
        self.scalar = struct.Struct(f"<4sqdQd{code}?")
        self._np = np.dtype(f.dtype).newbyteorder("<")
        self.size = self.head.size + self._np.itemsize * max(self.n, 1) + 1

    def pack(self, tick: int, time: float, s: Sample) -> bytes:
        stamp = float(s.stamp) if s.valid else math.nan
        if self.n:
            v = np.ascontiguousarray(s.value, dtype=self._np)
            return b"".join((self.head.pack(CDR_LE, tick, time, s.seq, stamp), v.tobytes(),
                             b"\x01" if s.valid else b"\x00"))
        return self.scalar.pack(CDR_LE, tick, time, s.seq, stamp, s.value, s.valid)

    def unpack(self, data: bytes) -> dict[str, Any]:
        """One message as ``{"tick", "time", "seq", "stamp", "valid", "value"}`` (stamp
        None when never written, a non-finite scalar value None; arrays nested lists)."""
        if len(data) != self.size:
            raise ValueError(f"/bus/{self.field.name}: message of {len(data)} bytes, the "
                             f"field's layout has {self.size}")
        _, tick, time, seq, stamp = self.head.unpack_from(data)
        if self.n:
            value: Any = np.frombuffer(data, self._np, self.n, self.head.size).reshape(
                self.field.shape).tolist()
            valid = data[-1] == 1
        else:
            *_, value, valid = self.scalar.unpack(data)
            if isinstance(value, float) and not math.isfinite(value):
                value = None
        return {"tick": tick, "time": time, "seq": seq,
                "stamp": stamp if math.isfinite(stamp) else None, "valid": bool(valid),
                "value": value}


class McapLogger(Task):
    """Observer task writing the whole bus each tick to ``path`` (MCAP); a chunk is closed
    and flushed every ``chunk_ticks`` ticks."""

    observer = True

    def __init__(self, path: str, compression: str = "zstd", chunk_ticks: int = 8) -> None:
        if compression not in ("zstd", "lz4", "none"):
            raise ValueError(f"compression: one of zstd, lz4, none; got {compression!r}")
        if isinstance(chunk_ticks, bool) or not isinstance(chunk_ticks, int) or chunk_ticks < 1:
            raise ValueError(f"chunk_ticks: an integer >= 1, got {chunk_ticks!r}")
        self.path = Path(path)
        self.compression = compression
        self.chunk_ticks = chunk_ticks
        self._f: IO[bytes] | None = None
        self._w: Writer | None = None
        self._chan: dict[str, tuple[int, FieldCodec]] = {}
        self._open_ticks = 0

    def setup(self) -> None:
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}[self.compression]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")
        w = self._w = Writer(self._f, compression=comp, chunk_size=1 << 26,
                             index_types=IndexType.CHUNK | IndexType.METADATA)
        w.start(profile="", library="phoenix-hil")
        schema = self.bus.schema
        for f in schema.fields:
            sid = w.register_schema(schema_name(f), SCHEMA_ENCODING,
                                    field_msgdef(f).encode())
            meta = {"unit": f.unit, "writer": f.writer, "dtype": f.dtype,
                    "shape": json.dumps(list(f.shape)), "doc": f.doc}
            self._chan[f.name] = (w.register_channel(TOPIC_PREFIX + f.name, MESSAGE_ENCODING,
                                                     sid, meta), FieldCodec(f))
        w.add_metadata(METADATA_NAME, {"schema": self._schema_text()})
        w.flush()

    def _schema_text(self) -> str:
        """The bus schema and plan, with the run-local task parameters blanked (this
        run's pty paths, output files and Zenoh endpoints, :data:`RUN_LOCAL`: not inputs of
        the run, so two runs of one seed log identical bytes wherever they ran)."""
        d = json.loads(self.bus.schema.to_json())
        for t in d.get("extra", {}).get("plan", {}).get("tasks", []):
            t["params"] = _blank_local(t["params"])
        return json.dumps(d, sort_keys=True, separators=(",", ":"))

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> None:
        w = self._w
        log_ns = round(tick.time * 1e9)
        for name, s in inputs.items():
            chan, codec = self._chan[name]
            stamp = s.stamp if s.valid and math.isfinite(s.stamp) else None
            w.add_message(chan, log_time=log_ns,
                          publish_time=round(stamp * 1e9) if stamp is not None else log_ns,
                          data=codec.pack(tick.number, tick.time, s), sequence=tick.number)
        self._open_ticks += 1
        if self._open_ticks >= self.chunk_ticks:  # the file is complete up to this tick
            w.flush()
            self._open_ticks = 0

    def teardown(self) -> None:
        if self._w is not None:
            self._w.finish()
            self._w = None
        if self._f is not None:
            self._f.close()
            self._f = None


@dataclass
class LogContents:
    """What :func:`read_log` found: fields (with units/writers), rows per tick, and
    whether the file ended cleanly (footer) or was cut (killed writer)."""

    fields: list[Field]
    ticks: list[dict[str, dict]]  # per tick: {field: message dict}
    complete: bool
    error: str | None


def iter_records(path: str | Path) -> Iterator[Any]:
    """MCAP records of ``path`` in order, stopping quietly at a truncated tail."""
    with open(path, "rb") as f:
        try:
            yield from StreamReader(f, skip_magic=False).records
        except (McapError, EOFError, ValueError, Exception) as exc:  # truncated tail
            yield exc


def read_log(path: str | Path) -> LogContents:
    """Read a logger file (complete or cut short) into per-tick rows."""
    schemas: dict[int, McapSchema] = {}
    chans: dict[int, Channel] = {}
    codecs: dict[int, FieldCodec] = {}
    fields: list[Field] = []
    ticks: dict[int, dict[str, dict]] = {}
    complete, error = False, None
    for rec in iter_records(path):
        if isinstance(rec, Exception):
            error = f"{type(rec).__name__}: {rec}"
            break
        if isinstance(rec, McapSchema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            if rec.id not in chans and rec.topic.startswith(TOPIC_PREFIX):
                m = rec.metadata
                fields.append(Field(rec.topic[len(TOPIC_PREFIX):], m["dtype"],
                                    tuple(json.loads(m["shape"])), m["unit"], m["writer"],
                                    m.get("doc", "")))
                if rec.message_encoding != MESSAGE_ENCODING:
                    raise ValueError(f"{path}: channel {rec.topic} is {rec.message_encoding!r}"
                                     f", not {MESSAGE_ENCODING!r} (a log of an older "
                                     f"phoenix-hil; rerun it)")
                codecs[rec.id] = FieldCodec(fields[-1])
            chans[rec.id] = rec
        elif isinstance(rec, Message):
            ch = chans[rec.channel_id]
            msg = codecs[rec.channel_id].unpack(rec.data)
            ticks.setdefault(msg["tick"], {})[ch.topic[len(TOPIC_PREFIX):]] = msg
        elif isinstance(rec, Metadata):
            pass
        elif type(rec).__name__ == "Footer":
            complete = True
    names = [f.name for f in fields]
    rows = [ticks[k] for k in sorted(ticks) if all(n in ticks[k] for n in names)]
    return LogContents(fields, rows, complete, error)


def _columns(f: Field) -> list[str]:
    if not f.shape:
        return [f.name]
    return [f"{f.name}[{','.join(map(str, i))}]" for i in np.ndindex(*f.shape)]


def export_csv(path: str | Path, out: IO[str], meta: bool = False, units: bool = False) -> int:
    """Write ``path`` as CSV to ``out``: tick, time, one column per field element (arrays
    flattened as ``name[i]``), with ``meta`` also ``name.seq`` / ``name.stamp``. With
    ``units`` a second header row gives each column's unit. Returns the number of ticks."""
    log = read_log(path)
    w = csv.writer(out, lineterminator="\n")
    head, unit_row = ["tick", "time"], ["", "s"]
    for f in log.fields:
        cols = _columns(f)
        head += cols
        unit_row += [f.unit] * len(cols)
        if meta:
            head += [f"{f.name}.seq", f"{f.name}.stamp"]
            unit_row += ["", "s"]
    w.writerow(head)
    if units:
        w.writerow(unit_row)
    for row in log.ticks:
        any_msg = next(iter(row.values()))
        line: list[Any] = [any_msg["tick"], repr(float(any_msg["time"]))]
        for f in log.fields:
            m = row[f.name]
            v = m["value"]
            vals = [v] if not f.shape else list(np.asarray(v, dtype=object).reshape(-1))
            line += ["" if x is None else (repr(x) if isinstance(x, float) else x)
                     for x in vals]
            if meta:
                line += [m["seq"], "" if m["stamp"] is None else repr(m["stamp"])]
        w.writerow(line)
    return len(log.ticks)
