"""plant.sixdof: the 6-DOF Phoenix model - rest, reductions to the surge and yaw models,
straight run, steady turn, energy and momentum in still water, step-size independence, the
pitch-singularity guard, the relative-velocity wave terms, the batch axis."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from plant import propulsion, surge, vehicle, yaw
from plant import sixdof as s6
from plant.sixdof import SixDofParams
from plant.surge import SurgeParams
from plant.vehicle import VehicleParams

T = 0.125
NEUTRAL = SixDofParams(vehicle=VehicleParams(surge=SurgeParams(net_buoyancy_n=0.0)))
"""The Phoenix neutrally buoyant (App. A: W = B)."""


def _run(y, act, seconds, params=NEUTRAL, water=s6.STILL_WATER, substeps=10, t0=0.0):
    out = [y]
    for k in range(round(seconds / T)):
        y = s6.step(y, act, water, params, T, t0 + k * T, substeps)
        out.append(y)
    return np.array(out)


def _trimmed(p=NEUTRAL, **kw):
    phi, theta = s6.trim_attitude(p)
    return s6.initial_state(down=10.0, attitude=(phi, theta, kw.pop("psi", 0.0)), **kw)


def _equal_shafts(n_rps: float, p=NEUTRAL) -> np.ndarray:
    """Actuators turning both shafts at n_rps (each shaft fed its own voltage)."""
    v = [float(propulsion.voltage_for_speed(n_rps, sh)) for sh in p.vehicle.shafts]
    return s6.actuators(*v)


def test_neutral_and_trimmed_at_rest_stays_at_rest():
    y0 = _trimmed()
    assert math.degrees(y0[s6.PHI]) == pytest.approx(13.19, abs=0.01)  # y_G 3 mm, z_G 12.8 mm
    traj = _run(y0, s6.actuators(), 120.0)
    assert np.max(np.abs(traj - y0)) < 1e-12
    # level instead of trimmed, the CG's y offset heels the hull: that is the trim's reason
    level = s6.initial_state(down=10.0)
    assert s6.derivative(level, s6.actuators(), params=NEUTRAL)[s6.P] > 0.1
    # the flown hull (8.9 N buoyant) rises at once: w' = -(B - W) / (m + A_33)
    p = s6.DEFAULT_PARAMS
    d = s6.derivative(_trimmed(p), s6.actuators(), params=p)
    a33 = p.mass_matrix[2, 2] - p.mass_matrix[2, 4] ** 2 / p.mass_matrix[4, 4]
    assert d[s6.W] == pytest.approx(-8.9 / a33 * math.cos(s6.trim_attitude(p)[0]), rel=0.05)


def test_surge_only_is_the_surge_model_exactly():
    """free_dof = surge only: the 6-DOF surge equation with its shafts and thrust lag is
    plant.vehicle's (eq. 2.94 + shafts), buoyancy-mismatch excitation included (the flown
    2 lb buoyant hull), in a wave along the hull, under square-wave voltages."""
    p6 = replace(s6.DEFAULT_PARAMS, free_dof=(True, False, False, False, False, False))
    vp = p6.vehicle
    w, amp = 2 * math.pi / 8.0, 0.3

    def wave6(t):
        return np.array([amp * math.sin(w * t), 0.0, 0.0]), np.array([amp * w * math.cos(w * t),
                                                                      0.0, 0.0])

    def wave1(t):
        return amp * math.sin(w * t), amp * w * math.cos(w * t)

    y6 = s6.initial_state(down=10.0)
    y1 = vehicle.initial_state()
    for k in range(480):
        t = k * T
        v = 18.0 if (t // 20) % 2 == 0 else -12.0
        y6 = s6.step(y6, s6.actuators(v, v), wave6, p6, T, t)
        y1 = vehicle.step(y1, [v, v], t, T, wave1, vp)
        u_f = wave1(t + T)[0]
        view = [y6[s6.NORTH], y6[s6.U] - u_f, y6[s6.F_PORT] + y6[s6.F_STBD], y6[s6.N_PORT],
                y6[s6.N_STBD]]
        assert np.allclose(view, y1, rtol=1e-9, atol=1e-9), (t, view, y1)
    assert abs(y1[vehicle.U_R]) > 0.3  # it did move


def test_yaw_only_is_the_yaw_model():
    """free_dof = yaw only, CG and CB on the centreline at the origin's x: the 6-DOF yaw
    equation is plant.yaw's (the same coefficients, plant.hull) - at hover on the lateral
    thrusters and at speed on the rudders (surge held at the speed). With the published
    x_G = 3 mm the rigid body adds m x_G u r (0.6 kg m x u), which plant.yaw neglects."""
    p6 = replace(s6.DEFAULT_PARAMS, free_dof=(False,) * 5 + (True,), r_g_m=(0.0, 0.0, 0.0128),
                 r_b_m=(0.0, 0.0, 0.0),
                 vehicle=VehicleParams(surge=SurgeParams(net_buoyancy_n=0.0)))
    hover = yaw.thrusters(rho=p6.rho)
    y6, y1 = s6.initial_state(down=10.0), np.zeros(2)
    act = s6.actuators(lateral_v=(20.0, -20.0))
    for _ in range(160):
        y6 = s6.step(y6, act, params=p6)
        y1 = yaw.thruster_step(y1, [20.0, -20.0], 0.0, T, hover)
    assert (y6[s6.PSI], y6[s6.R]) == pytest.approx(tuple(y1), rel=1e-9)
    assert y1[1] > 0.3  # near the 23 deg/s full-moment rate
    u = yaw.SPEED_MPS
    cruise = yaw.phoenix(u, rho=p6.rho)
    y6, y1 = s6.initial_state(down=10.0, velocity=(u, 0, 0, 0, 0, 0)), np.zeros(2)
    act = s6.actuators(rudders_rad=(0.2, 0.2))
    for _ in range(160):
        y6 = s6.step(y6, act, params=p6)
        y1 = yaw.step(y1, 0.2, T, cruise)
    assert (y6[s6.PSI], y6[s6.R]) == pytest.approx(tuple(y1), rel=1e-9)


def test_straight_run_reaches_the_surge_models_speed():
    """All six DOF free, both shafts at 8 rev/s: the straight run's speed is the surge
    model's steady speed (sway, heave, roll and pitch couplings leave it within 0.1 %)."""
    traj = _run(_trimmed(), _equal_shafts(8.0), 120.0)
    u_ss = float(surge.steady_state_speed([8.0, 8.0], NEUTRAL.vehicle.surge))
    assert traj[-1, s6.U] == pytest.approx(u_ss, rel=1e-3)
    assert abs(math.degrees(traj[-1, s6.PSI])) < 0.1  # still straight
    assert np.ptp(traj[-80:, s6.DOWN]) < 0.01 and abs(traj[-1, s6.V]) < 1e-3


