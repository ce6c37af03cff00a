"""Validation rows of the failed-shaft drill against the 22 Apr 1999 sea trial (Table 8.1,
run 3 of 4/22/99: the starboard shaft stopped about 50 s into a 10 min station keep; position
std 9.6 cm, ground-velocity std 1.5 cm/s, DRR 0.5508, sigma_n/n_max 0.108;
phoenix-facts sec. 4). Every value is computed at call time by the failed-shaft drill
(:mod:`hil.drills.stack`: the full stack in lockstep, the plant process stops the shaft; its
``mode`` is in the notes) flown in the trial's environment, the ``harbor-buoy`` scenario:
the Monterey harbour swell reconstructed from the real buoy record scaled to Hs 0.2 m (the
text gives no wave height for the trial; the scaling is that scenario's stated assumption).
The drill itself (``phoenix-hil drills failed-shaft``) flies the default station-keep sea.

Bands: position std within the drill's hold criterion [0, 15 cm]; DRR below the issue's 0.8;
ground-velocity std and sigma_n/n_max within +/-50 % of the trial.
"""

from __future__ import annotations

from functools import cache

from hil.validate import Row, row_within

SRC = "dissertation Table 8.1 (4/22/99, run 3); phoenix-facts sec. 4"
SCENARIO = "harbor-buoy"
"""The trial's harbour sea (the real buoy record, scaled)."""


@cache
def _drill():
    from hil.drills import run_drill

    return run_drill("failed-shaft", scenario=SCENARIO)


def rows() -> list[Row]:
    r = _drill()
    m = r.measured
    ctx = f"{r.mode}; {SCENARIO}"
    drr_note = ctx + ("; this reconstruction's DCC gives DRR > 1 on the healthy run too "
                      "(validate --only dcc: the published gain labels read as the SMC's "
                      "switching gain give a surface rate of ~1.2 /s, too slow to reject the "
                      "swell): the band is missed by the controller model, not by the "
                      "failure") if m["drr"] >= 0.8 else ctx
    return [
        Row("failed shaft: position std (one shaft from 50 s)", 9.6,
            100 * m["position_std_m"], (0.0, 15.0), "cm", SRC, ctx),
        row_within("failed shaft: ground-velocity std", 1.5,
                   100 * m["ground_velocity_std_mps"], 0.5, unit="cm/s", source=SRC,
                   note=ctx + "; the reconstructed harbour sea carries more water motion "
                   "than the trial's (its Hs 0.2 m is an assumption) and the DCC amplifies "
                   "it (DRR > 1, next row)"),
        Row("failed shaft: DRR", 0.5508, m["drr"], (0.0, 0.8), "", SRC, drr_note),
        row_within("failed shaft: sigma_n/n_max", 0.108, m["rpm_std_norm"], 0.5, unit="",
                   source=SRC, note=ctx),
    ]
