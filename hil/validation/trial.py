"""Validation rows of the Monterey Harbor sea trials (Table 8.1, 1999): held-out predictions
of the one harbour sea fitted to run 3 of 22 Apr 1999 (scenario ``harbor``, :mod:`hil.harbour`),
never refitted.

Every Table 8.1 run is flown in-process (:func:`hil.harbour.predict`: the DCC on the
simulated asynchronous sensors, the flown motor chain) at its gain label's eta
(:data:`hil.table81.ETA_OF_GAIN`) on the same fitted sea, for :data:`SEEDS`, and its
published DRR and sigma_n/n_max are compared with the seed means:

* DRR within +/- :data:`DRR_TOL`, sigma_n/n_max within a factor :data:`SN_FACTOR`;
* the 4/2/99 runs are 4 min long (statistics after the scenario's 60 s settle); runs 4 and
  5 print sigma_n/n_max 2.96 and 3.08 - a normalised std above 1 is a propeller beyond
  n_max all the time, so their unit is unclear: DRR only;
* 4/22/99 run 3 flies the starboard shaft stopped from 50 s (its water-velocity std and
  position / ground-velocity ratio were the fit's targets; its DRR, position and
  ground-velocity std and sigma_n/n_max were not);
* the 5/25/99 runs ("ADV noise problem") fly the ADV at :data:`ADV_NOISE_FACTOR` x its vendor
  noise, the setting the adv-noise drill flies (``adv_noise:factor=10``), with the final
  R_ADV = 100.

The failed-shaft rows come from the failed-shaft drill through the full stack (lockstep:
plant process, device bridge, executive) on ``harbor``. Where a prediction misses, the
row's note says by how much and why (``validate -v``).
"""

from __future__ import annotations

from functools import cache
from typing import Any

from hil import harbour
from hil.scenario import load
from hil.table81 import (
    RUN_3,
    RUN_3_GROUND_VELOCITY_STD_MPS,
    RUN_3_POSITION_STD_M,
    SOURCE,
    TABLE_8_1,
    TrialRun,
)
from hil.validate import Row, row_near, row_within

SCENARIO = harbour.SCENARIO
SEEDS = tuple(range(101, 109))
"""Seeds of the predictions (8 per condition; disjoint from the fit's)."""
ADV_NOISE_FACTOR = 10.0
"""Excess ADV noise of the 5/25/99 runs: the adv-noise drill's factor."""
DRR_TOL = 0.15
SN_FACTOR = 2.0
SRC_RUN3 = "dissertation Table 8.1 (4/22/99, run 3), chapter VIII.A; phoenix-facts sec. 4"

SWELL_CONTRAST = {"sea.hs_m": 0.25, "sea.tp_s": 8.5}
"""The contrast of the sigma_n notes: run 3 flown on an 8.5 s swell (the open-bay buoy
record's period) of the height that gives about the trial's propeller activity."""

Condition = tuple[float, bool, bool]
"""(minutes, excess ADV noise, single shaft)."""


def condition(run: TrialRun) -> Condition:
    return (run.minutes, run.adv_noise, run.single_shaft)


def flown(cond: Condition) -> str:
    minutes, noise, single = cond
    return (f"{SCENARIO}, {minutes:g} min, " + ("starboard shaft stopped from 50 s"
            if single else "both shafts") + (f", ADV noise x{ADV_NOISE_FACTOR:g}" if noise
                                             else ", vendor sensor noise")
            + f", {len(SEEDS)} seeds")


@cache
def predictions() -> dict[Condition, dict[float, dict[str, Any]]]:
    """Per flown condition (the Table 8.1 runs', plus 10 min on both shafts with vendor
    noise: the sweep's), eta -> the seed-mean point of :func:`hil.harbour.predict`; the
    free-drift point under key 0."""
    etas: dict[Condition, set[float]] = {(10.0, False, False): {100.0}}
    for r in TABLE_8_1:
        etas.setdefault(condition(r), set()).add(r.eta)
    out = {}
    for cond, es in etas.items():
        minutes, noise, single = cond
        ov: dict[str, Any] = {"run.duration_s": 60.0 * minutes}
        if noise:
            ov["sensors.excess_noise"] = ADV_NOISE_FACTOR
        s = load(SCENARIO, ov)
        pts = harbour.predict(s, sorted(es), SEEDS, failed_shaft=single)
        out[cond] = {0.0: pts[0], **{p["eta"]: p for p in pts[1:]}}
    return out


