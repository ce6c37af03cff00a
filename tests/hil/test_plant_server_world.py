"""The plant process's physics equals the in-process study's plant for one scenario/seed."""

from __future__ import annotations

import numpy as np
import pytest

from hil.scenario import load
from hil.study.plant import MotorPlant
from hil.world import current_ned, disturbance_for_seeds, world_from_scenario
from plant import vehicle
from plant.server import PlantCore


@pytest.mark.parametrize("name", ["station-keep", "chapter5-sine", "harbor-buoy", "harbor"])
def test_plant_core_tracks_the_study_plant(name):
    s = load(name).with_overrides({"run.duration_s": 60.0, "run.settle_s": 10.0})
    dt = 1.0 / s.run.control_rate_hz
    n_ticks = int(round(s.run.duration_s / dt))
    sub = s.run.plant_substeps
    dist = disturbance_for_seeds(s, [s.run.seed], dt, n_ticks, 2 * sub)
    world = world_from_scenario(s)
    core = PlantCore(world, dt, sub)
    ref = MotorPlant(s, sub)
    y = np.array(world.initial_state)[None, :]
    rng = np.random.default_rng(5)  # an arbitrary but fixed voltage programme
    volts = 6.0 + 3.0 * rng.standard_normal((n_ticks, 2))
    xs, us = [], []
    for k in range(n_ticks):
        core_u_f = core.truth()["u_f"]
        us.append((core_u_f, float(dist.u[0, 2 * sub * k])))
        core.advance(volts[k])
        y = vehicle.step(y, volts[k][None, :], k * dt, dt, dist, ref.vp, substeps=sub)
        xs.append((core.state.copy(), y[0].copy()))
    us = np.array(us)
    a = np.array([x[0] for x in xs])
    b = np.array([x[1] for x in xs])
    # the same sea for the seed: u_f at the ticks agrees to the float32 kernel's precision
    np.testing.assert_allclose(us[:, 0], us[:, 1], atol=1e-6)
    assert np.std(us[:, 0]) > 1e-3  # a real sea, not still water
    # 60 s of the same voltages: positions within 1 mm, shaft speeds within 1e-6 rev/s
    assert np.max(np.abs(a[:, vehicle.X] - b[:, vehicle.X])) < 1e-3
    np.testing.assert_allclose(a[:, vehicle.N_PORT:], b[:, vehicle.N_PORT:], atol=1e-6)
    assert np.linalg.norm(current_ned(s)) == pytest.approx(s.current.speed_mps)
