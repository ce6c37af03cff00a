"""Item 6 of issue 11: the simulated SMC loop follows its own closed-loop analysis
(firmware_sim.control.smc: u_g/u_f = s^2 (s + 2 lam + k)/((s + k)(s + lam)^2)) on the
chapter-V model, gain by gain, and the comparison catches a loop that does not (a u_f fed
forward one control tick late)."""

import pytest

from hil.scenario import load
from hil.study import controllers as sc
from hil.study import freqresp

ETAS = (10.0, 100.0, 1000.0)


def _comparison(etas=ETAS) -> dict:
    """One 300 s seed: the simulated and the analytic DRR see the same sea, so the
    comparison does not need the seed averaging the |H| estimate would."""
    s = load("chapter5-pm-10m").with_overrides({"run.duration_s": 300.0})
    f, p = freqresp.sea_spectrum(s, [1])
    ground = freqresp.disturbance_responses(s, etas, [1])["u_g"]
    return freqresp.compare_with_analysis(f, p, ground)


def _worst(c: dict) -> float:
    return max(abs(g["drr_sim"] / g["drr_analytic"] - 1.0) for g in c["gains"])


def test_simulated_loop_follows_its_analysis_and_the_gain_order_is_the_analysis():
    c = _comparison()
    assert 0.17 < c["peak_hz"] < 0.2  # u_f at 10 m of PM Hs 1 m: ~1.18 rad/s
    assert _worst(c) < 0.05
    for g in c["gains"]:
        assert g["mag_at_peak_sim"] == pytest.approx(g["mag_at_peak_analytic"], rel=0.05)
    low, mid, high, free = (g["drr_sim"] for g in c["gains"])
    assert mid > low > 1.0 > high  # the analysis' order at this sea's frequency
    assert free == pytest.approx(1.0, abs=0.02)


@pytest.mark.slow
def test_comparison_fails_for_a_loop_fed_a_stale_water_velocity(monkeypatch):
    step = sc.SMCTrue.step

    def late(self, truth, meas):
        prev = getattr(self, "_prev_uf", truth["u_f"])
        self._prev_uf = truth["u_f"].copy()
        return step(self, {**truth, "u_f": prev}, meas)

    monkeypatch.setattr(sc.SMCTrue, "step", late)
    assert _worst(_comparison((1000.0,))) > 0.05