def _run3() -> dict[str, Any]:
    """The simulated run 3 (one shaft, eta 100, 10 min) that the notes compare against."""
    return predictions()[condition(RUN_3)][RUN_3.eta]


def _drr_why(run: TrialRun, p: dict[str, Any]) -> str:
    r3 = _run3()
    if p["drr"] > run.drr:
        return "the simulated DCC follows the fitted long-period water motion more than the " \
               "vehicle did"
    why = (f"with the water-velocity std and the position / ground-velocity ratio of run 3 "
           f"matched, the simulated vehicle moves less than the flown one at the same water "
           f"motion (run 3 simulated: position std {100 * r3['position_std_m']:.1f} cm, "
           f"ground-velocity std {100 * r3['ground_velocity_std_mps']:.2f} cm/s, published "
           f"{100 * RUN_3_POSITION_STD_M:.1f} cm, {100 * RUN_3_GROUND_VELOCITY_STD_MPS:.1f} "
           f"cm/s): the reconstructed loop rejects the ~55 s water motion harder than the "
           f"flown one did")
    if run.short:
        why += ("; and a 4 min run holds ~3 periods of that motion (the seed sd above is the "
                "scatter this gives; the text itself says the short runs 'would move closer "
                "to the curve' if extended)")
    if "physically disturbed" in run.comment:
        why += "; this run was also disturbed by something other than the water (the text)"
    return why


@cache
def _swell() -> dict[str, Any]:
    """Run 3 (one shaft, eta 100) on :data:`SWELL_CONTRAST` instead of the fitted sea."""
    s = load(SCENARIO, SWELL_CONTRAST)
    p = harbour.predict(s, [RUN_3.eta], SEEDS, failed_shaft=True)[1]
    p["ratio_s"] = p["position_std_m"] / p["ground_velocity_std_mps"]
    return p


def _sn_why(p: dict[str, Any], pub: float) -> str:
    if p["input"] > pub:
        return "the simulated propellers move more than the trial's"
    sw = _swell()
    sim = [q["input"] for pts in predictions().values() for e, q in pts.items() if e > 0]
    ratios = [r.rpm_std_norm / predictions()[condition(r)][r.eta]["input"]
              for r in TABLE_8_1 if r.rpm_std_norm is not None]
    return ("the simulated propellers follow the fitted 2.7 cm/s, ~55 s water motion and the "
            "simulated sensor noise (x10 ADV noise on 5/25/99 changes sigma_n little behind "
            f"R_ADV = 100), so sigma_n/n_max stays {min(sim):.3f}-{max(sim):.3f} at every "
            "gain and condition, in the published order (rising with the gain) but "
            f"{min(ratios):.1f}-{max(ratios):.1f}x below the table. A sea "
            "giving the trial's activity contradicts run 3's own water statistics: "
            f"{100 * sw['fluid_velocity_std_mps']:.1f} cm/s of 8.5 s swell (Hs "
            f"{SWELL_CONTRAST['sea.hs_m']:g} m) gives run 3 sigma_n/n_max {sw['input']:.3f} "
            f"but DRR {sw['drr']:.2f} and position / ground-velocity {sw['ratio_s']:.1f} s "
            "instead of 0.55 and 6.4 s. Unmodelled propeller "
            "activity of the flown vehicle (or a different normalisation of the published "
            "sigma_n) is the likely cause; the fitted sea is not changed to rescue it")


