"""Missions flown in-process on the 6-DOF plant (hil.mission_loop: the firmware's mission
tasks, plant.sixdof): Table D.1's long waypoint run completes with the shortest-turn fix
for both watch circles and, without it, times out on the leg to (100, -85) as at sea; a
two-leg drill across +/-180 shows the long way itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil import mission as M
from hil.mission_loop import fly

DRILL = """\
name = "long-way-drill"
scenario = "auvfest"
reference_deg = 85.0

[defaults]
speed_mps = 0.6
watch_circle_m = 6.0
timeout_s = 200.0

[[leg]]   # bearing -166 (relative): the heading of Table D.1's leg to (140, -90), long
type = "waypoint"  # enough for the heading to settle after the first turn
x_m = -60.0
y_m = -15.0

[[leg]]   # bearing +172.9: the leg to (100, -85), across +/-180
type = "waypoint"
x_m = -100.0
y_m = -10.0
"""


def _turn_on_leg(f, leg: int) -> float:
    """Net change of the TRUE heading (deg, unwrapped) while ``leg`` was flown."""
    h = f.heading_deg[f.leg == leg]
    return float(h[-1] - h[0])


@pytest.mark.slow
@pytest.mark.parametrize("shortest,turn", [(True, -21.1), (False, 360.0 - 21.1)])
def test_long_way_across_180(shortest, turn):
    f = fly(M.parse(DRILL, "drill.toml"), shortest=shortest, duration_s=400.0)
    assert [e["what"] for e in f.events if e["what"] != "started"] == \
        ["arrived", "arrived", "done"]
    assert _turn_on_leg(f, 1) == pytest.approx(turn, abs=12.0)


def _outcomes(f):
    return [(e["leg"], e["what"]) for e in f.events if e["what"] not in ("started", "done")]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["auvfest-1104-12", "auvfest-1104-13"])
def test_table_d1_long_run_completes_with_the_fix(name):
    m = M.load(name)
    f = fly(m, shortest=True)
    assert _outcomes(f) == [(i, "arrived") for i in range(11)]
    radius = m.legs[0].watch_circle_m / 2
    for e in f.events:
        if e["what"] == "arrived":  # the firmware's own test (dead reckoning) ...
            assert e["distance_m"] <= radius
            j = int(np.searchsorted(f.t, e["t_s"]))
            lg = m.legs[e["leg"]]  # ... and the truth, dead-reckoning error included
            assert math.hypot(f.x[j] - lg.x_m, f.y[j] - lg.y_m) < radius + 1.0
    assert math.hypot(f.x[-1], f.y[-1]) < radius + 1.0  # back at (0, 0)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["auvfest-1104-12", "auvfest-1104-13"])
def test_table_d1_long_run_times_out_at_100_85_without_the_fix(name):
    m = M.load(name)
    f = fly(m, shortest=False)
    out = _outcomes(f)
    assert [lg for lg, what in out if what == "timeout"] == [7]  # the leg to (100, -85)
    assert (m.legs[7].x_m, m.legs[7].y_m) == (100.0, -85.0)
    assert all(what == "arrived" for lg, what in out if lg != 7)  # and it came home
    assert _turn_on_leg(f, 7) > 300.0  # it was turning the long way


@pytest.mark.slow
def test_station_leg_holds_the_point_along_the_held_heading():
    """The shipped station mission in still water: the DCC holds the point along the held
    heading (after 30 s on station) and the heading is held on the tunnel thrusters. The
    cross-track is not controlled (the DCC is a surge controller): not asserted."""
    m = M.load("auvfest-station")
    f = fly(m)
    assert [e["what"] for e in f.events if e["what"] != "started"] == \
        ["arrived", "elapsed", "elapsed", "done"]
    on = (f.leg == 1) & (f.t > f.t[f.leg == 1][0] + 30.0)
    along = f.x[on] - m.legs[1].x_m  # heading 000 relative: along = x
    assert abs(np.mean(along)) < 0.1 and np.std(along) < 0.05
    assert np.max(np.abs(f.heading_deg[on] - 85.0)) < 1.0
