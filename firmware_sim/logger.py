"""The logger task: every bus field, every tick, to a self-describing, compressed MCAP file.

Encoding (log format 2, firmware_sim.log_format): one channel per writer task, topic
``/bus/<writer>``, one CDR message per writer per tick holding every field that task
writes (value, seq, write tick, stamp, valid each), schema encoding ``ros2msg`` with the definitions
in the file, which Foxglove decodes as it is. The whole bus schema, the run's plan
(run-local parameters, :data:`RUN_LOCAL`, blanked) and the format version are in a
metadata record ``phoenix-hil/bus``. log_time = publish_time = tick time in ns, sequence
= tick number, so a lockstep run's file depends only on its inputs (byte-identical when
repeated with the same seed).

Size: chunks of ``chunk_ticks`` ticks (default 8, one second at 8 Hz) compressed with zstd
(or lz4), and no per-message index (the chunk index still lets a reader seek by time, and
Foxglove reads such a file): about 0.5 kB per tick of the Phoenix bus (2.3 MB for 600 s).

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
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

from firmware_sim.bus import Sample
from firmware_sim.log_format import (
    LOG_FORMAT,
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    TOPIC_PREFIX,
    GroupCodec,
    LogFormatError,
    check_format,
    group_schema_name,
    writer_groups,
)
from firmware_sim.schema import Field, Schema
from firmware_sim.task import Task, Tick

METADATA_NAME = "phoenix-hil/bus"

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
        self._groups: list[tuple[int, GroupCodec]] = []
        self._open_ticks = 0

    def setup(self) -> None:
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}[self.compression]
        codecs = [GroupCodec(w, fs) for w, fs in writer_groups(self.bus.schema.fields)]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")
        w = self._w = Writer(self._f, compression=comp, chunk_size=1 << 26,
                             index_types=IndexType.CHUNK | IndexType.METADATA)
        w.start(profile="", library="phoenix-hil")
        for c in codecs:
            sid = w.register_schema(group_schema_name(c.writer), SCHEMA_ENCODING,
                                    c.msgdef().encode())
            self._groups.append((w.register_channel(TOPIC_PREFIX + c.writer,
                                                    MESSAGE_ENCODING, sid, c.metadata()), c))
        w.add_metadata(METADATA_NAME, {"schema": self._schema_text(),
                                       "log_format": str(LOG_FORMAT)})
        w.flush()

    def _schema_text(self) -> str:
        """The bus schema and plan, with the run-local task parameters blanked (this
        run's pty paths, output files and Zenoh endpoints, :data:`RUN_LOCAL`: not inputs of
        the run, so two runs of one seed log identical bytes wherever they ran), and without
        how the tasks were spread over processes (``lockstep_processes``: the same values
        either way)."""
        d = json.loads(self.bus.schema.to_json())
        d.get("extra", {}).get("plan", {}).pop("lockstep_processes", None)
        for t in d.get("extra", {}).get("plan", {}).get("tasks", []):
            t["params"] = _blank_local(t["params"])
        return json.dumps(d, sort_keys=True, separators=(",", ":"))

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> None:
        w = self._w
        log_ns = round(tick.time * 1e9)
        number, t = tick.number, tick.time
        for chan, codec in self._groups:
            w.add_message(chan, log_ns, codec.pack(number, t, inputs), log_ns, number)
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
    """Read a logger file (complete or cut short) into per-tick rows (fields in bus order,
    each row ``{field: {"tick", "time", "seq", "stamp", "valid", "value"}}``); ValueError
    (:class:`~firmware_sim.log_format.LogFormatError`) for a file of another log format."""
    schema: Schema | None = None
    codecs: dict[int, GroupCodec] = {}
    ticks: dict[int, dict[str, dict]] = {}
    footer, error = False, None
    for rec in iter_records(path):
        if isinstance(rec, Exception):
            error = f"{type(rec).__name__}: {rec}"
            break
        if isinstance(rec, Metadata):
            if rec.name == METADATA_NAME:
                check_format(rec.metadata, str(path))
                schema = Schema.from_json(rec.metadata["schema"])
        elif isinstance(rec, Channel):
            if rec.id in codecs or not rec.topic.startswith(TOPIC_PREFIX):
                continue
            if schema is None:
                check_format({}, str(path))  # bus channels before the version: format 1
            if rec.message_encoding != MESSAGE_ENCODING:
                raise LogFormatError(f"{path}: channel {rec.topic} is "
                                     f"{rec.message_encoding!r}, not {MESSAGE_ENCODING!r}")
            by_name = schema.by_name()
            codecs[rec.id] = GroupCodec(rec.metadata["writer"], [
                by_name[n] for n in json.loads(rec.metadata["fields"])])
        elif isinstance(rec, Message):
            codec = codecs.get(rec.channel_id)
            if codec is not None:
                tick, _, fields = codec.unpack(rec.data)
                ticks.setdefault(tick, {}).update(fields)
        elif type(rec).__name__ == "Footer":
            footer = True
    logged = {f.name for c in codecs.values() for f in c.fields}
    fields = [f for f in schema.fields if f.name in logged] if schema is not None else []
    n = len(fields)
    rows = [ticks[k] for k in sorted(ticks) if len(ticks[k]) == n]
    # complete: the footer and the closing magic after it (a cut inside the magic is a cut)
    return LogContents(fields, rows, footer and error is None, error)


def _columns(f: Field) -> list[str]:
    if not f.shape:
        return [f.name]
    return [f"{f.name}[{','.join(map(str, i))}]" for i in np.ndindex(*f.shape)]


def export_csv(log: LogContents | str | Path, out: IO[str], meta: bool = False,
               units: bool = False) -> int:
    """Write a log (a file's path or what :func:`read_log` read from it) as CSV to ``out``:
    tick, time, one column per field element (arrays flattened as ``name[i]``), with
    ``meta`` also ``name.seq`` / ``name.stamp``. With ``units`` a second header row gives
    each column's unit. Returns the number of ticks."""
    if not isinstance(log, LogContents):
        log = read_log(log)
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
