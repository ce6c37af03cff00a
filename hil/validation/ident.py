"""Validation rows of issue 14: the chapter-IV identification input and estimates (Table 4.1)
and the chapter-III AR order study (Figs. 3.5-3.7), computed at call time.

Identification: the ``excite`` scenario (still water, the eq. 2.94 hull with the Table 4.1
values as truth, the flown drive chain, the square-wave input) flown in-process
(:func:`hil.excite.fly`: the study's ADV and DVL with vendor noise), identified by
:func:`hil.identify.identify` (stage 2, output error; stage 1 is the chapter-IV Euler
KF/RLS). Bands: Table 4.1's published bounds. AR: the shipped buoy elevation record
(:mod:`hil.arfit`).
"""

from __future__ import annotations

import tempfile
from functools import cache
from pathlib import Path

from hil.validate import Row

SRC4 = "dissertation IV.D, Table 4.1; phoenix-facts sec. 1"
SRC3 = "dissertation III.D, Figs. 3.5-3.7; phoenix-facts sec. 7"


@cache
def _identified() -> dict:
    from hil import excite, ident_data, identify, scenario

    s = scenario.load("excite")
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "flight.csv"
        excite.write_csv(excite.fly(s), path)
        out = identify.identify(ident_data.load(path))
    out.pop("_arrays")
    return out


@cache
def _ar() -> dict:
    from hil import arfit

    return arfit.analyse(arfit.load_series("buoy"), list(range(2, 101)), rls=[])


def _input_rows() -> list[Row]:
    from hil import excite, scenario

    s = scenario.load("excite")
    dt = 1.0 / s.run.control_rate_hz
    n = excite.design_from_spec(s.controller.excite, s.run.control_rate_hz).schedule(
        dt, int(round(s.run.duration_s / dt)))
    f = excite.band_fractions(n, dt)
    return [
        Row("identification input: dominant frequency", None, f["n_peak_hz"],
            excite.DOMINANT, "Hz", SRC4, "periodogram peak of the square-wave input n"),
        Row("identification input: power in 0.02-0.35 Hz", None, f["n_band_fraction"],
            (0.8, 1.0), "", SRC4,
            "the text gives the range only; a square wave keeps ~19 % of its power in odd "
            "harmonics, so 80 % inside the band is the criterion used here"),
    ]


def _param_rows() -> list[Row]:
    from plant.surge import TABLE_4_1

    out = _identified()
    st2, st1 = out["stage2"]["parameters"], out["stage1"]["parameters"]
    sig = out["stage2"]["channel_sigma_mps"]
    nr = out["held_out"]
    rows = []
    nrmse = ", ".join(f"{c} {d['nrmse']:.3f}" for c, d in nr.items())
    sigmas = ", ".join(f"{c} {v * 100:.2f} cm/s" for c, v in sig.items())
    for name in ("alpha", "beta", "gamma", "tau"):
        b = TABLE_4_1[name]
        p = st2[name]
        note = (f"output error on the ADV+DVL samples (residual {sigmas}); own 95 % bounds "
                f"[{p['lower']:.4g}, {p['upper']:.4g}]; held-out NRMSE {nrmse}")
        if not p["in_published_band"]:
            note += (f". MISS by {p['error_pct']:+.2f} %: the published tau band is +/-0.5 %, "
                     "while one 500 s identification with the vendor ADV (1 cm/s at the "
                     "+/-200 cm/s range) and DVL (0.3 cm/s, 2 Hz) noise leaves a statistical "
                     f"sigma of {p['sigma'] / p['estimate'] * 100:.2f} % on tau (noise-free "
                     "the same pipeline is within 0.1 %)"
                     if name == "tau" else f". MISS by {p['error_pct']:+.2f} %")
        rows.append(Row(f"identified {name} (excite run, stage 2)", b.estimate, p["estimate"],
                        (b.lower, b.upper), b.unit, SRC4, note))
    t1 = st1["tau"]
    rows.append(Row("identified tau by the chapter-IV Euler KF/RLS itself (stage 1)",
                    TABLE_4_1["tau"].estimate, t1["estimate"],
                    (TABLE_4_1["tau"].lower, TABLE_4_1["tau"].upper), "s", SRC4,
                    f"MISS by {t1['error_pct']:+.1f} % (alpha {st1['alpha']['error_pct']:+.0f} %): "
                    "Euler at T = 0.125 s misrepresents the fast drag pole (2|alpha||u|T ~ 0.5) "
                    "and the noisy velocity differences sit on both sides of the regression "
                    "(errors in variables); noise-free the same estimator is off by > 5 % "
                    "(test_ident). Kept as published; stage 2 refines it"
                    if not t1["in_published_band"] else "stage 1 inside the band"))
    return rows


def _ar_rows() -> list[Row]:
    r = _ar()
    flat, drop = r["flattens_at_order"], r["order_90pct_of_decrease"]
    return [
        Row("AR innovation variance flattens near order", 8.0, float(drop), (6.0, 10.0), "",
            SRC3, f"order reaching 90 % of the variance decrease over orders 2-100 of the "
                  f"shipped buoy elevation (2.5 Hz Spotter record, not the 1998 Monterey "
                  f"Waverider); within 10 % of the order-100 variance only at order {flat}. "
                  + ("MISS: the curve bends near 4-8 but keeps falling slowly to 14 on this "
                     "record" if not 6 <= drop <= 10 else "")),
        Row("AR spectrum matches the PSD only at high order", 100.0,
            float(r["best_mismatch_order"]), (50.0, 100.0), "", SRC3,
            "order with the smallest mean |log10(S_AR/S_Welch)| over the energetic band; "
            "band: the upper half of the orders fitted ('not until a 100th order')"),
    ]


def rows() -> list[Row]:
    return _input_rows() + _param_rows() + _ar_rows()
