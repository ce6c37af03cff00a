"""Table D.1's long waypoint run through the full HIL stack (lockstep): the plant process
with the 6-DOF vehicle (scenario auvfest, vehicle.model = 6dof), the instrument emulators
on ptys, the executive with the mission manager, dead reckoning, sliding-mode heading and
depth autopilots, FIN_CMD/VTHRUSTER_CMD on CAN. With the shortest-turn fix it completes;
without it the leg to (100, -85) times out, as run 1104_12/13 did at sea, and the vehicle
still comes home."""

from __future__ import annotations

import dataclasses

import pytest

from hil import mission as M
from hil.runner import RunConfig, run

pytestmark = [pytest.mark.slow, pytest.mark.timeout(2400)]


def _fly(name: str, shortest: bool, tmp_path) -> dict:
    m = dataclasses.replace(M.load(name), shortest_turn=shortest)
    # step_timeout_s: the plant's first 6-DOF step may compile its numba kernel (cold cache)
    summary = run(RunConfig(scenario=m.scenario, mission=m, out_dir=tmp_path,
                            step_timeout_s=30.0, overrides={"run.duration_s": m.run_duration_s(),
                                       "run.settle_s": 0.0}))
    assert summary["exit_code"] == 0, summary["exit_reason"]
    assert (tmp_path / "track.png").stat().st_size > 10_000
    return summary["mission"]


@pytest.mark.parametrize("name", ["auvfest-1104-12", "auvfest-1104-13"])
def test_long_waypoint_run_completes_with_the_fix(name, tmp_path):
    m = _fly(name, True, tmp_path)
    radius = M.load(name).legs[0].watch_circle_m / 2
    assert m["completed"] and m["arrived"] == 11 and m["timed_out"] == []
    for leg in m["legs"]:
        assert leg["nav_distance_m"] <= radius  # the firmware's arrival test ...
        assert leg["true_distance_m"] < radius + 1.0  # ... and the plant's truth


@pytest.mark.parametrize("name", ["auvfest-1104-12", "auvfest-1104-13"])
def test_long_waypoint_run_times_out_at_100_85_without_the_fix(name, tmp_path):
    m = _fly(name, False, tmp_path)
    assert m["timed_out"] == [7] and m["legs"][7]["target"] == [100.0, -85.0]
    assert [r["outcome"] for r in m["legs"][8:]] == ["arrived"] * 3  # and came home