def test_rudder_step_gives_a_steady_turn():
    """At speed, both rudders +0.1 rad: the yaw rate settles (a steady turn to starboard),
    a little below plant.yaw's 1-DOF rate (the sway the turn induces opposes it), at a
    turning radius U/r."""
    cruise = _run(_trimmed(), _equal_shafts(8.0), 60.0)[-1]
    act = _equal_shafts(8.0)
    act[s6.RUDDER_BOW] = act[s6.RUDDER_STERN] = 0.1
    traj = _run(cruise, act, 120.0)
    r = traj[:, s6.R]
    assert r[-1] > 0 and abs(r[-1] - r[-161]) < 1e-4 * r[-1]  # steady over the last 20 s
    one_dof = yaw.steady_rate(yaw.phoenix(float(traj[-1, s6.U]), rho=NEUTRAL.rho), 0.1)
    assert 0.7 * one_dof < r[-1] < one_dof
    # the track is a circle of radius U/psi': the centre, U/psi' to starboard of the
    # course, stays put over the last 60 s (psi' = r cos(phi) + q sin(phi), heeled 13 deg)
    last = traj[-480:]
    vel = np.einsum("kij,kj->ki", s6.rotation(last[:, s6.PHI:s6.PSI + 1]),
                    last[:, s6.U:s6.W + 1])[:, :2]
    phi, theta = last[:, s6.PHI], last[:, s6.THETA]
    psi_dot = (last[:, s6.Q] * np.sin(phi) + last[:, s6.R] * np.cos(phi)) / np.cos(theta)
    radius = np.hypot(*vel.T) / psi_dot
    normal = np.stack([-vel[:, 1], vel[:, 0]], axis=1) / np.hypot(*vel.T)[:, None]
    centre = last[:, :2] + radius[:, None] * normal
    assert np.ptp(centre, axis=0).max() < 0.01 * radius[-1]
    assert np.ptp(np.hypot(*(last[:, :2] - centre[-1]).T)) < 0.01 * radius[-1]


