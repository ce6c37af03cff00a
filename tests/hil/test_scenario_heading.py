"""Scenario ``[heading]``: the heading-hold scenario, bad keys named, and the parameters the
plant (World.yaw) and the firmware (phoenix_config heading=) get from it."""

from __future__ import annotations

import pytest

from hil.heading_hold import heading_params
from hil.scenario import load
from hil.world import plant_yaw_params
from plant import yaw


def test_heading_hold_scenario() -> None:
    s = load("heading-hold")
    assert s.heading.yaw and s.vehicle.heading_deg == 350.0
    assert s.heading.schedule(s.vehicle.heading_deg) == [(0.0, 350.0), (20.0, 10.0)]
    hp = heading_params(s)
    assert hp["schedule"] == [[0.0, 350.0], [20.0, 10.0]] and hp["offset_sign"] == -1
    p = yaw.thrusters()
    assert hp["design"] == {"inertia_kg_m2": p.inertia_kg_m2, "damping_n_m_s": p.damping_n_m_s}
    assert hp["thrusters"]["arms_m"] == [abs(x) for x in p.thruster_x_m]
    assert plant_yaw_params(s) == p


def test_yaw_off_by_default_wires_nothing() -> None:
    s = load("station-keep")
    assert not s.heading.yaw and heading_params(s) is None and plant_yaw_params(s) is None
    assert s.heading.schedule(12.0) == [(0.0, 12.0)]  # an empty schedule holds the start


def test_world_gets_yaw_only_when_asked() -> None:
    from hil.world import world_from_scenario

    over = {"sea.kind": "none"}
    assert world_from_scenario(load("station-keep", over)).yaw is None
    assert world_from_scenario(load("heading-hold", over)).yaw == yaw.thrusters()


@pytest.mark.parametrize("key,value,match", [
    ("heading.offset_sign", 0, "heading.offset_sign"),
    ("heading.schedule_deg", [1.0], "heading.schedule_deg"),
    ("heading.schedule_t_s", [20.0, 0.0], "heading.schedule_t_s: times must increase"),
    ("heading.wn_rad_s", 0.0, "heading.wn_rad_s"),
    ("heading.autopilot", "nocolon", "heading.autopilot"),
    ("heading.kp", 1.0, "unknown field 'kp'"),
])
def test_bad_heading_keys_are_named(key, value, match) -> None:
    with pytest.raises(ValueError, match=match):
        load("heading-hold", {key: value})
