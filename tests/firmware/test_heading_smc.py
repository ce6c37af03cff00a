"""The sliding-mode heading law (Healey & Lienard 1993) of firmware_sim.control.heading and
the mission form of the heading task: shortest turn across 0/360 (and the sea-trial long
way when switched off), saturation, the sliding surface's sign, convergence on the design
model, rudders at speed and tunnel thrusters at low speed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_sim.bus import Sample
from firmware_sim.control import heading as ap
from firmware_sim.task import Tick
from firmware_sim.tasks.heading import HeadingTask

I_Z, D_R = 73.84, 2.61  # the hovering design model of hil.heading_hold (plant.yaw)
GAINS = ap.SlidingGains(lam=0.3, eta=0.05, phi=0.1, inertia=I_Z, damping=D_R, limit=26.0)


@pytest.mark.parametrize("cmd,head,turn", [(10.0, 350.0, 20.0), (350.0, 10.0, -20.0),
                                           (0.0, 359.0, 1.0), (359.0, 0.0, -1.0),
                                           (181.0, 0.0, -179.0), (170.0, -170.0, -20.0)])
def test_shortest_turn_across_north_and_south(cmd, head, turn):
    out = ap.sliding_step(cmd, head, 0.0, GAINS)
    assert out.error_deg == pytest.approx(turn)
    assert math.copysign(1.0, out.output) == math.copysign(1.0, turn)


def test_switched_off_it_turns_the_long_way_across_180():
    # Table D.1: heading -166 (leg to (140, -90)), command +172.9 (to (100, -85))
    short = ap.sliding_step(172.9, -166.0, 0.0, GAINS, shortest=True)
    long = ap.sliding_step(172.9, -166.0, 0.0, GAINS, shortest=False)
    assert short.error_deg == pytest.approx(-21.1) and short.output < 0  # to port
    assert long.error_deg == pytest.approx(338.9) and long.output > 0  # starboard, long way
    # relative to the reference the crossing moves with it: 85 + (-166) and 85 + 172.9 true
    rel = ap.sliding_step((85 + 172.9) % 360, (85 - 166.0) % 360, 0.0, GAINS,
                          shortest=False, reference_deg=85.0)
    assert rel.error_deg == pytest.approx(338.9)
    # across north (relative 0) nothing changes: -10 -> +10 is +20 either way
    assert ap.sliding_step(10.0, -10.0, 0.0, GAINS, shortest=False).error_deg == \
        pytest.approx(20.0)


def test_sliding_surface_sign_and_boundary_layer_value():
    """sigma = r + lam e with e = psi - psi_c: heading to port of the command (e < 0) and
    at rest -> sigma < 0 -> a starboard (positive) output; inside the layer the law is
    (d r - I (lam r + eta sigma/phi)) / b, worked out here by hand."""
    e_deg, r_deg = 5.0, 0.2  # command 5 deg to starboard, turning slowly to starboard
    out = ap.sliding_step(e_deg, 0.0, r_deg, GAINS)
    e, r = -math.radians(e_deg), math.radians(r_deg)
    sigma = r + 0.3 * e
    assert out.sigma == pytest.approx(sigma) and sigma < 0
    expect = (D_R * r - I_Z * (0.3 * r + 0.05 * sigma / 0.1)) / 1.0
    assert abs(sigma) < 0.1 and out.output == pytest.approx(expect) and not out.saturated
    assert out.output > 0
    # the same state mirrored: the output changes sign, nothing else
    mirror = ap.sliding_step(-e_deg, 0.0, -r_deg, GAINS)
    assert mirror.output == pytest.approx(-out.output) and mirror.sigma == pytest.approx(-sigma)


def test_saturation_at_the_limit_and_reported():
    weak = ap.SlidingGains(0.3, 0.05, 0.1, I_Z, D_R, limit=5.0)  # e.g. a degraded thruster
    big = ap.sliding_step(90.0, 0.0, 0.0, weak)  # sigma = -0.47 rad/s: outside the layer
    raw = I_Z * 0.05  # (d r - I (lam r + eta sat)) with r = 0, sat = -1
    assert raw < weak.limit  # the switching term alone is inside the limit ...
    assert not big.saturated and big.output == pytest.approx(raw)
    fast = ap.sliding_step(90.0, 0.0, -20.0, weak)  # ... braking a fast wrong turn is not
    r = math.radians(-20.0)
    want = D_R * r - I_Z * (0.3 * r - 0.05)
    assert want > weak.limit
    assert fast.saturated and fast.output == pytest.approx(weak.limit)
    # the rudders at 0.61 m/s (b = 15.9 N m/rad, plant.yaw): the same demand is 0.66 rad
    rudder = ap.sliding_step(90.0, 0.0, -20.0, ap.SlidingGains(0.3, 0.05, 0.1, I_Z, D_R, 0.4),
                             effectiveness=15.9)
    assert want / 15.9 > 0.4 and rudder.saturated and rudder.output == pytest.approx(0.4)
    mirror = ap.sliding_step(-90.0, 0.0, 20.0, ap.SlidingGains(0.3, 0.05, 0.1, I_Z, D_R, 0.4),
                             effectiveness=15.9)
    assert mirror.saturated and mirror.output == pytest.approx(-0.4)


def test_converges_on_the_design_model_and_reaches_the_layer_in_time():
    """Closed loop on I r' + d r = N (8 Hz, moment held): sigma reaches the boundary layer
    within |sigma0|/eta (+ one tick), the heading settles to the command."""
    psi, r, dt = 0.0, 0.0, ap.CONTROL_PERIOD_S
    cmd = 60.0
    sigma0 = abs(0.3 * math.radians(-cmd))
    reached = None
    for k in range(int(60 / dt)):
        out = ap.sliding_step(cmd, math.degrees(psi) % 360, math.degrees(r), GAINS)
        if reached is None and abs(out.sigma) <= GAINS.phi:
            reached = k * dt
        for _ in range(10):  # the plant: 10 Euler substeps
            r += dt / 10 * (out.output - D_R * r) / I_Z
            psi += dt / 10 * r
    assert reached is not None and reached <= (sigma0 - GAINS.phi) / GAINS.eta + dt
    assert math.degrees(psi) == pytest.approx(cmd, abs=0.5)


def _task(**kw) -> HeadingTask:
    return HeadingTask({"inertia_kg_m2": I_Z, "damping_n_m_s": D_R}, law="smc",
                       rudder={"moment_n_m_rad_per_mps2": 42.9, "limit_rad": 0.4,
                               "damping_ur": 47.8}, **kw)


def _inputs(k: int, heading: float, cmd: float, u: float) -> dict[str, Sample]:
    def s(v):
        return Sample(v, 2 * (k + 1), k, k * 0.125, True)

    return {"compass_heading_deg": s(heading), "heading_cmd_deg": s(cmd),
            "safety_use": s(np.array([True, True, True, True])),
            "dvl_vel_body": s(np.array([u, 0.0, 0.0]))}


def test_task_uses_rudders_at_speed_and_thrusters_at_low_speed():
    task = _task()
    slow = task.iterate(Tick(0, 0.0, 0.125, 0), _inputs(0, 350.0, 10.0, 0.1))
    assert not slow["heading_on_rudders"] and slow["rudder_cmd_rad"] == 0.0
    bow, stern = slow["thruster_cmd_v"]
    assert bow > 0 and stern == pytest.approx(-bow)  # bow to starboard: the short way
    fast = task.iterate(Tick(1, 0.125, 0.125, 0), _inputs(1, 350.0, 10.0, 1.0))
    assert fast["heading_on_rudders"] and fast["thruster_cmd_v"] == [0.0, 0.0]
    assert 0 < fast["rudder_cmd_rad"] <= 0.4
    # hysteresis: 0.3 m/s switch, 0.05 m/s each side
    mid = task.iterate(Tick(2, 0.25, 0.125, 0), _inputs(2, 350.0, 10.0, 0.3))
    assert mid["heading_on_rudders"]  # stays on the rudders until below 0.25 m/s
    low = task.iterate(Tick(3, 0.375, 0.125, 0), _inputs(3, 350.0, 10.0, 0.24))
    assert not low["heading_on_rudders"]


def test_task_long_way_switch_reaches_the_law():
    task = _task(shortest_turn=False, reference_deg=85.0)
    out = task.iterate(Tick(0, 0.0, 0.125, 0), _inputs(0, (85 - 166) % 360,
                                                        (85 + 172.9) % 360, 1.0))
    assert out["heading_error_deg"] == pytest.approx(338.9) and out["rudder_cmd_rad"] > 0
