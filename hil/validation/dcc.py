"""Validation rows of the DCC and its chapter-V baselines (issue 3), computed at call time
by running the in-process study (:mod:`hil.study`, :mod:`hil.study.freqresp`).

Which sea. The text states the chapter-V PM case as Hs = 1 m in 45 m of water with the
vehicle at 25 m (scenario ``chapter5-pm``). There the short PM waves (Tp ~ 5 s) have
decayed to a u_f std of ~0.8 cm/s and the free-drift position std is itself < 1 cm, so no
controller can show the published 6.4 cm. Chapter VI says its simulator used "the same
controller, with the same disturbance input" that gave 6.5 cm, and Figure 6.2's caption
gives that input as "PM Spectrum, Hs = 1 meter, operating depth 10 meters": the bands are
therefore checked on ``chapter5-pm-10m`` (only the vehicle depth changed), and the stated
setup keeps its own row, which fails, with the numbers in its note.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np

from hil import study
from hil.scenario import load
from hil.study import freqresp
from hil.validate import Row

SRC5 = "dissertation V.J.3.b, Figs 5.26-5.27"
PM = "chapter5-pm-10m"
INF = float("inf")


def _stats(name: str, controller: str, seeds=(1,), **overrides) -> dict[str, float]:
    s = study.with_controller(load(name), controller, **overrides)
    st = study.simulate(s, seeds=list(seeds), ekf="batch").stats()
    return {k: float(np.mean(v)) for k, v in st.items()}


def _adv() -> dict[str, float | list[float]]:
    """ADV->propeller transfer at R_ADV 10 and 100 (paired runs, 3 seeds) on the PM sea."""
    s = load(PM)
    res = freqresp.adv_to_propeller(s, [10.0, 100.0], [1, 2, 3])
    f = res[0].f
    above = f > 0.1
    mid = (f > 0.2) & (f < 3.5)
    return {
        "frac_below": float(np.mean(res[1].mag[above] < res[0].mag[above])),
        "linear_frac_below": float(np.mean(res[1].linear[mid] < res[0].linear[mid])),
        "sim_over_linear": [float(np.median(r.mag[mid] / r.linear[mid])) for r in res],
        "min_ratio_db": float(20 * np.log10(np.max(res[1].mag[above] / res[0].mag[above]))),
        "pos10": res[0].stats["position_std_m"], "pos100": res[1].stats["position_std_m"],
    }


GAIN_ORDER_ETAS = (10.0, 100.0, 1000.0)
"""Low / published / fast SMC gains of the gain-ordering row (chapter V, Figs 5.30-5.31)."""


def _analytic_ug(w: float) -> list[float]:
    """|u_g/u_f| of the firmware SMC's closed-loop analysis at ``w`` rad/s, per
    :data:`GAIN_ORDER_ETAS` (PM scenario's lam, phi)."""
    from firmware_sim.control.smc import SlidingModeController
    from hil.study.controllers import smc_params

    s = load(PM)
    return [float(abs(SlidingModeController(smc_params(s, e)).error_response(w, "u_g")))
            for e in GAIN_ORDER_ETAS]


def _spectrum_peak_rad_s(s) -> float:
    """Peak angular frequency (rad/s) of the scenario's surface-elevation spectrum."""
    from plant.seaway import spectra

    w = np.linspace(0.05, 4.0, 7901)
    S = spectra.spectrum(s.sea.spectrum, w, hs=s.sea.hs_m)
    return float(w[np.argmax(S)])


def _gain_ordering() -> dict:
    """The SMC on the PM sea at :data:`GAIN_ORDER_ETAS` (2 seeds) against its closed-loop
    analysis: |u_g/u_f| at the u_f spectral peak and the DRR over the sea
    (:func:`hil.study.freqresp.compare_with_analysis`)."""
    s, seeds = load(PM), [1, 2]
    f, p = freqresp.sea_spectrum(s, seeds)
    ground = freqresp.disturbance_responses(s, GAIN_ORDER_ETAS, seeds)["u_g"][:-1]
    return freqresp.compare_with_analysis(f, p, ground)


_RECIPES: dict[str, Callable[[], dict]] = {
    "smc_stated": lambda: _stats("chapter5-pm", "smc"),
    "none_stated": lambda: _stats("chapter5-pm", "none", **{"current.speed_mps": 0.0}),
    **{f"{c}_pm": (lambda c=c: _stats(PM, c)) for c in ("smc", "dcc", "lqr", "lqr-ar")},
    "smc_pm_low": lambda: _stats(PM, "smc", **{"controller.smc.eta": 10.0}),
    "dcc_harbor": lambda: _stats("harbor-buoy", "dcc", seeds=(1, 2, 3)),
    "dcc_harbor_fast": lambda: _stats("harbor-buoy", "dcc", seeds=(1,), **{
        "controller.smc.eta": 1000.0, "controller.smc.lam": 1.0}),
    "adv": _adv,
    "smc_gains": _gain_ordering,
}


@cache
def measurement(key: str) -> dict:
    """One named measurement (a 600 s study, ~3-10 s; cached per process), so a caller
    that needs a few rows' numbers runs only their studies. Keys: :data:`KEYS`."""
    if key not in _RECIPES:
        raise KeyError(f"no dcc measurement {key!r}; known: {', '.join(_RECIPES)}")
    return _RECIPES[key]()


KEYS = tuple(_RECIPES)


def measurements() -> dict[str, dict]:
    """Every number the rows need (one study per configuration, ~40-70 s in all)."""
    return {key: measurement(key) for key in KEYS}


def rows() -> list[Row]:
    """All DCC rows (chapter V baselines, chapter VI DCC and R_ADV, chapter VIII harbour),
    every value from :func:`measurements` at call time."""
    m = measurements()
    pm, st = m["smc_pm"], m["smc_stated"]
    out = [
        Row("smc, chapter5-pm AS STATED (25 m in 45 m), 600 s: position std", 0.064,
            st["position_std_m"], (0.04, 0.09), "m", SRC5,
            f"physics: u_f std at 25 m is only {100 * st['fluid_velocity_std_mps']:.2f} cm/s "
            f"and free drift (no current) has sigma_x "
            f"{100 * m['none_stated']['position_std_m']:.2f} cm, so 6.4 cm cannot come from "
            "this setup; chapter VI / Fig 6.2 place the same disturbance at 10 m depth "
            "(next row).", id="smc-stated-position-std"),
        Row("smc, PM Hs 1 m at 10 m depth (Fig 6.2), 600 s: position std", 0.064,
            pm["position_std_m"], (0.04, 0.09), "m", SRC5,
            f"scenario {PM}; u_f std {100 * pm['fluid_velocity_std_mps']:.2f} cm/s, DRR "
            f"{pm['drr']:.2f}: the eta = 100 design of firmware_sim.control.smc holds "
            "position in the band but amplifies the ground velocity (DRR > 1).",
            id="smc-pm-position-std"),
        Row("smc, same sea: max |demanded rpm| (before the clip) within 800 rpm", None,
            pm["rpm_demand_max_abs"], (0.0, 800.0), "rpm", SRC5,
            "\"always within propulsion system limits\": the law's command before its own "
            f"n_max clip; {pm['pct_time_saturated']:.2f} % of the time at the rail",
            id="smc-pm-rpm-demand"),
        Row("dcc (EKF on async noisy sensors + SMC), same sea: position std", 0.08,
            m["dcc_pm"]["position_std_m"], (0.05, 0.12), "m", "dissertation VI.O, Fig 6.3",
            f"vendor sensor noise, R_ADV = 100; smc on true states gave "
            f"{100 * pm['position_std_m']:.2f} cm.", id="dcc-pm-position-std"),
    ]
    lqr, lqrar = m["lqr_pm"], m["lqr-ar_pm"]
    out.append(Row("lqr-ar / lqr position std at equal control weight (R = 1e-3)", 1 / 1.5,
                   lqrar["position_std_m"] / lqr["position_std_m"], (0.0, 0.8), "-",
                   "dissertation V.J.2.b (\"improves by a factor of 1.5\"), V.J.3.b",
                   f"lqr {100 * lqr['position_std_m']:.2f} cm, lqr-ar "
                   f"{100 * lqrar['position_std_m']:.2f} cm. Band: the text's factor 1.5 "
                   "(and 'LQR+AR 2x better in position', V.J.3.b) allows at most 0.8; a "
                   "marginal improvement is no reproduction.", id="lqr-ar-over-lqr"))
    dem = {"lqr": lqr["rpm_demand_max_abs"], "lqr-ar": lqrar["rpm_demand_max_abs"],
           "smc": pm["rpm_demand_max_abs"]}
    within = max(dem.values()) <= 800.0
    out.append(Row("plain LQR worst of the three at gains within rpm limits: "
                   "sigma_x(lqr) / max(others)", None,
                   lqr["position_std_m"] / max(lqrar["position_std_m"], pm["position_std_m"])
                   if within else float("nan"), (1.0, INF), "-", "dissertation V.J.4",
                   "max demanded rpm (before the clip) "
                   + ", ".join(f"{k} {v:.0f}" for k, v in dem.items())
                   + ("" if within else ": a law beyond 800 rpm, the comparison is void"),
                   id="lqr-worst"))
    out.append(Row("smc rpm std / lqr-ar rpm std (same sea)", 0.5,
                   pm["rpm_std_norm"] / lqrar["rpm_std_norm"], (0.0, 1.0), "-", SRC5,
                   f"smc sigma_n/n_max {pm['rpm_std_norm']:.3f}, lqr-ar "
                   f"{lqrar['rpm_std_norm']:.3f}: with the firmware's LQR weights the "
                   "AR-augmented LQR is the gentler law here; the text's LQR weights did "
                   "not survive, so 'equal control weight' cannot be matched to its design.",
                   id="smc-over-lqr-ar-rpm-std"))
    adv = m["adv"]
    out.append(Row("ADV->propeller |H|, R_ADV=100 below R_ADV=10: fraction of f > 0.1 Hz",
                   1.0, adv["frac_below"], (1.0, 1.0), "-", "dissertation VI.P, Figs 6.11-12",
                   f"largest |H100|/|H10| above 0.1 Hz {adv['min_ratio_db']:.1f} dB "
                   "(paired-run cross-spectral estimate, hil.study.freqresp)",
                   id="adv-attenuation"))
    out.append(Row("position std change R_ADV 10 -> 100", 0.0,
                   abs(adv["pos100"] / adv["pos10"] - 1.0), (0.0, 0.3), "-",
                   "dissertation VI.P (\"position response has remained unchanged\")",
                   f"{100 * adv['pos10']:.2f} cm -> {100 * adv['pos100']:.2f} cm",
                   id="adv-position-unchanged"))
    h = m["dcc_harbor"]
    out.append(Row("dcc high gain (eta=100) on the scaled open-sea buoy record: DRR", None,
                   h["drr"], (0.3, 0.7),
                   "-", "dissertation Table 8.1, Fig 8.9",
                   f"harbor-buoy, 3 seeds: u_f std {100 * h['fluid_velocity_std_mps']:.2f} cm/s, "
                   f"sigma_n/n_max {h['rpm_std_norm']:.3f}. With the published lambda = 0.5 and "
                   "the firmware's eta scaling the SMC's surface rate beta*eta/(tau*phi) = "
                   "1.2 1/s is too slow for the 8.5 s swell: the loop amplifies (DRR > 1). "
                   "A faster design (eta = 1000, lambda = 1, i.e. the literal sigma' = "
                   "-eta sat reading at eta ~ 12) gives DRR "
                   f"{m['dcc_harbor_fast']['drr']:.2f} at sigma_n/n_max "
                   f"{m['dcc_harbor_fast']['rpm_std_norm']:.3f} (seed 1): rejection is "
                   "physically available, the published gain labels do not map onto it. "
                   "The trials' own numbers put the harbour's water motion near 40-60 s, not "
                   "8.5 s: the `harbor` sea fitted to run 3 (rows trial/*) is the harbour.",
                   id="dcc-harbor-drr"))
    go = m["smc_gains"]
    w_pk = 2 * np.pi * go["peak_hz"]
    w_pm = float(_spectrum_peak_rad_s(load(PM)))
    at = {w: " / ".join(f"{h:.2f}" for h in _analytic_ug(w)) for w in (w_pk, 0.8)}
    dev = max(abs(g["drr_sim"] / g["drr_analytic"] - 1.0) for g in go["gains"])
    per_gain = "; ".join(
        f"{g['label']}: DRR {g['drr_sim']:.3f} vs {g['drr_analytic']:.3f}, |u_g/u_f| at the "
        f"peak {g['mag_at_peak_sim']:.3f} vs {g['mag_at_peak_analytic']:.3f}"
        for g in go["gains"])
    out.append(Row("smc, PM sea, eta 10/100/1000: |DRR sim / DRR of the closed-loop analysis "
                   "- 1|, worst gain", 0.0, dev, (0.0, 0.05), "-",
                   "dissertation V.J.4, Figs 5.30-5.31; firmware_sim.control.smc",
                   f"u_f spectral peak {go['peak_hz']:.3f} Hz "
                   f"({w_pk:.2f} rad/s; 2 seeds): {per_gain}. The "
                   "simulated loop follows its analysis u_g/u_f = s^2 (s + 2 lam + k)/((s + k)"
                   "(s + lam)^2): the 8 Hz hold, the current's operating point, the dropped "
                   "thrust-reduction term and the boundary layer each move DRR by <= 0.03 "
                   "(chapter-V model). The order of the gains (eta 100 amplifies more than "
                   "eta 10, only the fast eta 1000 rejects) is that analysis at the "
                   f"frequency where this sea's water moves: the PM Hs 1 m peak is "
                   f"{w_pm:.2f} rad/s ({w_pk:.2f} rad/s in u_f at 10 m depth), where "
                   f"|u_g/u_f| = {at[w_pk]}; the fall {at[0.8]} holds at 0.8 rad/s, where "
                   "this sea has little energy. Low and medium gains excite the vehicle and "
                   "only the high gain rejects, as Figs 5.30-5.31 say, once eta 100 is read "
                   "as medium. On the flown drive chain (station-keep: voltage map, motor "
                   "lag) eta 100 amplifies more than its analysis (DRR ~1.40 vs 1.25; ideal "
                   "propulsion ~1.27): `phoenix-hil freqresp station-keep --set "
                   "controller.name=smc --gains 10,100,1000 --analytic`.",
                   id="smc-gains-follow-analysis"))
    low = m["smc_pm_low"]
    out.append(Row("low gain (eta=10) excites the vehicle on the PM sea: DRR >= 1", None,
                   low["drr"], (1.0, INF), "-", "dissertation V.J.4, Figs 5.30-5.31",
                   f"sigma_n/n_max {low['rpm_std_norm']:.3f}", id="smc-pm-low-gain-drr"))
    return out
