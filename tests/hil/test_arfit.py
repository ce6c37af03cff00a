"""Issue 14: arfit - AR models of wave records by LS, Yule-Walker and RLS (chapter III.D)."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_sim.control.ar import ARModel, fit_ar, fit_ar_rls, simulate_ar
from hil import arfit
from hil.cli import main

TRUE_AR4 = np.array([1.6, -1.25, 0.51, -0.12])  # poles 0.73 exp(+/-0.6j), 0.48 exp(+/-1.2j)


def _exit_code(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def test_synthetic_ar4_recovered_within_5_percent_by_every_method():
    model = ARModel(TRUE_AR4, 0.01)
    assert model.is_stable()
    x = simulate_ar(model, 20000, np.random.default_rng(4))
    for fit in (fit_ar(x, 4, "ls"), fit_ar(x, 4, "yule-walker"), fit_ar_rls(x, 4)):
        err = np.abs(fit.coeffs - TRUE_AR4) / np.abs(TRUE_AR4)
        assert np.all(err < 0.05), (fit, err)
        assert abs(fit.innovation_var - 0.01) < 0.05 * 0.01


@pytest.fixture(scope="module")
def buoy():
    s = arfit.load_series("buoy")
    return s, arfit.analyse(s, list(range(2, 101)), rls=[4, 8])


def test_buoy_variance_curve_flattens_and_spectrum_needs_high_order(buoy):
    _, res = buoy
    v = {r["order"]: r["ls_var_norm"] for r in res["orders"]}
    mm = {r["order"]: r["mismatch_ls"] for r in res["orders"]}
    # most of the variance reduction happens by order 8-14 (the text: "flattens near 8")
    assert (v[2] - v[8]) / (v[2] - v[100]) > 0.75
    assert res["order_90pct_of_decrease"] <= 20
    # past order 20 the curve is flat: < 1 % of the variance per 10 orders
    assert (v[20] - v[100]) / 8 < 0.01 * v[20] * 10
    # ... but the spectrum keeps improving up to order ~100 ("only matches near 100")
    assert mm[100] < 0.5 * mm[8]
    assert res["best_mismatch_order"] >= 50
    rls = {r["order"]: r for r in res["orders"] if "rls_var_norm" in r}
    for p in (4, 8):  # RLS agrees with batch least squares on the real record
        assert abs(rls[p]["rls_var_norm"] - v[p]) < 0.05 * v[p]


def test_export_is_the_dcc_task_ar_form(tmp_path):
    toml = tmp_path / "ar.toml"
    assert _exit_code(["arfit", "buoy", "--orders", "2..6", "--series", "velocity", "--fs", "8",
                       "--export-order", "4", "--toml", str(toml)]) == 0
    import tomllib

    ar = tomllib.loads(toml.read_text())["ar"]
    from firmware_sim.tasks.dcc import DccTask

    task = DccTask(ar=ar, smc={"eta": 100.0, "phi": 1.0, "lam": 0.5, "n_max_rpm": 800.0})
    assert task.ekf is not None and len(ar["coeffs"]) == 4


def test_bad_input_exit_2(tmp_path, capsys):
    assert _exit_code(["arfit", str(tmp_path / "none.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert _exit_code(["arfit", "buoy", "--orders", "3000"]) == 2
    assert "too short" in capsys.readouterr().err
    assert _exit_code(["arfit", "buoy", "--orders", "a..b"]) == 2
    assert "--orders" in capsys.readouterr().err
    bad = tmp_path / "nan.csv"
    bad.write_text("2020,8,20,0,0,0,0,0.1,0.2,nan\n2020,8,20,0,0,0,400,0.1,0.2,0.3\n")
    assert _exit_code(["arfit", str(bad), "--orders", "2"]) == 2
    assert "NaN" in capsys.readouterr().err


def test_nested_fit_equals_the_single_order_fit_at_its_top_order():
    from firmware_sim.control.ar import fit_ar_nested

    x = simulate_ar(ARModel(TRUE_AR4, 0.01), 3000, np.random.default_rng(5))
    nested = fit_ar_nested(x, 6)
    single = fit_ar(x, 6, "ls")
    assert np.allclose(nested[-1].coeffs, single.coeffs, atol=1e-10)
    assert abs(nested[-1].innovation_var - single.innovation_var) < 1e-12
    assert all(m.order == k + 1 for k, m in enumerate(nested))
