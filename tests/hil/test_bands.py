"""The issue's bands, on 600 s runs of the in-process study (shared with `validate`).

Where the physics of this reconstruction lands outside a published band the test is a
strict xfail stating why (it turns into a failure the day the number moves into the band,
so the note cannot go stale); the measured values and the analysis are in the rows of
hil/validation/dcc.py.

Each test runs only the 600 s studies it reads (dcc.measurement, cached per process). The
default run keeps the chapter-V/VI position bands and the low-gain claim; the comparisons
that need further studies (stated setup, LQR pair, ADV transfer, harbour) are marked slow.

"Within the 800 rpm limit" is checked on the law's demand before its own n_max clip
(``rpm_demand_max_abs``) and on the time spent at the rail: the applied command is clipped
by the law, so its maximum cannot exceed 800 rpm whatever the law asks.
"""

import numpy as np
import pytest

from hil.validation import dcc


class _Lazy:
    """m["smc_pm"] runs (once) only the study that key names."""

    def __getitem__(self, key: str) -> dict:
        return dcc.measurement(key)


@pytest.fixture(scope="module")
def m():
    return _Lazy()


def _within_rpm_limit(st: dict) -> None:
    assert st["rpm_demand_max_abs"] <= 800.0
    assert st["pct_time_saturated"] == 0.0


def test_smc_pm_position_std_band_and_rpm_limit(m):
    pm = m["smc_pm"]
    assert 0.04 <= pm["position_std_m"] <= 0.09
    _within_rpm_limit(pm)


@pytest.mark.slow
def test_stated_chapter5_setup_is_too_weak_a_sea(m):
    st = m["smc_stated"]
    assert st["fluid_velocity_std_mps"] < 0.01  # PM Hs 1 m decayed at 25 m depth
    assert m["none_stated"]["position_std_m"] < 0.02  # even free drift stays below 2 cm
    _within_rpm_limit(st)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="25 m depth in 45 m water: u_f std 0.8 cm/s, the "
                   "published 6.4 cm needs the 10 m depth of Fig 6.2")
def test_stated_chapter5_setup_published_band(m):
    assert 0.04 <= m["smc_stated"]["position_std_m"] <= 0.09


def test_dcc_position_std_band(m):
    assert 0.05 <= m["dcc_pm"]["position_std_m"] <= 0.12


@pytest.mark.slow
def test_lqr_ar_beats_lqr_and_lqr_is_worst(m):
    lqr, lqrar, smc = m["lqr_pm"], m["lqr-ar_pm"], m["smc_pm"]
    # the text's factor 1.5 (V.J.2.b): at most 0.8, not any improvement
    assert lqrar["position_std_m"] / lqr["position_std_m"] <= 0.8
    for st in (lqr, lqrar, smc):
        _within_rpm_limit(st)
    assert lqr["position_std_m"] > max(lqrar["position_std_m"], smc["position_std_m"])


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="with the firmware's LQR weights lqr-ar is the "
                   "gentler law (sigma_n/n_max 0.04 vs smc 0.13); the text's weights are lost")
def test_smc_rpm_std_below_lqr_ar(m):
    assert m["smc_pm"]["rpm_std_norm"] < m["lqr-ar_pm"]["rpm_std_norm"]


@pytest.mark.slow
def test_adv_to_propeller_attenuated_with_position_kept(m):
    adv = m["adv"]
    assert adv["frac_below"] == 1.0
    assert abs(adv["pos100"] / adv["pos10"] - 1.0) < 0.3
    # the simulated estimate agrees in size with the firmware's linearised loop
    assert adv["linear_frac_below"] == 1.0
    for ratio in adv["sim_over_linear"]:
        assert 0.4 < ratio < 1.6


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="eta = 100 with lambda = 0.5 in the firmware's "
                   "scaling is too slow for the harbour swell: DRR ~1.2 (see validate note)")
def test_dcc_high_gain_harbour_drr_band(m):
    assert 0.3 <= m["dcc_harbor"]["drr"] <= 0.7


def test_low_gain_excites_the_vehicle(m):
    assert m["smc_pm_low"]["drr"] >= 1.0
    assert np.isfinite(m["smc_pm_low"]["rpm_std_norm"])
