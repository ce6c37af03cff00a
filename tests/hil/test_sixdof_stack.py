"""The full HIL stack (lockstep) with the 6-DOF plant (vehicle.model = "6dof"): station
keeping with waves ahead and abeam completes, the surge position std stays within the
surge plant's band for the same sea and seed, and the firmware's tunnel-thruster heading
hold keeps the heading.

The hull is the neutrally buoyant eq2.94 one: the firmware here has no depth autopilot
(the flown 2 lb buoyant hull rises without one), and the same hull flies the surge plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.runner import HilRun, RunConfig

DURATION_S, SETTLE_S = 180.0, 40.0
HEADING_BOUND_DEG = 3.0
"""Heading held within +/-3 deg of the command after the settle (stated bound)."""
STD_BAND = 0.25
"""The 6-DOF surge position std within 25 % of the surge plant's (same sea, seed)."""


def _run(tmp_path, model: str, wave_from_deg: float):
    over = {"run.duration_s": DURATION_S, "run.settle_s": SETTLE_S, "vehicle.model": model,
            "vehicle.hull": "eq2.94", "heading.yaw": True,
            "sea.direction_from_deg": wave_from_deg}
    run = HilRun(RunConfig(overrides=over, out_dir=tmp_path / f"{model}-{wave_from_deg:g}",
                           plot=False, step_timeout_s=30.0))  # a loaded CI host's slow step
    summary = run.run()
    assert summary["exit_reason"] == "end of run", (model, summary["exit_reason"],
                                                    summary.get("stderr_tail"))
    steps = sorted(run.series.heading)
    th = np.array([run.series.heading[k] for k in steps], float)
    keep = th[:, 0] >= SETTLE_S
    err = (th[keep, 1] - 0.0 + 180.0) % 360.0 - 180.0  # station-keep holds 0 deg true
    return summary, err


@pytest.mark.slow
@pytest.mark.timeout(1800)
@pytest.mark.parametrize("wave_from_deg", [0.0, 90.0], ids=["ahead", "abeam"])
def test_sixdof_station_keeping_holds_position_and_heading(tmp_path, wave_from_deg):
    six, err = _run(tmp_path, "6dof", wave_from_deg)
    surge, _ = _run(tmp_path, "surge", wave_from_deg)
    for s in (six, surge):
        assert s["ticks"] == round(DURATION_S * 8)
    assert math.isfinite(six["position_std_m"]) and six["position_std_m"] > 0.0
    assert abs(six["position_std_m"] - surge["position_std_m"]) <= \
        STD_BAND * surge["position_std_m"], (six["position_std_m"], surge["position_std_m"])
    assert np.max(np.abs(err)) < HEADING_BOUND_DEG, np.max(np.abs(err))
