"""plant.yaw: coefficients against SUBmodel.h's printed values, the integrator against the
analytic Nomoto response, steady turn rate, batch shapes, odd symmetry and bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from plant import yaw

L_FT = 87.625 / 12.0  # SUBmodel.h line 139


def test_rudder_moment_is_the_files_value_without_its_extra_feet() -> None:
    # SUBmodel.h comments: N_uu_delta_rb = 0.02437762, N_uu_delta_rs = 0.03247478 (Bahrke),
    # both = arm/L * L[ft] * Y_uu_delta; the dimensionally consistent coefficient drops L[ft]
    # (the comments' values imply L = 7.2997 ft, 3e-4 below the file's 7.3021 ft: rel 1e-3)
    u = yaw.SPEED_MPS
    p = yaw.phoenix(u)
    r3 = 0.5 * yaw.RHO_KG_M3 * yaw.LENGTH_M ** 3
    assert p.rudder_n_m_rad / (r3 * u * u) == pytest.approx((0.02437762 + 0.03247478) / L_FT,
                                                            rel=1e-3)


def test_speed_scaling_and_nomoto_constants() -> None:
    a, b = yaw.phoenix(0.5), yaw.phoenix(1.0)
    assert b.rudder_n_m_rad == pytest.approx(4.0 * a.rudder_n_m_rad)  # u^2
    assert b.inertia_kg_m2 == a.inertia_kg_m2 > yaw.IZ_KG_M2  # added inertia, speed-free
    assert b.quad_damping_n_m_s2 == a.quad_damping_n_m_s2
    # d = d_ur u + d_r: linear in u with the N_r intercept
    d0 = 2.0 * a.damping_n_m_s - b.damping_n_m_s
    assert d0 == pytest.approx(-0.5 * yaw.RHO_KG_M3 * yaw.LENGTH_M ** 5 * yaw.N_R)
    k, t = yaw.nomoto(yaw.phoenix())
    assert (k, t) == pytest.approx((0.502, 2.324), abs=2e-3)
    k2, t2 = yaw.nomoto(b)
    assert t2 < t and k2 > k  # faster and more responsive at higher speed


def test_step_matches_analytic_first_order_nomoto() -> None:
    p = dataclasses.replace(yaw.phoenix(), quad_damping_n_m_s2=0.0)
    k, t_c = yaw.nomoto(p)
    delta, dt = 0.2, 0.125
    y = np.zeros(2)
    for i in range(1, 161):  # 20 s
        y = yaw.step(y, delta, dt, p)
        t = i * dt
        r = k * delta * (1.0 - math.exp(-t / t_c))
        psi = k * delta * (t - t_c * (1.0 - math.exp(-t / t_c)))
        assert y[1] == pytest.approx(r, rel=1e-8, abs=1e-12)
        assert y[0] == pytest.approx(psi, rel=1e-8, abs=1e-12)


def test_steady_rate_with_quadratic_damping() -> None:
    p = yaw.phoenix()
    y = np.zeros(2)
    for _ in range(400):  # 50 s = 20 T
        y = yaw.step(y, 0.4, 0.125, p)
    r_ss = yaw.steady_rate(p, 0.4)
    assert y[1] == pytest.approx(r_ss, rel=1e-6)
    k, _ = yaw.nomoto(p)
    assert r_ss < 0.4 * k  # the quadratic term slows the full-rudder turn
    assert math.degrees(r_ss) == pytest.approx(7.22, abs=0.01)
    assert yaw.steady_rate(p, 1e-4) == pytest.approx(k * 1e-4, rel=1e-3)  # linear limit
    assert yaw.steady_rate(p, -0.4) == -r_ss


def test_batch_and_odd_symmetry() -> None:
    p = yaw.phoenix()
    ys = np.array([[0.0, 0.0], [1.0, 0.1], [-2.0, -0.05]])
    ds = np.array([0.4, -0.1, 0.0])
    out = yaw.step(ys, ds, 0.125, p)
    assert out.shape == (3, 2)
    for y, d, o in zip(ys, ds, out, strict=True):
        assert np.array_equal(yaw.step(y, d, 0.125, p), o)
        assert np.allclose(yaw.step(-y, -d, 0.125, p), -o, rtol=0, atol=1e-15)


@pytest.mark.parametrize("kw, match", [
    ({"delta": 0.41}, "exceeds"), ({"delta": float("nan")}, "finite"),
    ({"dt": 0.0}, "dt"), ({"y": np.zeros(3)}, "shape"), ({"substeps": 0}, "substeps")])
def test_bad_input_is_refused(kw: dict, match: str) -> None:
    args = {"y": np.zeros(2), "delta": 0.1, "dt": 0.125, "p": yaw.phoenix()} | kw
    with pytest.raises(ValueError, match=match):
        yaw.step(**args)


def test_bad_speed_is_refused() -> None:
    for u in (0.0, -1.0, float("inf")):
        with pytest.raises(ValueError, match="speed_mps"):
            yaw.phoenix(u)
