"""The documented known deviations of ``phoenix-hil validate``: the rows whose reproduced
value lies outside its published band, by row id (``GROUP/NAME``, :func:`hil.validate.collect`),
each with a one-line reason. The full analysis, with the numbers of the run, is the row's
own ``note`` (``phoenix-hil validate -v``).

``tests/test_validate_known.py`` runs the whole table and asserts that the rows outside
their bands are exactly these, each with a non-empty note: a new miss (a regression) and a
row back in band (a fix) both fail until this list is brought up to date. One entry per
line; keep them grouped by module.
"""

from __future__ import annotations

KNOWN: dict[str, str] = {
    # dcc: chapters V, VI, VIII on the in-process study
    "dcc/smc-stated-position-std": "PM sea at 25 m: u_f std 0.8 cm/s",
    "dcc/smc-over-lqr-ar-rpm-std": "LQR weights lost; LQR+AR gentler",
    "dcc/dcc-harbor-drr": "open-sea 8.5 s swell amplified, DRR > 1",
    # ident: chapter IV / III identification (issue 14)
    "ident/identified-tau-by-the-chapter-iv-euler-kf-rls-itself-stage-1":
        "Euler at T = 0.125 s, errors in variables",
    "ident/ar-innovation-variance-flattens-near-order": "bends at 4-8, 90 % only at 14",
    # trial: Table 8.1 predicted by the one harbor sea fitted to run 3 (never refitted)
    "trial/failed-shaft-sigma-n-n-max": "propeller activity 2.5-8x below the trial's",
    "trial/table-8-1-4-2-99-run-5-high-gain-short-run-vehicle-physically-disturbed-4-min-drr":
        "loop rejects the ~55 s motion harder; run disturbed",
    "trial/table-8-1-4-2-99-run-6-high-gain-short-run-4-min-drr":
        "loop rejects the ~55 s motion harder; 4 min",
    "trial/table-8-1-4-2-99-run-6-high-gain-short-run-4-min-sigma-n-n-max":
        "propeller activity 2.5-8x below the trial's",
    "trial/table-8-1-4-2-99-run-8-high-gain-short-run-4-min-drr":
        "loop rejects the ~55 s motion harder; 4 min",
    "trial/table-8-1-4-2-99-run-8-high-gain-short-run-4-min-sigma-n-n-max":
        "propeller activity 2.5-8x below the trial's",
    "trial/table-8-1-4-22-99-run-3-high-gain-single-shaft-10-min-drr":
        "loop rejects the ~55 s motion harder (0.36 vs 0.55)",
    "trial/table-8-1-4-22-99-run-3-high-gain-single-shaft-10-min-sigma-n-n-max":
        "propeller activity 2.5-8x below the trial's",
    "trial/table-8-1-5-25-99-run-6-medium-high-gain-adv-noise-problem-10-min-sigma-n-n-max":
        "propeller activity 2.5-8x below the trial's",
    "trial/table-8-1-5-25-99-run-8-medium-low-gain-adv-noise-problem-10-min-sigma-n-n-max":
        "propeller activity 2.5-8x below the trial's",
    "trial/table-8-1-5-25-99-run-9-low-gain-adv-noise-problem-10-min-sigma-n-n-max":
        "propeller activity 2.5-8x below the trial's",
    "trial/table-8-1-5-25-99-run-11-medium-high-gain-adv-noise-problem-10-min-sigma-n-n-max":
        "propeller activity 2.5-8x below the trial's",
    "trial/table-8-1-5-25-99-run-12-medium-low-gain-adv-noise-problem-10-min-sigma-n-n-max":
        "propeller activity 2.5-8x below the trial's",
}
"""Row id -> why it misses (short; the analysis is the row's note)."""
