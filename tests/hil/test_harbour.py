"""The harbour sea fitted to the 1999 trial (hil.harbour, fit-harbour), its held-out Table 8.1
rows (hil.validation.trial) and the harbor sweep."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from hil import harbour
from hil.cli import main
from hil.scenario import load
from hil.table81 import RUN_3, TABLE_8_1


def _short(name: str = harbour.SCENARIO, seconds: float = 90.0):
    return load(name, {"run.duration_s": seconds, "run.settle_s": 20.0})


def test_targets_come_from_the_published_run_3_only():
    assert harbour.PUBLISHED == {"drr": 0.5508, "position_std_m": 0.096,
                                 "ground_velocity_std_mps": 0.015, "rpm_std_norm": 0.108}
    assert harbour.TARGETS["fluid_velocity_std_mps"] == pytest.approx(0.015 / 0.5508)
    assert harbour.TARGETS["position_over_ground_velocity_s"] == pytest.approx(6.4)
    assert len(harbour.FAMILY) <= 3
    assert RUN_3.date == "4/22/99" and RUN_3.run == 3


def test_shipped_scenario_is_the_family_within_its_bounds():
    s = load(harbour.SCENARIO)
    assert (s.sea.kind, s.sea.spectrum) == ("spectrum", "jonswap")
    params = harbour.shipped_params()
    for p in harbour.FAMILY:
        assert p.lo < params[p.name] < p.hi
    assert s.controller.name == "dcc" and s.vehicle.propulsion == "motor"


def test_failed_shaft_hooks_stop_the_starboard_shaft_and_batch_seas_independently():
    base = _short()
    seas = [harbour.sea_of(base, (0.1, 40.0)), harbour.sea_of(base, (0.05, 60.0))]
    both = harbour.simulate(base, seas, [1, 2])
    after = both.t >= 52.0
    assert np.max(np.abs(both.shafts[:, after, 1])) < 1e-3
    assert np.min(np.max(np.abs(both.shafts[:, after, 0]), axis=1)) > 0.5  # port turns
    alone = harbour.simulate(base, seas[1:], [2])  # run 3 of the batch = sea 1, seed 2
    np.testing.assert_allclose(alone.u_f[0], both.u_f[3], rtol=0, atol=1e-12)  # its sea
    # the batched EKF's matrix products round differently in another batch size (~1e-16)
    np.testing.assert_allclose(alone.x[0], both.x[3], rtol=0, atol=1e-6)
    again = harbour.simulate(base, seas[1:], [2])  # same seed, same numbers
    np.testing.assert_array_equal(alone.x, again.x)
    healthy = harbour.simulate(base, seas[1:], [2], failed_shaft=False)
    assert np.max(np.abs(healthy.shafts[0, after, 1])) > 0.5


def test_write_scenario_rewrites_only_the_fitted_values(tmp_path):
    path = tmp_path / "harbor.toml"
    shutil.copy(harbour.SCENARIO_FILE, path)
    before = load(str(path))
    harbour.write_scenario({"hs": 0.1234, "tp": 43.21}, path)
    after = load(str(path))
    assert harbour.shipped_params(path) == {"hs": 0.1234, "tp": 43.21}
    assert after.sea.water_depth_m == before.sea.water_depth_m
    assert after.description == before.description


@pytest.mark.slow
def test_fit_rerun_reproduces_the_shipped_scenario(tmp_path):
    """fit-harbour reruns the fit from its start values (8 seeds x 10 min, ~2-5 min) and
    lands on harbor.toml's parameters within hil.harbour.TOLERANCE, with residuals < 1 %."""
    f = tmp_path / "fit.json"
    assert main(["fit-harbour", "-q", "--json", str(f)]) == 0
    out = json.loads(f.read_text())
    assert out["reproduces_shipped"], (out["params"], out["shipped"])
    for k, v in out["residuals"].items():
        assert abs(v) < 0.01, (k, v)
    assert out["inputs_published"]["drr"] == 0.5508