def _run_rows(run: TrialRun) -> list[Row]:
    cond = condition(run)
    p = predictions()[cond][run.eta]
    ctx = (f"{flown(cond)}, eta {run.eta:g}: simulated DRR {p['drr']:.3f} +/- "
           f"{p['drr_sd']:.3f}, sigma_n/n_max {p['input']:.3f} +/- {p['input_sd']:.3f} "
           f"(seed sd)")
    name = f"Table 8.1 {run.label} ({run.comment}, {run.minutes:g} min)"
    drr = row_near(f"{name}: DRR", run.drr, p["drr"], DRR_TOL, unit="", source=SOURCE,
                   note=ctx)
    rows = [drr]
    if not drr.ok:
        off = abs(p["drr"] - run.drr) - DRR_TOL
        rows[0] = Row(drr.claim, drr.seed, drr.reproduced, drr.band, drr.unit, drr.source,
                      f"{ctx}. MISS by {off:.3f} beyond the band: {_drr_why(run, p)}")
    if run.rpm_std_norm is None:
        rows[0] = Row(rows[0].claim, rows[0].seed, rows[0].reproduced, rows[0].band, "",
                      SOURCE, rows[0].note + f"; DRR only: the published sigma_n/n_max "
                      f"{run.published_sn_text} exceeds 1 (a propeller beyond n_max all the "
                      "time), its unit is unclear")
        return rows
    pub = run.rpm_std_norm
    band = (pub / SN_FACTOR, pub * SN_FACTOR)
    sn = Row(f"{name}: sigma_n/n_max", pub, p["input"], band, "", SOURCE, ctx)
    if not sn.ok:
        ratio = p["input"] / pub
        sn = Row(sn.claim, sn.seed, sn.reproduced, sn.band, "", SOURCE,
                 f"{ctx}. MISS: {ratio:.2f} x the published value (band x1/{SN_FACTOR:g}.."
                 f"x{SN_FACTOR:g}): {_sn_why(p, pub)}")
    rows.append(sn)
    return rows


@cache
def _drill():
    from hil.drills import run_drill

    return run_drill("failed-shaft", scenario=SCENARIO)


def _failed_shaft_rows() -> list[Row]:
    """Run 3 through the full stack (the failed-shaft drill on ``harbor``); bands: DRR below
    the drill's 0.8, position std, ground-velocity std and sigma_n/n_max within +/- 50 %
    of the trial."""
    r = _drill()
    m = r.measured
    ctx = f"failed-shaft drill, {r.mode}, {SCENARIO}, seed 1"
    out = [
        row_within("failed shaft: position std (one shaft from 50 s)",
                   100 * RUN_3_POSITION_STD_M, 100 * m["position_std_m"], 0.5, unit="cm",
                   source=SRC_RUN3, note=ctx),
        row_within("failed shaft: ground-velocity std", 100 * RUN_3_GROUND_VELOCITY_STD_MPS,
                   100 * m["ground_velocity_std_mps"], 0.5, unit="cm/s", source=SRC_RUN3,
                   note=ctx),
        Row("failed shaft: DRR", RUN_3.drr, m["drr"], (0.0, 0.8), "", SRC_RUN3, ctx),
        row_within("failed shaft: sigma_n/n_max", RUN_3.rpm_std_norm, m["rpm_std_norm"], 0.5,
                   source=SRC_RUN3, note=ctx),
    ]
    for i, r in enumerate(out):
        if not r.ok:
            why = (_sn_why({"input": m["rpm_std_norm"]}, RUN_3.rpm_std_norm)
                   if "sigma_n" in r.claim else _drr_why(RUN_3, {"drr": m["drr"]}))
            out[i] = Row(r.claim, r.seed, r.reproduced, r.band, r.unit, r.source,
                         f"{ctx}. MISS ({r.reproduced:.3g} vs {r.seed:.3g} {r.unit}): {why}")
    return out


def rows() -> list[Row]:
    """Every Table 8.1 run's rows, the harbour high-gain DRR < 1 row and the failed-shaft
    drill's rows, computed at call time."""
    out: list[Row] = []
    for run in TABLE_8_1:
        out.extend(_run_rows(run))
    p = predictions()[(10.0, False, False)][100.0]
    out.append(Row("harbor, high gain (eta 100), both shafts, 10 min: DRR < 1", None, p["drr"],
                   (0.0, 1.0), "", SOURCE, f"{flown((10.0, False, False))}; sigma_n/n_max "
                   f"{p['input']:.3f}"))
    out.extend(_failed_shaft_rows())
    return out
