"""Set and drift from a triangular time-based run (ch. VIII, Fig. 8.14) on synthetic data:
the legs of AUVFEST run 1108_02 (071 deg for 240 s, -019 for 240 s, -155 for 330 s) at
1.5 m/s through the water in a known current, with an autopilot that holds each leg a few
degrees off its command, DVL noise and a noisy final fix."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from firmware_sim.seaway.current import (
    Leg,
    leg_averages,
    legs_from_samples,
    set_and_drift,
)
from hil.cli import main

CURRENT_NE = np.array([0.15 * np.cos(np.radians(120.0)), 0.15 * np.sin(np.radians(120.0))])
LEGS = ((71.0, 240.0, 2.5), (341.0, 240.0, -1.5), (205.0, 330.0, 3.0))  # cmd, s, held error
FS, SPEED = 2.0, 1.5


def triangular_run(seed: int = 0):
    rng = np.random.default_rng(seed)
    rows = []
    pos = np.zeros(2)
    for i, (cmd, dur, bias) in enumerate(LEGS):
        for _ in range(int(dur * FS)):
            heading = cmd + bias + rng.normal(0.0, 1.0)  # true heading the vehicle steers
            h = np.radians(heading)
            water = SPEED * np.array([np.cos(h), np.sin(h)])
            ground = water + CURRENT_NE
            pos = pos + ground / FS
            dvl = ground + rng.normal(0.0, 0.003, 2)
            rows.append((len(rows) / FS, i, cmd, heading % 360.0, SPEED, *dvl))
    fix_end = pos + rng.normal(0.0, 2.0, 2)  # GPS / LBL fix at the end of the run
    return np.array(rows), fix_end


def test_set_and_drift_from_closing_error_agrees_with_leg_averages():
    data, fix_end = triangular_run()
    t, leg, cmd, hdg, spd, gn, ge = data.T
    legs = legs_from_samples(t, leg, cmd, hdg, spd)
    for lg, (cmd_deg, dur, bias) in zip(legs, LEGS, strict=True):
        assert lg.heading_cmd_deg == pytest.approx(cmd_deg - 360.0 * (cmd_deg > 180))
        assert lg.duration_s == pytest.approx(dur)
        assert lg.heading_error_deg == pytest.approx(bias, abs=0.3)
    cur = set_and_drift(legs, (0.0, 0.0), fix_end)
    truth_set = 120.0
    assert cur.drift_mps == pytest.approx(0.15, abs=0.01)
    assert abs((cur.set_deg - truth_set + 180) % 360 - 180) <= 5.0
    per = leg_averages(leg, np.stack([gn, ge], axis=1), hdg, spd)
    for c in per:  # short-term per-leg averages agree with the navigational drift
        assert np.hypot(*(c.velocity_ne - cur.velocity_ne)) <= 0.01
    # the heading errors matter: dead reckoning on the COMMANDED headings is far off
    naive = set_and_drift([Leg(lg.heading_cmd_deg, lg.duration_s, lg.speed_mps)
                           for lg in legs], (0.0, 0.0), fix_end)
    err = np.hypot(*(cur.velocity_ne - CURRENT_NE))
    assert np.hypot(*(naive.velocity_ne - CURRENT_NE)) > 3 * err


def test_cli_current_run(tmp_path, capsys):
    data, fix_end = triangular_run(seed=1)
    path = tmp_path / "tri.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "leg", "heading_cmd_deg", "heading_deg", "speed_mps",
                    "ground_north", "ground_east"])
        w.writerows(data.tolist())
    out = tmp_path / "c.json"
    assert main(["seaway", "--current-run", str(path),
                 f"--fix-end={fix_end[0]},{fix_end[1]}", "--json", str(out)]) == 0
    assert "set" in capsys.readouterr().out
    c = json.loads(out.read_text())["current"]
    assert c["closing_error"]["drift_mps"] == pytest.approx(0.15, abs=0.01)
    assert len(c["leg_averages"]) == 3
    with pytest.raises(SystemExit) as exc:
        main(["seaway", "--current-run", str(path)])
    assert exc.value.code == 2
    assert "--fix-end" in capsys.readouterr().err
