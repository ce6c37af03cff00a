"""sim / compare / sweep / freqresp: bad input exits 2 naming the option, before anything runs."""

import pytest

import hil.cli
import hil.study
from hil.cli import main


@pytest.fixture
def no_run(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("a simulation ran despite bad input")

    monkeypatch.setattr(hil.study, "simulate", boom)
    monkeypatch.setattr(hil.study, "drr_sweep", boom)


@pytest.mark.parametrize("argv, option", [
    (["sim", "--controller", "pid"], "--controller"),
    (["sim", "no-such-scenario"], "--scenario"),
    (["sim", "--scenario", "no-such-scenario"], "--scenario"),
    (["sim", "--duration", "-5"], "--duration"),
    (["sim", "--duration", "0"], "--duration"),
    (["sim", "--eta", "0"], "--eta"),
    (["sim", "--r-adv", "-1"], "--r-adv"),
    (["sim", "--seed", "-1"], "--seed"),
    (["sim", "--set", "sea.bogus=1"], "--set"),
    (["sim", "--set", "controller.smc.eta_acts_on=sigma"], "--set"),
    (["sim", "--plot", "out.jpg"], "--plot"),
    (["sweep", "--gains", "10,0,50"], "--gains"),
    (["sweep", "--gains", "10,-25"], "--gains"),
    (["sweep", "--gains", "ten"], "--gains"),
    (["sweep", "--seeds", "0"], "--seeds"),
    (["sweep", "--duration", "-1"], "--duration"),
    (["compare", "no-such-scenario"], "--scenario"),
    (["freqresp", "--gains", "0"], "--gains"),
    (["freqresp", "--r-adv-list", "10,-1"], "--r-adv-list"),
    (["freqresp", "--seeds", "0"], "--seeds"),
    (["compare", "--controllers", "lqr,pid"], "--controllers"),
])
def test_bad_input_exit_2(argv, option, capsys, no_run):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert option in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["sim", "auvfest"],
                                  ["sim", "station-keep", "--set", "vehicle.model=6dof"],
                                  ["compare", "station-keep", "auvfest"],
                                  ["sweep", "auvfest", "--controller", "smc"],
                                  ["freqresp", "auvfest"]])