def test_coasting_in_still_water_loses_energy_monotonically():
    """No input, still water, neutrally buoyant: the mechanical energy (rigid body + added
    mass + restoring potential) never increases, tick by tick, and most of it is gone
    after 50 s."""
    y0 = _trimmed(velocity=(0.8, 0.2, -0.1, 0.3, 0.1, 0.3))
    e = s6.energy(_run(y0, s6.actuators(), 50.0), NEUTRAL)
    e_rest = float(s6.energy(_trimmed(), NEUTRAL))
    assert np.all(np.diff(e) <= 1e-12)
    assert e[-1] - e_rest < 0.02 * (e[0] - e_rest)


def test_drifting_with_a_steady_current_conserves_momentum():
    """A neutral hull at rest relative to a steady current (any heading) feels no force:
    its velocity over ground stays the current's, it drifts with it, attitude unchanged."""
    c = np.array([0.3, -0.4, 0.0])
    y0 = _trimmed(psi=0.7)
    vel = s6.rotation(y0[s6.PHI:s6.PSI + 1]).T @ c
    y0[s6.U:s6.W + 1] = vel
    traj = _run(y0, s6.actuators(), 60.0, water=s6.steady_current(c))
    assert traj[-1, :3] - y0[:3] == pytest.approx(60.0 * c, abs=1e-9)
    assert np.max(np.abs(traj[:, s6.PHI:] - y0[s6.PHI:])) < 1e-10


def test_neutral_hull_moves_with_the_waves_and_a_buoyant_one_does_not():
    """Relative-velocity formulation (eq. 2.87): a neutrally buoyant hull with CG and CB
    at one point, started moving with the water, follows a uniform oscillating flow
    exactly (Froude-Krylov and added-mass forces cancel its inertia); a buoyant one
    out-accelerates it by k_b = (rho Vol - m)/(m + A) in surge."""
    w, amp = 2 * math.pi / 6.0, np.array([0.2, 0.15, 0.1])

    def wave(t):
        return amp * math.sin(w * t), amp * w * math.cos(w * t)

    point = SixDofParams(vehicle=NEUTRAL.vehicle, r_g_m=(0.0, 0.0, 0.0), r_b_m=(0.0, 0.0, 0.0))
    traj = _run(s6.initial_state(down=10.0), s6.actuators(), 30.0, point, wave)
    t = np.arange(len(traj)) * T
    rel = traj[:, s6.U:s6.W + 1] - np.outer(np.sin(w * t), amp)
    assert np.max(np.abs(rel)) < 1e-9
    assert traj[-1, :3] - traj[0, :3] == pytest.approx(amp / w * (1 - math.cos(w * t[-1])),
                                                       abs=1e-6)
    buoyant = replace(point, vehicle=VehicleParams(), free_dof=(True,) + (False,) * 5)
    d = s6.derivative(s6.initial_state(down=10.0), s6.actuators(), (0, 0, 0), (1.0, 0, 0),
                      buoyant)
    kb = buoyant.vehicle.surge.mismatch_gain
    assert d[s6.U] - 1.0 == pytest.approx(kb, rel=1e-12) and kb > 0


