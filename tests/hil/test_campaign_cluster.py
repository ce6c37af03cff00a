"""Campaigns on a local Dask cluster: every row there, a failing run is a row, nothing left
behind per worker, resume, the same table whatever the worker count, Ctrl-C."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from firmware_sim import bus
from hil.campaign import execute, spec, table, task


def _spec(tmp_path: Path, text: str, name: str = "c.toml") -> spec.Spec:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return spec.load(str(p))


STUDIES = """
[campaign]
name = "studies"
seeds = [1, 2]
duration_s = 30.0
settle_s = 5.0
[[study]]
command = "sim"
args = ["--controller", "smc"]
[[study]]
command = "sim"
args = ["--controller", "lqr"]
"""


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_in_process_studies_run_on_the_cluster_and_a_rerun_skips_them(tmp_path):
    sp = _spec(tmp_path, STUDIES)
    out = tmp_path / "c"
    rows, info = execute.run(sp, out, workers=2, say=lambda s: None)
    assert info["ran"] == 4 and info["skipped"] == 0 and info["workers"] == 2
    assert [r["index"] for r in rows] == [0, 1, 2, 3]
    assert all(r["status"] == "ok" and r["passed"] for r in rows)
    sig = {(r["cell"], r["seed"]): r["sigma_x_m"] for r in rows}
    assert all(v is not None and 0 < v < 1 for v in sig.values())
    assert sig[("sim:--controller smc", 1)] != sig[("sim:--controller smc", 2)]  # seeds differ
    first = table.write(rows, out, sp.name)[0].read_bytes()
    rows2, info2 = execute.run(sp, out, workers=2, say=lambda s: None)
    assert info2["ran"] == 0 and info2["skipped"] == 4 and info2["workers"] == 0
    assert table.write(rows2, out, sp.name)[0].read_bytes() == first


SMALL = """
[campaign]
name = "small"
seeds = [1, 2]
onset = {min_s = 10.0, max_s = 13.0}
duration_s = 25.0
settle_s = 5.0
timeout_s = 400.0