def test_trial_rows_are_computed_from_the_predictions(monkeypatch):
    """The rows carry what hil.harbour.predict returns (here a stand-in whose numbers depend
    on the flown condition), with the stated bands, DRR only for the unclear-unit runs and
    a MISS analysis exactly where a value leaves its band."""
    from hil.validation import trial

    calls = []

    def fake_predict(s, etas, seeds, failed_shaft=False, progress=None):
        calls.append((s.run.duration_s, s.sensors.excess_noise, failed_shaft, tuple(etas)))
        base = 0.3 + 0.001 * s.run.duration_s / 60 + 0.05 * failed_shaft
        free = {"label": "free drift", "eta": float("nan"), "drr": 1.0, "drr_sd": 0.0,
                "input": 0.0, "input_sd": 0.0}
        return [free] + [{"label": f"eta={e:g}", "eta": e, "drr": base + e / 1000,
                          "drr_sd": 0.01, "input": e / 500, "input_sd": 0.001,
                          "position_std_m": 0.05, "ground_velocity_std_mps": 0.01,
                          "fluid_velocity_std_mps": 0.03} for e in etas]

    monkeypatch.setattr(harbour, "predict", fake_predict)
    trial.predictions.cache_clear()
    trial._swell.cache_clear()
    monkeypatch.setattr(trial, "_drill", lambda: type("R", (), {"mode": "lockstep", "measured": {
        "position_std_m": 0.05, "ground_velocity_std_mps": 0.01, "drr": 0.4,
        "rpm_std_norm": 0.04}})())
    try:
        rows = trial.rows()
    finally:
        trial.predictions.cache_clear()
        trial._swell.cache_clear()
    assert (240.0, 1.0, False, (100.0,)) in calls
    assert (600.0, trial.ADV_NOISE_FACTOR, False, (10.0, 25.0, 50.0)) in calls
    assert (600.0, 1.0, True, (100.0,)) in calls
    by = {r.claim: r for r in rows}
    for run in TABLE_8_1:
        name = f"Table 8.1 {run.label} ({run.comment}, {run.minutes:g} min)"
        d = by[f"{name}: DRR"]
        want = 0.3 + 0.001 * run.minutes + 0.05 * run.single_shaft + run.eta / 1000
        assert d.reproduced == pytest.approx(want)
        assert d.band == pytest.approx((run.drr - 0.15, run.drr + 0.15))
        assert ("MISS" in d.note) == (not d.ok)
        if run.rpm_std_norm is None:
            assert f"{name}: sigma_n/n_max" not in by and "unit is unclear" in d.note
        else:
            sn = by[f"{name}: sigma_n/n_max"]
            assert sn.reproduced == pytest.approx(run.eta / 500)
            assert sn.band == pytest.approx((run.rpm_std_norm / 2, run.rpm_std_norm * 2))
            assert ("MISS" in sn.note) == (not sn.ok)
    pos = by["failed shaft: position std (one shaft from 50 s)"]
    assert pos.band == pytest.approx((4.8, 14.4)) and pos.reproduced == pytest.approx(5.0)


def test_sweep_harbor_both_shafts_and_one(tmp_path, capsys):
    f, png = tmp_path / "s.json", tmp_path / "s.png"
    assert main(["sweep", "harbor", "--gains", "10,100", "--seeds", "2", "--duration", "120",
                 "--settle", "30", "-q", "--json", str(f), "--png", str(png)]) == 0
    out = json.loads(f.read_text())
    both, one = out["points"], out["points_one_shaft"]
    assert [p["label"] for p in both] == [p["label"] for p in one] == [
        "free drift", "eta=10", "eta=100"]
    assert both[0]["drr"] == pytest.approx(one[0]["drr"])  # free drift: no shaft turns
    for a, b in zip(both[1:], one[1:], strict=True):
        assert a["drr"] != b["drr"] and np.isfinite(b["drr"])
    assert png.read_bytes()[:4] == b"\x89PNG"
    text = capsys.readouterr().out
    assert "both shafts:" in text and "one shaft:" in text


def test_sweep_bad_shafts_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "harbor", "--shafts", "three"])
    assert exc.value.code == 2
    assert "--shafts" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["fit-harbour", "no-such-scenario"],
                                  ["fit-harbour", "chapter5-pm"], ["fit-harbour", "--seeds", "0"]])
def test_fit_harbour_bad_input_exits_2_before_fitting(argv, monkeypatch, capsys):
    monkeypatch.setattr(harbour, "fit", lambda *a, **k: pytest.fail("the fit ran"))
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert ("SCENARIO" in err) or ("--seeds" in err)
