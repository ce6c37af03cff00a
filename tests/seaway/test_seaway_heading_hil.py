"""Online use through the full HIL stack (lockstep): plant process, instrument emulators on
ptys, the two-computer executive. The seaway task estimates the sea from the decoded ADV /
compass / DVL words and the heading autopilot turns the vehicle from 330 deg into the waves
(from 000 deg true) once the 300 s window is full: the built-in scenario ``seaway-heading``
(hil/scenarios/seaway-heading.toml)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from firmware_sim.logger import read_log
from hil.cli import main

SCENARIO = "seaway-heading"


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_vehicle_turns_itself_into_the_waves(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hil.cli", "run", SCENARIO, "--lockstep",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=850)
    assert out.returncode == 0, out.stderr[-2000:]
    log = read_log(tmp_path / "run.mcap")
    t = np.array([r["heading_cmd_deg"]["time"] for r in log.ticks])
    cmd = np.array([r["heading_cmd_deg"]["value"] for r in log.ticks], dtype=float)
    hd = np.array([r["heading_deg_corrected"]["value"] for r in log.ticks], dtype=float)

    def off(a, b):
        return np.abs((a - b + 180.0) % 360.0 - 180.0)

    before = (t > 60) & (t < 299)
    assert np.all(cmd[before] == 330.0) and np.all(off(hd[before], 330.0) < 3.0)
    after = t > 360
    assert np.all(off(cmd[after], 0.0) <= 10.0)  # the estimate: waves from 000 deg true
    assert np.all(off(hd[after], cmd[after]) <= 3.0)  # and the vehicle holds it
    # the offline command on the same log: its own reading of the body-frame ADV words
    js = tmp_path / "seaway.json"
    assert main(["seaway", str(tmp_path / "run.mcap"), "--resolution", "0.02",
                 "--json", str(js)]) == 0
    w = json.loads(js.read_text())["waves"]
    assert off(w["bulk_mean_from_deg"], 0.0) <= 10.0
    assert w["water_depth_m"] == pytest.approx(20.0, abs=0.5)  # depth cell + DVL altitude
