"""Simulated sensors: rates, zero-order hold, vendor noise levels, determinism per seed."""

import math

import numpy as np
import pytest

from hil.scenario import SensorSpec
from hil.study.sensors import SimulatedSensors, noise_std, schedule

DT = 0.125


def test_rates_over_ten_seconds():
    sch = schedule(SensorSpec(), DT, 80)
    assert sch.updated["x"].sum() == 80
    assert sch.updated["u_r"].sum() == 60  # 6 Hz
    assert sch.updated["u_g"].sum() == 20  # 2 Hz
    # 6 Hz on an 8 Hz loop: one tick in four sees no new ADV sample (held, not re-fused)
    assert list(sch.updated["u_r"][:8].astype(int)) == [1, 0, 1, 1, 1, 0, 1, 1]
    assert list(sch.updated["u_g"][:8].astype(int)) == [1, 0, 0, 0, 1, 0, 0, 0]


def test_vendor_noise_levels():
    sig = noise_std(SensorSpec())
    assert sig["u_r"] == pytest.approx(0.01 * 0.5 * math.sqrt(6 / 25))
    assert sig["u_g"] == pytest.approx(0.003)
    assert noise_std(SensorSpec(excess_noise=10))["u_r"] == pytest.approx(10 * sig["u_r"])


def _run(seeds, n=800):
    rngs = [np.random.default_rng(s) for s in seeds]
    sens = SimulatedSensors(SensorSpec(), DT, n, rngs)
    truth0 = {c: np.zeros(len(seeds)) for c in ("x", "u_r", "u_g")}
    out = {c: [] for c in truth0}
    for k in range(n):
        for c, v in sens.measure(k, truth0, truth0).items():
            out[c].append(v)
    return {c: np.array(v) for c, v in out.items()}


def test_noise_statistics_and_batch_independence():
    a = _run([1, 2, 3])
    b = _run([2])
    np.testing.assert_array_equal(a["u_r"][:, 1], b["u_r"][:, 0])
    sig = noise_std(SensorSpec())
    for c in ("x", "u_r", "u_g"):
        assert np.std(a[c]) == pytest.approx(sig[c], rel=0.15)


def test_sample_sees_truth_at_its_own_instant():
    sens = SimulatedSensors(SensorSpec(adv_noise_mps=0.0, dvl_noise_mps=0.0, nav_noise_m=0.0),
                            DT, 8, [np.random.default_rng(0)])
    k = 3  # ADV sample 2 at t = 1/3 s, between ticks 0.25 and 0.375
    prev = {c: np.array([0.0]) for c in ("x", "u_r", "u_g")}
    now = {c: np.array([1.0]) for c in ("x", "u_r", "u_g")}
    got = sens.measure(k, prev, now)
    assert got["u_r"][0] == pytest.approx((1 / 3 - 0.25) / DT)
    assert got["x"][0] == pytest.approx(1.0)