def test_results_do_not_depend_on_the_integration_step():
    """A manoeuvre (shafts, rudders, planes, vertical thrusters) in a regular wave, 40 s:
    10 RK4 substeps per 0.125 s (h = 12.5 ms) against 40 (h = 3.1 ms): positions agree to
    1 mm, angles to 0.01 deg, velocities to 0.1 mm/s."""
    act = _equal_shafts(8.2)
    act[s6.RUDDER_BOW:] = (0.15, 0.15, -0.1, -0.1)
    act[s6.THR_BOW_VERT:s6.THR_STERN_VERT + 1] = (10.0, -8.0)
    w = 2 * math.pi / 7.0

    def wave(t):
        return (np.array([0.3, 0.2, 0.1]) * math.sin(w * t),
                np.array([0.3, 0.2, 0.1]) * w * math.cos(w * t))

    p = s6.DEFAULT_PARAMS
    a = _run(_trimmed(p), act, 40.0, p, wave, substeps=10)[-1]
    b = _run(_trimmed(p), act, 40.0, p, wave, substeps=40)[-1]
    assert np.max(np.abs(a[:3] - b[:3])) < 1e-3
    assert np.degrees(np.max(np.abs(a[3:6] - b[3:6]))) < 0.01
    assert np.max(np.abs(a[6:9] - b[6:9])) < 1e-4
    assert math.hypot(a[0], a[1]) > 5.0 and abs(a[s6.PSI]) > 0.5  # it went somewhere


def test_pitch_singularity_is_guarded():
    """At theta = +/-90 deg the Euler rates stay finite (|cos theta| floored at 1e-3, its
    sign kept) and a step completes; just outside the guard the kinematics are exact."""
    for theta in (math.pi / 2, -math.pi / 2, math.pi / 2 - 1e-5):
        y = s6.initial_state(down=10.0, attitude=(0.2, theta, 0.0),
                             velocity=(0.5, 0, 0, 0.1, 0.2, 0.3))
        assert s6.near_singularity(y)
        d = s6.derivative(y, s6.actuators())
        assert np.all(np.isfinite(d))
        assert abs(d[s6.PSI]) <= (0.2 + 0.3) / s6.COS_THETA_MIN + 1e-9
        assert np.all(np.isfinite(s6.step(y, s6.actuators())))
    phi, theta, (p, q, r) = 0.2, math.radians(89.0), (0.1, 0.2, 0.3)
    y = s6.initial_state(down=10.0, attitude=(phi, theta, 0.0), velocity=(0, 0, 0, p, q, r))
    assert not s6.near_singularity(y)
    d = s6.derivative(y, s6.actuators())
    qr = q * math.sin(phi) + r * math.cos(phi)
    assert d[s6.PHI] == pytest.approx(p + qr * math.tan(theta), rel=1e-12)
    assert d[s6.PSI] == pytest.approx(qr / math.cos(theta), rel=1e-12)


def test_batch_axis_matches_single_vehicles():
    rng = np.random.default_rng(3)
    ys = np.repeat(_trimmed()[None], 4, axis=0)
    ys[:, s6.U:s6.R + 1] += rng.normal(0, 0.1, (4, 6))
    acts = np.stack([_equal_shafts(n) for n in (2.0, 5.0, 7.0, 8.2)])
    acts[:, s6.RUDDER_BOW] = rng.uniform(-0.4, 0.4, 4)
    batch = s6.step(ys, acts, params=NEUTRAL)
    for i in range(4):
        assert np.array_equal(batch[i], s6.step(ys[i], acts[i], params=NEUTRAL))
    assert s6.step(ys.reshape(2, 2, -1), acts.reshape(2, 2, -1), params=NEUTRAL).shape == \
        (2, 2, s6.STATE_SIZE)


def test_bad_input_is_named():
    y = _trimmed()
    with pytest.raises(ValueError, match="state"):
        s6.step(y[:5], s6.actuators())
    with pytest.raises(ValueError, match="actuators"):
        s6.step(y, np.full(10, np.nan))
    with pytest.raises(ValueError, match="dt"):
        s6.step(y, s6.actuators(), dt=0.0)
    with pytest.raises(ValueError, match="water"):
        s6.step(y, s6.actuators(), (np.full(3, np.inf), np.zeros(3)))
    with pytest.raises(ValueError, match="free_dof"):
        SixDofParams(free_dof=(True,))
