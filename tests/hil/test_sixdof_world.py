"""``vehicle.model``: the one selection of the 6-DOF plant (hil.plant_world)."""

from __future__ import annotations

import pytest

from hil.plant_world import world_from_scenario
from hil.scenario import load


def test_surge_is_the_default_and_6dof_selects_the_sixdof_world():
    over = {"sea.kind": "none", "heading.yaw": True}
    surge = world_from_scenario(load("station-keep", over))
    assert load("station-keep").vehicle.model == "surge"
    assert surge.sixdof is None and surge.yaw is not None
    six = world_from_scenario(load("station-keep", {**over, "vehicle.model": "6dof"}))
    assert six.sixdof is not None and six.yaw is None  # the 6-DOF model has its own yaw
    assert six.sixdof.vehicle == six.params == surge.params  # one hull, one set of shafts
    assert six.initial_state == surge.initial_state


def test_unknown_vehicle_model_is_named():
    with pytest.raises(ValueError, match=r"vehicle\.model: unknown '3dof'; known: surge, 6dof"):
        load("station-keep", {"vehicle.model": "3dof"})
