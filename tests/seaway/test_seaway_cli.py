"""``phoenix-hil seaway`` end to end: a scenario's sea, a run's MCAP log (body-frame ADV +
compass, as the logger writes them), a CSV, the buoy record; usage errors exit 2."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from firmware_sim.bus import Sample
from firmware_sim.logger import McapLogger
from firmware_sim.schema import Field, Schema
from firmware_sim.seaway.directional import estimate
from firmware_sim.task import Tick
from hil.cli import main

sys.path.insert(0, str(Path(__file__).parent))
import _seas  # noqa: E402


def _run(argv, capsys):
    code = main(argv)
    return code, capsys.readouterr()


def _usage_error(argv, capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err


def test_scenario_sea_at_the_vehicle(tmp_path, capsys):
    out = tmp_path / "s.json"
    png = tmp_path / "s.png"
    code, cap = _run(["seaway", "--scenario", "station-keep", "--set", "sea.n_dir=24",
                      "--set", "sea.spreading_s=10", "--set", "sea.direction_from_deg=300",
                      "--duration", "1200", "--json", str(out), "--png", str(png)], capsys)
    assert code == 0
    assert "nautical FROM, deg true" in cap.out
    w = json.loads(out.read_text())["waves"]
    assert w["direction_convention"].startswith("nautical")
    assert abs(_seas.angle_diff(w["bulk_mean_from_deg"], 300.0)) <= 8.0
    assert w["heading_command"]["heading_cmd_deg_true"] == pytest.approx(
        w["bulk_mean_from_deg"] % 360.0)
    assert w["heading_command"]["turn_deg_starboard_positive"] == pytest.approx(
        _seas.angle_diff(w["bulk_mean_from_deg"], 0.0))  # from heading 0: the short way
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


FIELDS = (
    Field("adv_vel_body", "f8", (3,), "m/s", "adv", "water relative to the probe, body"),
    Field("dvl_vel_body", "f8", (3,), "m/s", "dvl", "vehicle over ground, body"),
    Field("dvl_altitude_m", "f8", (), "m", "dvl", "altitude"),
    Field("compass_heading_deg", "f8", (), "deg", "compass", "heading"),
    Field("compass_pitch_deg", "f8", (), "deg", "compass", "pitch"),
    Field("compass_roll_deg", "f8", (), "deg", "compass", "roll"),
    Field("depth_m", "f8", (), "m", "aux", "depth"),
)


def _write_log(path: Path, ned: np.ndarray, dt: float, heading: float, depth: float,
               altitude: float) -> None:
    """A logger file (firmware_sim.logger.McapLogger, fed directly) of a hovering vehicle:
    the ADV reads the NED water velocity ``ned`` in body axes at ``heading``."""
    log = McapLogger(str(path), compression="none")
    log.bus = SimpleNamespace(schema=Schema(FIELDS, ()))
    log.name = "logger"
    log.setup()
    h = np.radians(heading)
    rot = np.array([[np.cos(h), np.sin(h), 0], [-np.sin(h), np.cos(h), 0], [0, 0, 1]])
    body = ned @ rot.T  # NED -> body (fwd, stbd, down)
    for k, v in enumerate(body):
        t = k * dt
        vals = {"adv_vel_body": v, "dvl_vel_body": np.zeros(3), "dvl_altitude_m": altitude,
                "compass_heading_deg": heading, "compass_pitch_deg": 0.0,
                "compass_roll_deg": 0.0, "depth_m": depth}
        log.iterate(Tick(k, t, dt, 0), {n: Sample(x, k + 1, k, t, True)
                                        for n, x in vals.items()})
    log.teardown()


def test_mcap_log_body_frame_to_ned(tmp_path, capsys):
    sw = _seas.sea(250.0, 10.0, 7.0, 1.0, seed=3, n_freq=600)
    d0, _ = _seas.truth(sw)
    fs, depth, wd = 2.0, 8.0, _seas.WATER_DEPTH
    up, e, n, _ = _seas.sample(sw, fs, 1800.0, depth)
    path = tmp_path / "run.mcap"
    _write_log(path, np.stack([n, e, -up], axis=1), 1.0 / fs, 70.0, depth, wd - depth)
    out = tmp_path / "log.json"
    code, cap = _run(["seaway", str(path), "--json", str(out)], capsys)
    assert code == 0, cap.err
    w = json.loads(out.read_text())["waves"]
    direct = estimate(up, e, n, fs, depth=depth, water_depth=wd)
    assert w["water_depth_m"] == pytest.approx(wd) and w["sensor_depth_m"] == pytest.approx(depth)
    assert w["bulk_mean_from_deg"] == pytest.approx(direct.bulk_from_deg, abs=0.5)
    assert abs(_seas.angle_diff(w["bulk_mean_from_deg"], d0)) <= 8.0
    assert w["heading_command"]["from_heading_deg_true"] == pytest.approx(70.0)


def test_csv_ned_velocity_and_buoy_record(tmp_path, capsys):
    sw = _seas.sea(140.0, 10.0, 8.0, 1.0, seed=4, n_freq=600)
    up, e, n, _ = _seas.sample(sw, 1.0, 2400.0, 5.0)
    path = tmp_path / "v.csv"
    with open(path, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["t", "u_north", "u_east", "u_down"])
        for i in range(up.size):
            wr.writerow([i * 1.0, n[i], e[i], -up[i]])
    out = tmp_path / "v.json"
    code, cap = _run(["seaway", str(path), "--depth", "5", "--water-depth", "30",
                      "--json", str(out)], capsys)
    assert code == 0, cap.err
    w = json.loads(out.read_text())["waves"]
    assert w["bulk_mean_from_deg"] == pytest.approx(
        estimate(up, e, n, 1.0, depth=5.0, water_depth=30.0).bulk_from_deg, abs=1e-6)
    from hil.data import BUOY_RECORD, data_file

    code, cap = _run(["seaway", str(data_file(BUOY_RECORD)), "--json", str(out)], capsys)
    assert code == 0, cap.err
    w = json.loads(out.read_text())["waves"]
    assert w["kind"] == "displacement" and w["hs_m"] == pytest.approx(3.0, abs=0.2)


def test_bad_input_exits_2(tmp_path, capsys):
    err = _usage_error(["seaway", "--scenario", "station-keep", "--duration", "300"], capsys)
    assert "--resolution" in err and "degrees of freedom" in err  # 300 s for 100 s segments
    bad = tmp_path / "bad.csv"
    bad.write_text("t,u_north,u_east\n0,0,0\n1,0,0\n")
    err = _usage_error(["seaway", str(bad), "--depth", "5", "--water-depth", "20"], capsys)
    assert "missing channels" in err and "u_down" in err
    err = _usage_error(["seaway", str(tmp_path / "nope.mcap")], capsys)
    assert "no such file" in err
    log = tmp_path / "nochan.mcap"
    _write_empty_log(log)
    err = _usage_error(["seaway", str(log)], capsys)
    assert "missing channel(s) adv_vel_body" in err
    assert "give LOG, --scenario" in _usage_error(["seaway"], capsys)
    assert "not both" in _usage_error(["seaway", str(bad), "--scenario", "station-keep"], capsys)


def _write_empty_log(path: Path) -> None:
    log = McapLogger(str(path), compression="none")
    f = Field("depth_m", "f8", (), "m", "aux", "depth")
    log.bus = SimpleNamespace(schema=Schema((f,), ()))
    log.name = "logger"
    log.setup()
    log.iterate(Tick(0, 0.0, 0.125, 0), {"depth_m": Sample(5.0, 1, 0, 0.0, True)})
    log.teardown()
