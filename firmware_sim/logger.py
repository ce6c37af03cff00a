"""The logger task: every bus field, every tick, to a self-describing MCAP file.

Encoding: one MCAP channel per bus field, topic ``/bus/<field>``, message encoding
``json``, schema encoding ``jsonschema`` (Foxglove reads both). Each message is
``{"tick", "time", "seq", "stamp", "valid", "value"}`` (time/stamp in s of executive time;
``value`` a number, bool or nested list; ``stamp`` null when never written). The field's
unit, dtype, shape, writer and doc are in the channel metadata and in the JSON schema's
descriptions; the whole bus schema and the run's plan are in a metadata record
``phoenix-hil/bus``. log_time = tick time in ns, publish_time = the field's stamp in ns,
so a lockstep run's file depends only on its inputs (byte-identical when repeated).

Crash safety: the writer is chunked with one chunk per tick (``Writer.flush()`` after each
tick's messages closes the chunk and flushes the stream to the kernel; no fsync, so a
process kill loses nothing the kernel has, a power cut may). A killed logger leaves a file
with no summary/footer and possibly a partial last chunk; :func:`read_log` reads it
sequentially and stops at the first incomplete record, which is at a tick boundary, so
every tick it returns is complete (mcap's own ``NonSeekingReader(f).iter_messages(
log_time_order=False)`` also yields every message before the cut, then raises). A cleanly
stopped logger writes the summary section
(chunk and message indexes, statistics), so Foxglove opens it indexed.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata
from mcap.records import Schema as McapSchema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from firmware_sim.bus import Sample
from firmware_sim.schema import Field
from firmware_sim.task import Task, Tick

TOPIC_PREFIX = "/bus/"
METADATA_NAME = "phoenix-hil/bus"


def _json_type(f: Field) -> dict:
    kind = np.dtype(f.dtype).kind
    base = {"f": "number", "i": "integer", "u": "integer", "b": "boolean"}[kind]
    t: dict = {"type": base}
    for n in reversed(f.shape):
        t = {"type": "array", "items": t, "minItems": n, "maxItems": n}
    t["description"] = f"unit: {f.unit or '-'}"
    return t


def field_jsonschema(f: Field) -> dict:
    """The JSON schema of one field's messages (units and writer in descriptions)."""
    return {
        "type": "object",
        "title": f.name,
        "description": f"{f.doc} [unit: {f.unit or '-'}; dtype {f.dtype}; shape "
                       f"{list(f.shape)}; writer {f.writer}]".strip(),
        "properties": {
            "tick": {"type": "integer", "description": "executive tick of this log entry"},
            "time": {"type": "number", "description": "executive time of the tick, s"},
            "seq": {"type": "integer", "description": "completed writes of the field"},
            "stamp": {"type": ["number", "null"],
                      "description": "executive time of the last write, s"},
            "valid": {"type": "boolean", "description": "written and not torn"},
            "value": _json_type(f),
        },
    }


def _num(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _value(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


class McapLogger(Task):
    """Observer task writing the whole bus each tick to ``path`` (MCAP)."""

    observer = True

    def __init__(self, path: str, compression: str = "zstd") -> None:
        if compression not in ("zstd", "lz4", "none"):
            raise ValueError(f"compression: one of zstd, lz4, none; got {compression!r}")
        self.path = Path(path)
        self.compression = compression
        self._f: IO[bytes] | None = None
        self._w: Writer | None = None
        self._chan: dict[str, int] = {}

    def setup(self) -> None:
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}[self.compression]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")
        w = self._w = Writer(self._f, compression=comp)
        w.start(profile="", library="phoenix-hil")
        schema = self.bus.schema
        for f in schema.fields:
            sid = w.register_schema(f.name, "jsonschema",
                                    json.dumps(field_jsonschema(f), sort_keys=True).encode())
            meta = {"unit": f.unit, "writer": f.writer, "dtype": f.dtype,
                    "shape": json.dumps(list(f.shape)), "doc": f.doc}
            self._chan[f.name] = w.register_channel(TOPIC_PREFIX + f.name, "json", sid, meta)
        w.add_metadata(METADATA_NAME, {"schema": self._schema_text()})
        w.flush()

    def _schema_text(self) -> str:
        """The bus schema and plan, with this logger's own output path blanked (it is not
        an input of the run, so two runs differing only in it log identical bytes)."""
        d = json.loads(self.bus.schema.to_json())
        for t in d.get("extra", {}).get("plan", {}).get("tasks", []):
            if t["name"] == self.name and "path" in t["params"]:
                t["params"]["path"] = "(this file)"
        return json.dumps(d, sort_keys=True, separators=(",", ":"))

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> None:
        w = self._w
        log_ns = round(tick.time * 1e9)
        for name, s in inputs.items():
            stamp = _num(s.stamp) if s.valid else None
            msg = {"tick": tick.number, "time": tick.time, "seq": s.seq, "stamp": stamp,
                   "valid": s.valid, "value": _value(s.value)}
            w.add_message(self._chan[name], log_time=log_ns,
                          publish_time=round(stamp * 1e9) if stamp is not None else log_ns,
                          data=json.dumps(msg, separators=(",", ":")).encode(),
                          sequence=tick.number)
        w.flush()  # one chunk per tick: the file is complete up to this tick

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
            chans[rec.id] = rec
        elif isinstance(rec, Message):
            ch = chans[rec.channel_id]
            msg = json.loads(rec.data)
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
