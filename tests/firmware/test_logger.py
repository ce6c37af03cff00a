"""The MCAP logger: self-describing CDR/ros2msg messages that Foxglove's own decoder reads,
compressed chunks, survives SIGKILL, CSV export."""

import csv
import json
import math
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader

from firmware_sim.demo import DEMO_FIELDS, demo_config
from firmware_sim.logger import read_log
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


def test_mcap_reader_sees_every_field_every_tick_with_units(clean_log):
    with open(clean_log, "rb") as f:
        r = make_reader(f)
        summ = r.get_summary()
        assert summ.statistics.message_count == TICKS * len(DEMO_FIELDS)
        chans = {c.topic: c for c in summ.channels.values()}
        for fld in DEMO_FIELDS:
            c = chans[f"/bus/{fld.name}"]
            assert c.message_encoding == "cdr"
            assert c.metadata["unit"] == fld.unit and c.metadata["writer"] == fld.writer
            sch = summ.schemas[c.schema_id]
            assert sch.encoding == "ros2msg"
            assert f"writer {fld.writer}]" in sch.data.decode()
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        stored = json.loads(meta["phoenix-hil/bus"]["schema"])
        assert [f["name"] for f in stored["fields"]] == [f.name for f in DEMO_FIELDS]
        msgs = list(r.iter_messages(topics=["/bus/prop_voltage"]))
    assert len(msgs) == TICKS
    assert [m[2].log_time for m in msgs] == [round(k * 0.125e9) for k in range(TICKS)]
    assert read_log(clean_log).ticks[-1]["prop_voltage"]["tick"] == TICKS - 1


def test_foxglove_ros2_decoder_reads_every_message_as_read_log_does(clean_log):
    """mcap-ros2-support (Foxglove's ros2msg/CDR decoder) parses the definitions stored in
    the file and decodes every message to the values read_log returns."""
    from mcap_ros2.decoder import DecoderFactory

    rows = read_log(clean_log).ticks
    n = 0
    with open(clean_log, "rb") as f:
        for _, ch, msg, ros in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages():
            ours = rows[msg.sequence][ch.topic[len("/bus/"):]]
            assert (ros.tick, ros.time, ros.seq, ros.valid) == (
                ours["tick"], ours["time"], ours["seq"], ours["valid"])
            assert (math.isnan(ros.stamp) and ours["stamp"] is None) or ros.stamp == ours["stamp"]
            value = ours["value"]
            if isinstance(value, list):
                assert list(ros.value) == list(np.ravel(value)), ch.topic
            elif value is None:
                assert math.isnan(ros.value)
            else:
                assert ros.value == value, ch.topic
            n += 1
    assert n == TICKS * len(DEMO_FIELDS)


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
    pid = next(c.proc.pid for c in ex.children if c.role == "logger")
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
    assert n == 24 * len(DEMO_FIELDS)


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
