"""The in-process closed loop: determinism, batching, free drift, numerics of the sea grid."""

import json

import numpy as np
import pytest

from hil import study, world
from hil.cli import main
from hil.scenario import load

SHORT = {"run.duration_s": 90.0, "run.settle_s": 30.0}


def _pm(**kw):
    return load("chapter5-pm-10m", {**SHORT, "current.speed_mps": 0.0, **kw})


def test_same_seed_same_series_and_batch_independence():
    s = _pm()
    a = study.simulate(s, seeds=[3])
    b = study.simulate(s, seeds=[1, 3, 5])
    c = study.simulate(s, seeds=[3])
    np.testing.assert_array_equal(a.x, c.x)
    np.testing.assert_array_equal(a.n_cmd, c.n_cmd)
    np.testing.assert_allclose(b.x[1], a.x[0], rtol=0, atol=1e-12)
    assert not np.allclose(b.x[0], b.x[2])  # other seeds: other seas


def test_sim_json_bit_for_bit(tmp_path):
    files = [tmp_path / "a.json", tmp_path / "b.json"]
    for f in files:
        assert main(["sim", "chapter5-pm-10m", "--controller", "dcc", "--duration", "40",
                     "--settle", "10", "--seed", "7", "--json", str(f)]) == 0
    assert files[0].read_bytes() == files[1].read_bytes()
    d = json.loads(files[0].read_text())
    for key in ("position_std_m", "ground_velocity_std_mps", "fluid_velocity_std_mps", "drr",
                "rpm_std_norm", "rpm_max_abs", "duration_s", "seed", "controller", "scenario"):
        assert key in d
    assert d["seed"] == 7 and d["controller"] == "dcc" and d["duration_s"] == 40.0
    main(["sim", "chapter5-pm-10m", "--controller", "dcc", "--duration", "40", "--settle",
          "10", "--seed", "8", "--json", str(tmp_path / "c.json")])
    assert (tmp_path / "c.json").read_bytes() != files[0].read_bytes()


def test_free_drift_follows_the_water():
    # neutral hull (eq2.94): with n = 0 the hull is carried by the water, u_r stays at 0
    r = study.simulate(study.with_controller(_pm(), "none"), seeds=[2])
    st = r.stats()
    assert np.max(np.abs(r.u_r)) < 1e-12
    assert st["drr"][0] == pytest.approx(1.0, abs=1e-9)
    # the position is the integral of u_f (trapezoid at 8 Hz: error well under 1 %)
    x_int = np.concatenate(([0.0], np.cumsum(0.5 * (r.u_f[0, 1:] + r.u_f[0, :-1])) * 0.125))
    assert np.max(np.abs(r.x[0] - x_int)) < 0.01 * np.std(r.x[0])


def test_buoyant_hull_is_excited_by_fluid_acceleration():
    r = study.simulate(study.with_controller(_pm(**{"vehicle.hull": "phoenix"}), "none"),
                       seeds=[2])
    assert np.std(r.u_r) > 1e-4  # k_b du_f/dt drives u_r (chapter VIII's two-pound mismatch)


def test_hermite_refinement_matches_direct_synthesis():
    s = _pm()
    d = world.disturbance_for_seeds(s, [4], 0.125, 160, 4)
    sw = world.build_seaway(s, np.random.default_rng(np.random.SeedSequence(4).spawn(2)[0]))
    t = np.arange(d.u.shape[1]) * d.h
    exact = sw.kinematics(t, 0.0, 0.0, s.vehicle.depth_m)
    assert np.max(np.abs(d.u[0] - exact.velocity[:, 0])) < 1e-3 * np.std(exact.velocity[:, 0])
    assert np.max(np.abs(d.a[0] - exact.acceleration[:, 0])) < 1e-2 * np.std(
        exact.acceleration[:, 0])


def test_plant_substeps_converged():
    s2 = _pm(**{"run.plant_substeps": 2})
    s8 = _pm(**{"run.plant_substeps": 8})
    a = study.simulate(s2, seeds=[1]).stats()["position_std_m"][0]
    b = study.simulate(s8, seeds=[1]).stats()["position_std_m"][0]
    assert a == pytest.approx(b, rel=2e-3)


def test_filterpy_and_batch_ekf_loops_agree():
    s = _pm(**{"controller.name": "dcc", "run.duration_s": 40.0, "run.settle_s": 10.0})
    a = study.simulate(s, seeds=[1, 2], ekf="filterpy")
    b = study.simulate(s, seeds=[1, 2], ekf="batch")
    # the filters agree to ~1e-12 per step on equal inputs (firmware tests); in the closed
    # loop those round-off differences feed back through the plant for 320 ticks
    np.testing.assert_allclose(a.n_cmd, b.n_cmd, rtol=0, atol=1e-7)
    np.testing.assert_allclose(a.est["u_f"], b.est["u_f"], rtol=0, atol=1e-9)


def test_dcc_estimates_track_truth():
    s = _pm(**{"controller.name": "dcc"})
    r = study.simulate(s, seeds=[1], ekf="batch")
    m = r.t >= 30
    err_x = np.std(r.est["x"][0, m] - r.x[0, m])
    err_uf = np.std(r.est["u_f"][0, m] - r.u_f[0, m])
    assert err_x < 0.3 * np.std(r.x[0, m])
    assert err_uf < 0.3 * np.std(r.u_f[0, m])


def test_sweep_shares_seas_and_has_free_point():
    s = _pm(**{"controller.name": "smc"})
    pts = study.drr_sweep(s, [10, 100], [1, 2])
    assert [p["label"] for p in pts] == ["free drift", "eta=10", "eta=100"]
    assert pts[0]["drr"] == pytest.approx(1.0, abs=1e-9) and pts[0]["input"] == 0.0
    assert len({round(p["fluid_velocity_std_mps"], 12) for p in pts}) == 1  # same seas
    assert pts[2]["input"] > pts[1]["input"] > 0


def test_divergence_is_reported_not_hidden():
    # unsaturated high-gain LQR+AR from rest blows up on this sea (see validation notes)
    s = _pm(**{"controller.name": "lqr-ar", "controller.lqr.saturate": False,
               "controller.lqr.r": 1e-5})
    r = study.simulate(s, seeds=[1])
    summary = study.run_summary(s, r)
    assert summary["diverged"] is True
    assert np.isnan(summary["position_std_m"]) and bool(r.diverged[0])
    # the same law within the 800 rpm limit holds station: the flag is not set blindly
    held = _pm(**{"controller.name": "lqr-ar"})
    ok = study.run_summary(held, study.simulate(held, seeds=[1]))
    assert ok["diverged"] is False and np.isfinite(ok["position_std_m"])


def test_plot_written(tmp_path):
    from hil import plots

    s = _pm(**{"controller.name": "dcc", "run.duration_s": 30.0, "run.settle_s": 5.0})
    r = study.simulate(s, seeds=[1], ekf="batch")
    out = plots.plot_run(r, tmp_path / "run.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
