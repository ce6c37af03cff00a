"""The sonar through the full HIL stack (lockstep): reflectors placed in the plant's world
(tests/sonar/sonar-targets.toml), the ST725-like emulator on its own pty in the device
bridge, the firmware's sonar task decoding the line and publishing centroids north/east,
the logger, and ``phoenix-hil sonar`` on the run's log."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.logger import read_log
from hil.cli import main
from hil.scenario import load

SCENARIO = Path(__file__).with_name("sonar-targets.toml")


def _range_bearing(pose, n, e):
    dn, de = n - pose[0], e - pose[1]
    return math.hypot(dn, de), math.degrees(math.atan2(de, dn)) % 360.0


def _off(a, b):
    return abs((a - b + 180.0) % 360.0 - 180.0)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_targets_in_the_world_are_found_within_one_bin_and_one_step(tmp_path):
    s = load(str(SCENARIO))
    placed = [(t.north_m, t.east_m) for t in s.world.targets]
    so = s.devices.sonar
    bin_m = so.range_m / 128
    out = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(SCENARIO), "--lockstep",
                          "--quiet", "--out", str(tmp_path), "--json", str(tmp_path / "s.json")],
                         capture_output=True, text=True, timeout=280)
    assert out.returncode == 0, out.stderr[-2000:]
    line = json.loads((tmp_path / "s.json").read_text())["serial"]["sonar"]
    assert line["frames_bad"] == 0 and line["frames_ok"] == 501  # (16 - 0.125) s / 31.7 ms
    log = read_log(tmp_path / "run.mcap")
    turns, last = [], 0
    for row in log.ticks:  # the ticks at which a turn completed
        if row["sonar_sweeps"]["valid"] and row["sonar_sweeps"]["value"] > last:
            last = row["sonar_sweeps"]["value"]
            turns.append(row)
    # 16 s at 31.7 ms a ping, 200 pings a turn: two complete turns from the bow
    assert len(turns) == 2 and turns[-1]["sonar_sweeps_partial"]["value"] == 0
    for row in turns:
        pose = np.asarray(row["sonar_pose"]["value"], float)
        # the firmware's pose (dead-reckoned station axis + compass) is the station's
        assert math.hypot(pose[0] - s.vehicle.north_m, pose[1] - s.vehicle.east_m) < 0.2
        assert _off(pose[2], s.vehicle.heading_deg) < 1.0
        assert row["sonar_n_targets"]["value"] == len(placed)
        assert row["sonar_rejected_small"]["value"] > 50  # the specks, every one rejected
        found = np.asarray(row["sonar_targets_ne"]["value"], float)[:len(placed)]
        for n, e in placed:
            fn, fe = min(found, key=lambda x: math.hypot(x[0] - n, x[1] - e))
            r_true, b_true = _range_bearing(pose, n, e)
            r_found, b_found = _range_bearing(pose, fn, fe)
            assert abs(r_found - r_true) <= bin_m
            assert _off(b_found, b_true) <= so.step_deg
    # the offline command on the same log: the sonar line's bytes as the firmware read them
    js = tmp_path / "sonar.json"
    assert main(["sonar", str(tmp_path / "run.mcap"), "--json", str(js)]) == 0
    got = json.loads(js.read_text())
    assert got["frames_bad"] == 0 and got["bins"] == 128 and len(got["targets"]) == len(placed)
    assert len(got["firmware_targets_ne"]) == len(placed)
    for n, e in placed:
        t = min(got["targets"], key=lambda x: math.hypot(x["north_m"] - n, x["east_m"] - e))
        assert math.hypot(t["north_m"] - n, t["east_m"] - e) <= bin_m + 0.05
