"""Metrics on series with known statistics."""

import numpy as np
import pytest

from hil.study import metrics


def test_known_statistics():
    t = np.arange(0, 100, 0.125)
    u_f = 0.1 * np.sin(2 * np.pi * 0.1 * t)
    u_g = 0.5 * u_f
    x = 0.03 * np.sin(2 * np.pi * 0.1 * t)
    n = np.where(t < 50, 800 / 60.0, -400 / 60.0)
    s = metrics.summary(t, x, u_g, u_f, n, settle_s=10.0)
    assert s["drr"] == pytest.approx(0.5, rel=1e-12)
    assert s["position_std_m"] == pytest.approx(0.03 / np.sqrt(2), rel=2e-3)
    assert s["rpm_max_abs"] == pytest.approx(800.0)
    m = t >= 10
    assert s["pct_time_saturated"] == pytest.approx(100 * np.mean(t[m] < 50))
    assert s["rpm_std_norm"] == pytest.approx(np.std(n[m] * 60) / 800)
    assert "rpm_demand_max_abs" not in s
    demand = np.where(t < 50, 1000 / 60.0, -400 / 60.0)  # what a law asked before its clip
    d = metrics.summary(t, x, u_g, u_f, n, settle_s=10.0, n_demand_rev_s=demand)
    assert d["rpm_demand_max_abs"] == pytest.approx(1000.0)
    assert d["rpm_max_abs"] == pytest.approx(800.0)


def test_settling_excludes_transient_and_batches():
    t = np.arange(0, 20, 0.125)
    x = np.stack([np.where(t < 5, 100.0, 0.0), np.zeros_like(t)])
    assert np.all(metrics.position_std_m(t, x, 5.0) == 0.0)
    assert metrics.position_std_m(t, x, 0.0)[0] > 1.0
    with pytest.raises(ValueError, match="settle_s"):
        metrics.position_std_m(t, x, 100.0)


def test_still_water_drr_is_nan():
    t = np.arange(0, 10, 0.125)
    assert np.isnan(metrics.drr(t, np.ones_like(t), np.zeros_like(t), 0.0))
