"""The MCAP logger: self-describing CDR/ros2msg messages that Foxglove's own decoder reads,
compressed chunks, survives SIGKILL, CSV export."""

import csv
import json
import math
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import Writer

from firmware_sim.bus import Sample
from firmware_sim.demo import DEMO_FIELDS, demo_config
from firmware_sim.log_format import LOG_FORMAT, GroupCodec, LogFormatError
from firmware_sim.logger import read_log
from firmware_sim.schema import Field, Schema
from firmware_sim.supervisor import Executive, ExecutiveFault

# the installed entry point (``python -m hil.cli`` would duplicate hil.cli.UsageError)
CLI = [sys.executable, "-c", "import sys; from hil.cli import main; sys.exit(main())"]

TICKS = 40


@pytest.fixture(scope="module")
def clean_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    ex = Executive(demo_config(mode="lockstep", log=str(path)))
    ex.start()
    s = ex.run(ticks=TICKS)
    assert s["exit_code"] == 0
    return path


WRITERS = list(dict.fromkeys(f.writer for f in DEMO_FIELDS))  # in order of first field


def test_mcap_reader_sees_one_message_per_writer_per_tick_with_units(clean_log):
    with open(clean_log, "rb") as f:
        r = make_reader(f)
        summ = r.get_summary()
        assert summ.statistics.message_count == TICKS * len(WRITERS)
        chans = {c.topic: c for c in summ.channels.values()}
        assert sorted(chans) == sorted(f"/bus/{w}" for w in WRITERS)
        for w in WRITERS:
            c = chans[f"/bus/{w}"]
            mine = [fld for fld in DEMO_FIELDS if fld.writer == w]
            assert c.message_encoding == "cdr" and c.metadata["writer"] == w
            # scalars, then arrays (the order the packing wants), each in bus order
            assert json.loads(c.metadata["fields"]) == [
                fld.name for fld in sorted(mine, key=lambda fld: bool(fld.shape))]
            sch = summ.schemas[c.schema_id]
            assert sch.encoding == "ros2msg"
            text = sch.data.decode()
            for fld in mine:  # each member says its field's unit
                assert f" {fld.name}  # {fld.name} [unit: {fld.unit or '-'};" in text
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        assert meta["phoenix-hil/bus"]["log_format"] == str(LOG_FORMAT)
        stored = json.loads(meta["phoenix-hil/bus"]["schema"])
        assert [f["name"] for f in stored["fields"]] == [f.name for f in DEMO_FIELDS]
        msgs = list(r.iter_messages(topics=["/bus/motor_output"]))
    assert len(msgs) == TICKS
    assert [m[2].log_time for m in msgs] == [round(k * 0.125e9) for k in range(TICKS)]
    log = read_log(clean_log)
    assert [f.name for f in log.fields] == [f.name for f in DEMO_FIELDS]
    assert log.complete and log.error is None
    assert len(log.ticks) == TICKS and log.ticks[-1]["prop_voltage"]["tick"] == TICKS - 1
    assert all(set(row) == {f.name for f in DEMO_FIELDS} for row in log.ticks)


def _assert_ros_member(ros, ours, dtype, where):
    assert (ros.seq, ros.valid) == (ours["seq"], ours["valid"]), where
    assert (math.isnan(ros.stamp) and ours["stamp"] is None) or ros.stamp == ours["stamp"]
    value = ours["value"]
    if isinstance(value, list):
        assert list(ros.value) == np.array(value, dtype=dtype).ravel().tolist(), where
    elif value is None:
        assert math.isnan(ros.value), where
    else:
        assert ros.value == value, where


def test_foxglove_ros2_decoder_reads_every_message_as_read_log_does(clean_log):
    """mcap-ros2-support (Foxglove's ros2msg/CDR decoder) parses the definitions stored in
    the file and decodes every message to the values read_log returns, and its encoder
    turns them back into the very bytes the logger wrote (alignment, padding)."""
    from mcap_ros2._dynamic import serialize_dynamic
    from mcap_ros2.decoder import DecoderFactory

    rows = read_log(clean_log).ticks
    by = {f.name: f for f in DEMO_FIELDS}
    n, moving = 0, set()
    with open(clean_log, "rb") as f:
        for sch, ch, msg, ros in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages():
            row = rows[msg.sequence]
            assert ros.tick == msg.sequence and ros.time == msg.sequence * 0.125
            for name in json.loads(ch.metadata["fields"]):
                _assert_ros_member(getattr(ros, name.lower()), row[name], by[name].dtype,
                                   (ch.topic, name))
                if msg.sequence and row[name]["value"] != rows[msg.sequence - 1][name]["value"]:
                    moving.add(name)
            encode = serialize_dynamic(sch.name, sch.data.decode())[sch.name]
            assert encode(ros) == msg.data, ch.topic
            n += 1
    assert n == TICKS * len(WRITERS)
    assert {"water_u", "nav_x", "rpm_cmd", "prop_voltage"} <= moving  # not a frozen log


