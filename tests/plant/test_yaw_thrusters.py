"""plant.yaw hovering model: lateral tunnel thrusters (SUBmodel.h stations, UUVbody.cc force
law), the u = 0 damping against the analytic first-order response, |u| surge damping,
steady rate, batch shapes and bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from plant import yaw

LBF_N = 4.4482216152605


def test_thruster_force_law_and_stations() -> None:
    p = yaw.thrusters()
    assert p.thruster_x_m == pytest.approx((0.5852, -0.5852), abs=1e-4)  # +/-1.92 ft
    # +/-22.25 N = 5 lbf at full command (dissertation Appendix A)
    assert float(yaw.thruster_force(24.0, p)) == pytest.approx(5.0 * LBF_N, rel=1e-3)
    assert float(yaw.thruster_force(-12.0, p)) == pytest.approx(-0.25 * 22.25)  # V|V|
    # the drive cannot exceed the battery: 30 V pushes as 24 V
    assert float(yaw.thruster_force(30.0, p)) == float(yaw.thruster_force(24.0, p))


def test_pure_turn_and_pure_sway_moments() -> None:
    p = yaw.thrusters()
    f = 22.25
    # bow to starboard, stern to port: bow swings to starboard (positive N)
    assert float(yaw.thruster_moment([24.0, -24.0], p)) == pytest.approx(2 * 0.5852 * f,
                                                                         rel=1e-4)
    assert p.max_moment_n_m() == pytest.approx(26.04, abs=0.01)
    assert float(yaw.thruster_moment([24.0, 24.0], p)) == pytest.approx(0.0, abs=1e-12)
    assert float(yaw.thruster_moment([-10.0, 10.0], p)) < 0.0


def test_hover_coefficients_from_submodel() -> None:
    p = yaw.thrusters()
    r4 = 0.5 * yaw.RHO_KG_M3 * yaw.LENGTH_M ** 4
    r5 = 0.5 * yaw.RHO_KG_M3 * yaw.LENGTH_M ** 5
    assert p.inertia_kg_m2 == pytest.approx(61.01 + 4.7e-4 * r5)
    assert p.damping_n_m_s == pytest.approx(5.48e-3 / 57.3 * r5)
    assert p.surge_damping_n_s2 == pytest.approx(3.90e-3 * r4)
    assert p.quad_damping_n_m_s2 == pytest.approx(5.48e-3 * r5)
    # the rudder model at speed u has the same linear damping d_r + d_ur u
    assert yaw.phoenix(0.4).damping_n_m_s == pytest.approx(p.damping_n_m_s
                                                           + 0.4 * p.surge_damping_n_s2)


def test_u0_response_matches_analytic_first_order() -> None:
    p = dataclasses.replace(yaw.thrusters(), quad_damping_n_m_s2=0.0)
    volts = np.array([12.0, -12.0])
    m = float(yaw.thruster_moment(volts, p))
    tau = p.inertia_kg_m2 / p.damping_n_m_s  # 28 s at u = 0
    assert tau == pytest.approx(28.3, abs=0.2)
    y = np.zeros(2)
    for i in range(1, 81):
        y = yaw.thruster_step(y, volts, 0.0, 0.125, p)
        t = i * 0.125
        r = m / p.damping_n_m_s * (1.0 - math.exp(-t / tau))
        psi = m / p.damping_n_m_s * (t - tau * (1.0 - math.exp(-t / tau)))
        assert y[1] == pytest.approx(r, rel=1e-8, abs=1e-12)
        assert y[0] == pytest.approx(psi, rel=1e-8, abs=1e-12)


def test_full_thrust_steady_rate_and_surge_damping() -> None:
    p = yaw.thrusters()
    y = np.zeros(2)
    for _ in range(400):  # 50 s
        y = yaw.thruster_step(y, [24.0, -24.0], 0.0, 0.125, p)
    r_ss = yaw.thruster_steady_rate(p, p.max_moment_n_m())
    assert y[1] == pytest.approx(r_ss, rel=1e-6)
    # d_r r + d_rr r^2 = N_max at u = 0, solved by hand: 23.4 deg/s
    d, q, n = p.damping_n_m_s, p.quad_damping_n_m_s2, p.max_moment_n_m()
    assert r_ss == pytest.approx((-d + math.sqrt(d * d + 4 * q * n)) / (2 * q), rel=1e-9)
    assert math.degrees(r_ss) == pytest.approx(23.4, abs=0.1)
    # surge adds damping whatever the direction of the flow (|u|)
    fwd = yaw.thruster_steady_rate(p, 5.0, 0.3)
    assert fwd == pytest.approx(yaw.thruster_steady_rate(p, 5.0, -0.3))
    assert fwd < yaw.thruster_steady_rate(p, 5.0, 0.0)
    assert yaw.thruster_steady_rate(p, -5.0) == -yaw.thruster_steady_rate(p, 5.0)


def test_batch_equals_rows() -> None:
    p = yaw.thrusters()
    y0 = np.array([[0.0, 0.0], [1.0, 0.1], [-2.0, -0.05]])
    volts = np.array([[24.0, -24.0], [3.0, 5.0], [-8.0, 8.0]])
    u = np.array([0.0, 0.2, -0.1])
    batch = yaw.thruster_step(y0, volts, u, 0.125, p)
    for i in range(3):
        np.testing.assert_allclose(batch[i], yaw.thruster_step(y0[i], volts[i], u[i], 0.125, p),
                                   rtol=0, atol=1e-15)


@pytest.mark.parametrize("volts,u,match", [
    ([np.nan, 0.0], 0.0, "thruster volts must be finite"),
    ([1.0, 2.0, 3.0], 0.0, r"shape \(\.\.\., 2\)"),
    ([1.0, -1.0], np.inf, "u_mps must be finite"),
])
def test_bad_input_names_it(volts, u, match) -> None:
    with pytest.raises(ValueError, match=match):
        yaw.thruster_step(np.zeros(2), volts, u, 0.125, yaw.thrusters())


def test_bad_dt_and_state_shape() -> None:
    p = yaw.thrusters()
    with pytest.raises(ValueError, match="dt"):
        yaw.thruster_step(np.zeros(2), [0.0, 0.0], 0.0, 0.0, p)
    with pytest.raises(ValueError, match="yaw state"):
        yaw.thruster_step(np.zeros(3), [0.0, 0.0], 0.0, 0.125, p)
