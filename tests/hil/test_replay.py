"""`phoenix-hil replay`: the raw serial bytes of a run's log, fed back through the same
firmware in lockstep, reproduce the recorded commands exactly; a changed filter does not."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hil.commands.replay import replay_log

sys.path.insert(0, str(Path(__file__).parent))
from _hil_stack import lockstep_pair  # noqa: E402

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def logged():
    """The log of a 30 s lockstep run (shared with test_run_lockstep)."""
    outs, sums = lockstep_pair()
    assert sums[0]["exit_code"] == 0, sums[0]["exit_reason"]
    return outs[0] / "run.mcap", sums[0]


def test_replay_reproduces_the_recorded_commands(logged, tmp_path):
    log, s = logged
    p = subprocess.run([sys.executable, "-m", "hil.cli", "replay", str(log), "--json",
                        str(tmp_path / "r.json")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["match"] and rep["mismatches"] == 0
    assert rep["ticks"] == s["ticks"] == 240
    assert "reproduced exactly" in p.stdout
    assert rep["leftover_names"] == []


def test_replay_detects_a_different_firmware(logged):
    """Same bytes through an EKF with R_ADV = 10 instead of 100: the commands differ (the
    comparison is not vacuous)."""
    rep = replay_log(logged[0], dcc_overrides={"r_adv": 10.0})
    assert not rep["match"]
    assert rep["mismatches"] > 0
    assert {m["field"] for m in rep["first"]} & {"n_cmd", "prop_voltage", "est_u_r"}


def test_replay_refuses_a_file_that_is_not_a_run_log(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file")
    p = subprocess.run([sys.executable, "-m", "hil.cli", "replay", str(bad)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "LOG" in p.stderr