def test_log_is_compressed_in_chunks_of_a_second(clean_log):
    """zstd chunks of 8 ticks (one second at 8 Hz), no per-message index: the 40 ticks of
    the demo bus take 5 chunks."""
    with open(clean_log, "rb") as f:
        summ = make_reader(f).get_summary()
    chunks = summ.chunk_indexes
    assert len(chunks) == TICKS // 8
    assert {c.compression for c in chunks} == {"zstd"}
    assert all(c.compressed_size < c.uncompressed_size / 3 for c in chunks)
    assert all(not c.message_index_offsets for c in chunks)


def test_truncated_file_reads_up_to_last_complete_tick(clean_log, tmp_path):
    data = clean_log.read_bytes()
    full = read_log(clean_log).ticks
    prev = 0
    cut_file = tmp_path / "cut.mcap"
    for cut in range(8, len(data), max(1, len(data) // 150)):
        cut_file.write_bytes(data[:cut])
        log = read_log(cut_file)
        assert not log.complete
        assert log.ticks == full[:len(log.ticks)]  # a prefix of whole ticks, never garbage
        assert len(log.ticks) >= prev
        prev = len(log.ticks)
    assert prev >= TICKS - 8


def test_sigkilled_logger_leaves_readable_file(tmp_path, nothing_left):
    path = tmp_path / "killed.mcap"
    ex = Executive(demo_config(mode="lockstep", log=str(path)))
    ex.start()
    ex.step(30)  # 30 ticks: 3 chunks of 8 closed, 6 ticks in the open one
    pid = ex.pid_of("logger")
    os.kill(pid, signal.SIGKILL)
    with pytest.raises(ExecutiveFault, match="logger .*SIGKILL"):
        ex.step(5)
    nothing_left(ex.summary, ex.prefix)
    log = read_log(path)
    assert not log.complete
    assert len(log.ticks) == 24  # the logger is the last stage: ticks 0..23 were flushed
    assert [row["water_u"]["tick"] for row in log.ticks] == list(range(24))
    # mcap's own streaming reader reads the same messages before the cut
    n = 0
    with open(path, "rb") as f:
        try:
            for _ in NonSeekingReader(f).iter_messages(log_time_order=False):
                n += 1
        except Exception:  # the missing footer / partial record at the end
            pass
    assert n == 24 * len(WRITERS)


def test_csv_export_command(clean_log, tmp_path):
    out = tmp_path / "run.csv"
    r = subprocess.run([*CLI, "log", "export", str(clean_log),
                        "--csv", str(out), "--meta", "--units"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    rows = list(csv.reader(out.open()))
    head, units, body = rows[0], rows[1], rows[2:]
    assert head[:2] == ["tick", "time"] and len(body) == TICKS
    assert "prop_voltage[1]" in head and "rpm_cmd.seq" in head
    assert units[head.index("prop_voltage[0]")] == "V"
    log = read_log(clean_log)
    i = head.index("prop_voltage[1]")
    assert [float(b[i]) for b in body] == [t["prop_voltage"]["value"][1] for t in log.ticks]
    bad = subprocess.run([*CLI, "log", "export",
                          str(tmp_path / "none.mcap"), "--csv", "-"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "LOG" in bad.stderr


def test_export_to_a_closed_pipe_stops_quietly(clean_log):
    """``phoenix-hil log export LOG --csv - | head -1``: once the reader has gone, the
    export stops with the shell's code for it (141) and no traceback."""
    r_fd, w_fd = os.pipe()
    os.close(r_fd)  # the reader has left before the first byte
    try:
        r = subprocess.run([*CLI, "log", "export", str(clean_log), "--csv", "-"],
                           stdout=w_fd, stderr=subprocess.PIPE, text=True, timeout=60)
    finally:
        os.close(w_fd)
    assert (r.returncode, r.stderr) == (141, "")


DTYPES = ("f8", "f4", "i8", "i4", "i2", "i1", "u8", "u4", "u2", "u1", "b1")


def _value(rng: np.random.Generator, f: Field):
    dt = np.dtype(f.dtype)
    if dt.kind == "b":
        a = rng.integers(0, 2, f.shape or (1,)).astype(bool)
    elif dt.kind == "f":
        a = (rng.standard_normal(f.shape or (1,)) * 1e3).astype(dt)
    else:
        info = np.iinfo(dt)
        a = rng.integers(info.min, info.max, f.shape or (1,), dtype=dt, endpoint=True)
    return a if f.shape else a[0].item()


@st.composite
def groups(draw):
    """A writer's fields of any dtypes and shapes (scalars, vectors, matrices) in any
    order, hence any alignment and padding, and one tick's samples of them."""
    n = draw(st.integers(1, 6))
    fields = [Field(f"f{i}_x", draw(st.sampled_from(DTYPES)),
                    draw(st.sampled_from([(), (), (1,), (3,), (5,), (2, 3)])), "u", "w")
              for i in range(n)]
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    samples = {}
    for f in fields:
        valid = draw(st.booleans())
        samples[f.name] = Sample(_value(rng, f), draw(st.integers(0, 2**40)), 7,
                                 draw(st.floats(0, 1e6)) if valid else math.nan, valid)
    return fields, samples


@settings(max_examples=200, deadline=None)
@given(groups(), st.integers(0, 2**31), st.floats(0, 1e6))
def test_group_message_round_trips_and_matches_the_ros2_cdr_codec(group, tick, time):
    """Any mix of dtypes and shapes: the logger's packing is what mcap-ros2-support (the
    Foxglove CDR codec) decodes from the stored definition and encodes back, byte for byte,
    and the reader gets every value, seq, stamp and validity back."""
    from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

    fields, samples = group
    codec = GroupCodec("w", fields)
    data = codec.pack(tick, time, samples)
    assert len(data) == codec.size and data[:4] == b"\x00\x01\x00\x00"
    got_tick, got_time, back = codec.unpack(data)
    assert (got_tick, got_time) == (tick, time)
    name = "phoenix_hil/msg/W"
    ros = generate_dynamic(name, codec.msgdef())[name](data)
    assert serialize_dynamic(name, codec.msgdef())[name](ros) == data
    assert (ros.tick, ros.time) == (tick, time)
    for f in fields:
        s, m = samples[f.name], back[f.name]
        assert (m["seq"], m["valid"]) == (s.seq, s.valid)
        assert m["stamp"] == (s.stamp if s.valid else None)
        if f.shape:  # nested lists in the field's shape
            assert np.array_equal(np.array(m["value"], dtype=f.dtype), s.value)
            assert np.shape(m["value"]) == f.shape
        else:
            assert m["value"] == s.value and type(m["value"]) is type(s.value)
        _assert_ros_member(getattr(ros, f.name), m, f.dtype, f.name)


def test_member_names_are_lower_case_and_must_stay_distinct():
    """ros2msg member names are lower case: the DCC's est_F is the member est_f (and the
    decoder reads it); two fields of one writer that differ only in case cannot be logged,
    nor a name ros2msg refuses: both are refused at set-up, naming the fields."""
    from mcap_ros2._dynamic import generate_dynamic

    fields = [Field("est_F", "f8", (), "N", "dcc"), Field("est_u_f", "f8", (), "m/s", "dcc")]
    codec = GroupCodec("dcc", fields)
    data = codec.pack(3, 0.375, {"est_F": Sample(-2.5, 4, 3, 0.375, True),
                                 "est_u_f": Sample(0.25, 4, 3, 0.375, True)})
    ros = generate_dynamic("phoenix_hil/msg/Dcc", codec.msgdef())["phoenix_hil/msg/Dcc"](data)
    assert (ros.est_f.value, ros.est_u_f.value) == (-2.5, 0.25)
    assert "phoenix_hil/SampleFloat64 est_f  # est_F [unit: N;" in codec.msgdef()
    with pytest.raises(LogFormatError, match=r"share the member name\(s\) \['est_f'\]"):
        GroupCodec("dcc", [*fields, Field("est_f", "f8", (), "N", "dcc")])
    with pytest.raises(LogFormatError, match="'a__b'.*no ros2msg member name"):
        GroupCodec("x", [Field("a__b", "f8", (), "", "x")])


@pytest.mark.parametrize("version", [None, "3"])
def test_a_log_of_another_format_is_refused_naming_it(tmp_path, version):
    """Format 1 (a channel per field, no log_format) or an unknown version: read_log
    refuses it, and `log info` / `log export` exit 2 naming LOG and the format."""
    path = tmp_path / "other.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="phoenix-hil")
        meta = {"schema": Schema((Field("depth", writer="aux"),)).to_json()}
        if version is not None:
            meta["log_format"] = version
        w.add_metadata("phoenix-hil/bus", meta)
        sid = w.register_schema("phoenix_hil/msg/Depth", "ros2msg", b"float64 value")
        ch = w.register_channel("/bus/depth", "cdr", sid, {})
        w.add_message(ch, 0, b"\x00\x01\x00\x00" + bytes(8), 0)
        w.finish()
    old = "format 1 (one channel per field)" if version is None else f"format {version}"
    with pytest.raises(LogFormatError, match=re.escape(f"{old}; this version reads format 2")):
        read_log(path)
    for cmd in (["log", "info", str(path)], ["log", "export", str(path), "--csv", "-"]):
        r = subprocess.run([*CLI, *cmd], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and "LOG:" in r.stderr and old in r.stderr, r.stderr
        assert r.stdout == ""
