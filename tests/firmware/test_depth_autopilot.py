"""The depth autopilot (firmware_sim.tasks.depth): vertical thrusters at low speed, planes
at speed, the signs, the buoyancy feed-forward, saturation, and the mission wiring of the
executive (stages, writers) with it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_sim.bus import Sample
from firmware_sim.task import Tick
from firmware_sim.tasks.depth import DepthTask

DESIGN = {"heave_mass_kg": 724.9, "heave_damping_n_s_m": 0.0, "net_buoyancy_n": 8.9,
          "pitch_inertia_kg_m2": 231.8, "pitch_damping_n_m_s": 3.42,
          "restoring_n_m_rad": 24.75, "plane_n_m_rad_per_mps2": 78.7, "plane_limit_rad": 0.4}


def _inputs(k: int, depth: float, cmd: float, u: float, pitch: float = 0.0):
    def s(v):
        return Sample(v, 2 * (k + 1), k, k * 0.125, True)

    return {"depth_m": s(depth), "compass_pitch_deg": s(pitch), "depth_cmd_m": s(cmd),
            "dvl_vel_body": s(np.array([u, 0.0, 0.0])), "safety_use": s(np.ones(4, bool))}


def test_hover_pushes_down_when_shallow_and_holds_the_buoyancy():
    task = DepthTask(DESIGN)
    shallow = task.iterate(Tick(0, 0.0, 0.125, 0), _inputs(0, 0.5, 1.0, 0.0))
    assert not shallow["depth_on_planes"] and shallow["plane_cmd_rad"] == 0.0
    bow, stern = shallow["vthruster_cmd_v"]
    assert bow > 0 and bow == stern  # both down
    # on depth and at rest: the thrusters hold the 8.9 N buoyancy down, 4.45 N each
    task = DepthTask(DESIGN)
    on = task.iterate(Tick(0, 0.0, 0.125, 0), _inputs(0, 1.0, 1.0, 0.0))
    v = on["vthruster_cmd_v"][0]
    assert 22.25 * v * abs(v) / 24.0 ** 2 == pytest.approx(8.9 / 2, rel=1e-9)
    deep = DepthTask(DESIGN).iterate(Tick(0, 0.0, 0.125, 0), _inputs(0, 3.0, 1.0, 0.0))
    assert deep["vthruster_cmd_v"][0] < 0  # too deep: thrust up


def test_planes_pitch_the_bow_down_when_shallow_at_speed():
    task = DepthTask(DESIGN)
    out = task.iterate(Tick(0, 0.0, 0.125, 0), _inputs(0, 0.0, 2.0, 0.6))
    assert out["depth_on_planes"] and out["vthruster_cmd_v"] == [0.0, 0.0]
    # k_z e + k_i T e (the first tick of the integral), inside the 20 deg limit
    assert out["pitch_cmd_deg"] == pytest.approx(-math.degrees(0.15 * 2.0 + 0.01 * 0.125 * 2))
    assert -0.4 <= out["plane_cmd_rad"] < 0  # bow down
    # far too shallow: the pitch command stops at the limit, the planes at their travel
    far = DepthTask(DESIGN).iterate(Tick(0, 0.0, 0.125, 0), _inputs(0, 0.0, 30.0, 0.6))
    assert far["pitch_cmd_deg"] == pytest.approx(-20.0)
    assert far["plane_cmd_rad"] == pytest.approx(-0.4)


def test_degraded_depth_cell_means_no_depth_control():
    task = DepthTask(DESIGN)
    inp = _inputs(0, 0.5, 1.0, 0.0)
    inp["safety_use"] = Sample(np.array([True, True, True, False]), 2, 0, 0.0, True)
    out = task.iterate(Tick(0, 0.0, 0.125, 0), inp)
    assert out["vthruster_cmd_v"] == [0.0, 0.0] and out["plane_cmd_rad"] == 0.0


def test_mission_wiring_plans_and_fits_the_lockstep_chain():
    """phoenix_config(script=...): the manager before the dcc slot, the autopilots after
    it, the motor task sending the fins; every field has its one writer (plan() checks)."""
    from firmware_sim.computers import plan
    from firmware_sim.phoenix import phoenix_config
    from firmware_sim.tasks.serial_sensor import LINK_NAMES
    from hil import scenario
    from hil.firmware_params import dcc_params, motor_maps
    from hil.heading_hold import mission_params
    from hil.mission import load

    s = scenario.load("auvfest")
    heading, script = mission_params(s, load("auvfest-1104-12"))
    cfg = phoenix_config(mode="lockstep", ports={n: f"/dev/null/{n}" for n in LINK_NAMES},
                         dcc=dcc_params(s), motor={"maps": motor_maps(s)}, heading=heading,
                         script=script)
    p = plan(cfg)
    st = {t.name: t.stage for t in p.tasks}
    assert st["navigation"] < st["heading_mission"] < st["dcc"]
    assert st["heading_mission"] < st["heading"] < st["motor"]
    assert st["heading_mission"] < st["depth"] < st["motor"]
    motor = p.task("motor")
    assert motor.params["fins"] and "rudder_cmd_rad" in motor.consumes
    assert p.task("navigation").cls.endswith("MissionNavigationTask")
    assert p.task("dcc").cls.endswith("MissionDccTask")