def test_the_in_process_study_refuses_the_6dof_vehicle(argv, capsys, no_run):
    """sim, compare, sweep and freqresp fly the surge model in process: a 6-DOF scenario is
    refused naming the command and pointing at the full stack, never silently flown as
    surge."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "vehicle.model" in err and "'6dof'" in err and "phoenix-hil run" in err
    assert f"`{argv[0]}`" in err


def test_sweep_writes_csv_png_json(tmp_path, capsys):
    import csv
    import json

    out = {k: tmp_path / f"s.{k}" for k in ("csv", "png", "json")}
    assert main(["sweep", "chapter5-pm-10m", "--controller", "smc", "--gains", "10,100",
                 "--seeds", "2", "--duration", "60", "--settle", "10", "-q",
                 "--shafts", "both", "--csv", str(out["csv"]), "--png", str(out["png"]),
                 "--json", str(out["json"])]) == 0
    rows = list(csv.DictReader(out["csv"].open()))
    assert [r["label"] for r in rows] == ["free drift", "eta=10", "eta=100"]
    assert out["png"].read_bytes()[:4] == b"\x89PNG"
    points = json.loads(out["json"].read_text())["points"]
    assert len(points) == 3
    for row, point in zip(rows, points, strict=True):  # the CSV carries the JSON's numbers
        assert float(row["drr"]) == pytest.approx(point["drr"], rel=1e-12)
        assert float(row["input"]) == pytest.approx(point["input"], rel=1e-12)
    assert points[0]["input"] == 0.0 < points[1]["input"] < points[2]["input"]  # Table 8.1
    assert "free drift" in capsys.readouterr().out


def test_compare_table(tmp_path, capsys):
    import json

    f = tmp_path / "c.json"
    assert main(["compare", "chapter5-pm-10m", "--controllers", "lqr,smc,none",
                 "--duration", "60", "--settle", "10", "--json", str(f)]) == 0
    text = capsys.readouterr().out
    for label in ("I lqr", "III smc", "none", "sigma_x cm", "DRR", "% sat"):
        assert label in text
    rows = json.loads(f.read_text())["rows"]
    assert [r["controller"] for r in rows] == ["lqr", "smc", "none"]
    # each row is the run `sim` makes of the same scenario and controller
    g = tmp_path / "smc.json"
    assert main(["sim", "chapter5-pm-10m", "--controller", "smc", "--duration", "60",
                 "--settle", "10", "--json", str(g)]) == 0
    single = json.loads(g.read_text())
    for key in ("position_std_m", "drr", "rpm_std_norm", "rpm_max_abs"):
        assert rows[1][key] == pytest.approx(single[key], rel=1e-12), key


def test_freqresp_adv_to_propeller_attenuated_by_r_adv_100(tmp_path):
    """Chapter VI.P (Figs 6.11-12): R_ADV = 100 passes less ADV noise to the propellers
    than R_ADV = 10, in the simulated paired-run estimate and in the linearised loop."""
    import json

    import numpy as np

    f = tmp_path / "f.json"
    assert main(["freqresp", "--seeds", "1", "--duration", "120", "--settle", "10",
                 "--gains", "100", "--json", str(f), "--png", str(tmp_path / "f.png")]) == 0
    d = json.loads(f.read_text())
    r10, r100 = d["adv_to_propeller"]
    assert (r10["label"], r100["label"]) == ("R_ADV=10", "R_ADV=100")
    freq = np.array(r10["f_hz"])[1:-1]
    above = freq > 0.1
    sim10, sim100 = (np.array(r["mag"], float)[1:-1][above] for r in (r10, r100))
    lin10, lin100 = (np.array(r["linear_mag"], float)[1:-1][above] for r in (r10, r100))
    assert np.all(lin100 < lin10)
    assert np.mean(sim100 < sim10) > 0.9  # one 120 s seed: a few bins may cross
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"


def test_set_eta_acts_on_reaches_the_firmware_law_and_changes_the_loop(tmp_path):
    """``--set controller.smc.eta_acts_on=sigma_dot`` selects the literal reading of eta in
    the SMC the study runs; at 8 Hz that law sits near the 800 rpm rail (sigma_n/n_max ~ 1,
    firmware_sim.control.smc docstring) where the firmware reading (n|n|) stays well below."""
    import json

    from hil.commands.sim import scenario_from_args
    from hil.study.controllers import smc_params

    base = ["sim", "chapter5-pm-10m", "--controller", "smc", "--duration", "90", "--settle",
            "30", "--seed", "3"]
    args = hil.cli.build_parser().parse_args(base + ["--set",
                                                     "controller.smc.eta_acts_on=sigma_dot"])
    assert smc_params(scenario_from_args(args)).eta_acts_on == "sigma_dot"
    assert smc_params(scenario_from_args(hil.cli.build_parser().parse_args(base))
                      ).eta_acts_on == "n_abs_n"
    out = {}
    for reading in ("n_abs_n", "sigma_dot"):
        path = tmp_path / f"{reading}.json"
        assert main(base + ["--set", f"controller.smc.eta_acts_on={reading}",
                            "--json", str(path)]) == 0
        out[reading] = json.loads(path.read_text())
    assert out["sigma_dot"]["rpm_std_norm"] > 0.7
    assert out["n_abs_n"]["rpm_std_norm"] < 0.35
    assert out["sigma_dot"]["rpm_max_abs"] == pytest.approx(800.0)
    assert out["sigma_dot"]["rpm_demand_max_abs"] > 800.0  # the law asks beyond the rail
    assert out["n_abs_n"]["rpm_demand_max_abs"] <= 800.0