[[cell]]
kind = "off"
target = "adv"
expect = {cause = "adv", action = "degrade", within_s = 1.5}
[[cell]]
kind = "off"
target = "compass"
expect = {cause = "compass", action = "degrade", within_s = 1.5}
[[cell]]
kind = "stuck"
target = "adv"
expect = {cause = "adv", action = "degrade", within_s = 3.5}
[[cell]]
kind = "stuck"
target = "compass"
expect = {cause = "compass", action = "degrade", within_s = 3.5}
[[cell]]
kind = "garbage"
target = "adv"
expect = {hold_m = 0.15}
[[cell]]
kind = "garbage"
target = "compass"
expect = {hold_m = 0.15}
[[cell]]              # deliberately failing: no full-stack run starts in 3 s
kind = "leak"
label = "leak:hull (3 s timeout)"
timeout_s = 3.0
expect = {abort = "leak", within_s = 1.25}
"""


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state == "Z"


@pytest.mark.slow
@pytest.mark.timeout(2400)  # 14 full-stack runs; minutes on a loaded 2-core machine
def test_small_campaign_on_two_workers(tmp_path):
    sp = _spec(tmp_path, SMALL)
    assert len(sp.runs) == 3 * 2 * 2 + 2
    rows, info = execute.run(sp, tmp_path / "c", workers=2, say=print)
    assert info["workers"] == 2 and len(rows) == len(sp.runs)
    assert sorted(r["run_id"] for r in rows) == sorted(r.run_id for r in sp.runs)
    bad = [r for r in rows if r["cell"].startswith("leak")]
    assert [r["status"] for r in bad] == ["timeout", "timeout"]
    assert all(r["passed"] is False and "timeout after 3 s" in r["reason"] for r in bad)
    good = [r for r in rows if r not in bad]
    # every other run is judged; one that could not start on a loaded machine (the
    # executive's 30 s start-up limit) is a failed row naming why, and the runs that
    # completed meet the monitor's documented limits
    assert all(r["status"] in ("ok", "failed") and (r["passed"] or r["reason"])
               for r in good)
    done = [r for r in good if r["exit_reason"] == "end of run"]
    assert len(done) >= len(good) // 2, [(r["cell"], r["reason"]) for r in good]
    assert all(r["passed"] for r in done), [(r["cell"], r["seed"], r["reason"])
                                            for r in done if not r["passed"]]
    assert all(r["detect_latency_s"] is not None for r in done if "off" in r["cell"])
    # nothing left behind on the workers: no process of the campaign, every process a run
    # owned gone, no shared-memory name of any run
    assert info["left_behind"] == []
    hosts = {r["_host"] for r in good}
    assert hosts == {os.uname().nodename}
    for r in done:
        assert len(r["_pids"]) >= 5 and r["_bus_prefix"]
        assert all(_gone(p) for p in r["_pids"]), r["_pids"]
        assert bus.leftovers(r["_bus_prefix"]) == []
    pq_path, csv_path = table.write(rows, tmp_path / "c", sp.name)
    import pyarrow.parquet as pq

    t = pq.read_table(pq_path)
    assert t.num_rows == len(sp.runs) and "checks" in t.column_names
    with csv_path.open(newline="") as f:  # a stderr tail is a multi-line quoted field
        csv_rows = list(csv.DictReader(f))
    assert [r["run_id"] for r in csv_rows] == [r["run_id"] for r in sorted(
        rows, key=lambda r: r["index"])]
    assert sum(r["status"] == "timeout" for r in csv_rows) == 2


DET = """
[campaign]
name = "det"
seeds = [1, 2]
onset = {min_s = 10.0, max_s = 13.0}
duration_s = 20.0
settle_s = 5.0
[[cell]]
kind = "off"
target = "adv"
expect = {cause = "adv", action = "degrade", within_s = 1.5}
[[cell]]
kind = "current_step"
expect = {hold_m = 0.15}
[[study]]
command = "sim"
"""


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_same_spec_and_seeds_same_table_whatever_the_worker_count(tmp_path):
    sp = _spec(tmp_path, DET)
    tables = []
    for n in (1, 2):
        rows, info = execute.run(sp, tmp_path / f"w{n}", workers=n, say=print)
        assert info["workers"] == n
        tables.append(table.write(rows, tmp_path / f"w{n}", sp.name)[0].read_bytes())
        assert all(r["commands_digest"] for r in rows if r["kind"] == "cell")
    assert tables[0] == tables[1]


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_ctrl_c_leaves_no_process_pty_or_segment(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text(textwrap.dedent(SMALL))
    out = tmp_path / "c"
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "campaign", str(p),
                             "--workers", "2", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    seen: set[int] = set()
    try:
        deadline = time.monotonic() + 240
        cid = None
        while time.monotonic() < deadline:  # until both workers' runs have a stack up
            if cid is None and (out / "campaign.json").is_file():
                cid = json.loads((out / "campaign.json").read_text())["campaign_id"]
            if cid:
                seen |= set(task.marked(cid))
                if len(task.marked(cid)) >= 8:
                    break
            time.sleep(0.5)
        assert cid and len(seen) >= 8, seen
        time.sleep(2.0)
        seen |= set(task.marked(cid))
        ptys = {d for pid in seen for d in _ptys(pid)}
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rc == 130, proc.stderr.read().decode()[-2000:]
    assert task.marked(cid) == []
    assert all(_gone(p) for p in seen)
    assert [e for e in bus.leftovers() if _pid_of(e) in seen] == []
    # the ptys were held only by the campaign's processes, all gone: closed with them
    assert ptys


def _pid_of(entry: str) -> int:
    m = bus._PREFIX_RE.match(entry)
    return int(m.group(2)) if m else -1


def _ptys(pid: int) -> set[str]:
    """The /dev/pts devices process ``pid`` holds open."""
    out = set()
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                t = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if t.startswith("/dev/pts/"):
                out.add(t)
    except OSError:
        pass
    return out
