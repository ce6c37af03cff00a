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
    "dcc/dcc-harbor-drr": "8.5 s swell amplified, DRR > 1",
    # drills: the failed-shaft drill on the harbour sea (22 Apr 1999 run 3)
    "drills/failed-shaft-ground-velocity-std": "more water motion than the trial",
    "drills/failed-shaft-drr": "8.5 s swell amplified, DRR > 1",
}
"""Row id -> why it misses (short; the analysis is the row's note)."""
