"""Issue 14: the open-loop identification input (chapter IV.D.1) and its open-loop task."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_sim.task import Tick
from firmware_sim.tasks.open_loop import OpenLoopTask
from hil import excite, scenario


def _design(**ovr):
    s = scenario.load("excite", ovr)
    return s, excite.design_from_spec(s.controller.excite, s.run.control_rate_hz)


def test_default_input_spectrum_has_the_dissertations_bands():
    s, d = _design()
    dt = 1.0 / s.run.control_rate_hz
    n = d.schedule(dt, int(round(s.run.duration_s / dt)))
    f = excite.band_fractions(n, dt)
    assert excite.DOMINANT[0] <= f["n_peak_hz"] <= excite.DOMINANT[1]
    assert f["n_band_fraction"] > 0.85  # 0.02-0.35 Hz
    assert f["n_dominant_fraction"] > 0.4  # 0.05-0.08 Hz: the weighting band
    assert f["n_abs_n_peak_hz"] == pytest.approx(f["n_peak_hz"])  # "makes no difference"


def test_schedule_is_square_waves_of_the_given_periods_and_levels():
    d = excite.InputDesign(10.0, (4.0, 2.0), (2, 1), (1.0, 0.5))
    n = d.schedule(0.125)
    assert n.size == int((4 * 2 + 2) / 0.125)
    assert np.all(n[:16] == 10.0) and np.all(n[16:32] == -10.0)  # cycle 1: level 1.0
    assert np.all(n[32:48] == 5.0) and np.all(n[48:64] == -5.0)  # cycle 2: level 0.5
    assert np.all(n[64:72] == 10.0) and np.all(n[72:80] == -10.0)  # 2 s period
    assert np.array_equal(d.schedule(0.125, 100)[80:], n[:20])  # repeats


@pytest.mark.parametrize("key,value,field", [
    ("controller.excite.levels", [1.5], "controller.excite.levels"),
    ("controller.excite.cycles", [1.5, 2, 1, 1, 1, 1], "controller.excite.cycles[0]"),
    ("controller.excite.periods_s", [0.1, 16, 12.5, 40, 8, 4], "controller.excite.periods_s[0]"),
    ("controller.excite.periods_s", [20.0], "controller.excite.periods_s"),
])
def test_bad_design_is_refused_naming_the_field(key, value, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        scenario.load("excite", {key: value})


def test_open_loop_task_plays_the_schedule_then_holds_and_stops_at_zero():
    task = OpenLoopTask([1.0, -2.0, 3.0])
    out = [task.iterate(Tick(k, k * 0.125, 0.125, 0), {})["n_cmd"] for k in range(5)]
    assert out == [1.0, -2.0, 3.0, 3.0, 3.0]
    assert task.on_stop() == {"n_cmd": 0.0}
    with pytest.raises(ValueError, match="index 1"):
        OpenLoopTask([0.0, math.nan])


def test_runner_wires_the_open_loop_task_in_the_controller_slot():
    from firmware_sim.phoenix import phoenix_config
    from firmware_sim.tasks.serial_sensor import LINK_NAMES
    from hil.firmware_params import OPEN_LOOP_TASK, dcc_params

    s = scenario.load("excite", {"run.duration_s": 10.0})
    params = dcc_params(s)
    assert len(params["schedule_rps"]) == 80 and params["schedule_rps"][0] == 10.0
    cfg = phoenix_config(mode="lockstep", ports=dict.fromkeys(LINK_NAMES, ""), dcc=params,
                         motor={}, dcc_task=OPEN_LOOP_TASK)
    spec = next(t for c in cfg.computers for t in c.tasks if t.name == "dcc")
    assert spec.cls == OPEN_LOOP_TASK
    from firmware_sim.computers import plan

    plan(cfg)  # the wiring is accepted (est_* fields stay unwritten, n_cmd has its writer)


def _exit_code(argv: list[str]) -> int:
    from hil.cli import main

    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def test_excite_command_writes_spectrum_and_flight(tmp_path, capsys):
    import csv
    import json

    out = tmp_path / "x"
    assert _exit_code(["excite", "--duration", "40", "--set", "vehicle.propulsion=ideal",
                       "--out", str(out), "--json", str(tmp_path / "s.json")]) == 0
    text = capsys.readouterr().out
    assert "power of n in 0.02-0.35 Hz" in text and "identify with" in text
    assert (out / "input_spectrum.png").stat().st_size > 10_000
    rows = list(csv.DictReader(open(out / "flight.csv")))
    assert len(rows) == 320 and tuple(rows[0]) == excite.CSV_COLUMNS
    adv = [r for r in rows if r["adv_u_r"]]
    assert len(adv) == 240  # 6 Hz of 8 Hz ticks
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["mode"] == "in-process" and summary["spectrum"]["n_peak_hz"] > 0


def test_excite_refuses_a_closed_loop_scenario(capsys):
    assert _exit_code(["excite", "station-keep"]) == 2
    assert "open-loop" in capsys.readouterr().err
