"""Yaw of the Phoenix at a steady forward speed: one-degree-of-freedom rudder-to-heading model.

State ``y = (psi, r)`` with shape (..., 2) (any leading batch dimensions): heading psi in rad
(NED, clockwise from north, NOT wrapped - the plant integrates the true angle) and yaw rate
r in rad/s (body z down, positive = bow to starboard). Input: rudder angle delta in rad,
both rudders (bow and stern) deflected together so that positive delta yaws the bow to
starboard; limit +/-0.4 rad (phoenix-facts sec. 5). Equation (moments in N m)::

    (I_z - N_rdot') r' = N_delta u^2 delta - (d_ur u + d_r) r - d_rr r |r|
    psi' = r

Coefficients: the NPS AUV Phoenix set of NPSNET-IV ``SUBmodel.h`` (phoenix-6dof.md, first
table; the 1/2 rho L^n convention: N_rdot, N_r, N_rr scale with 1/2 rho L^5, N_ur with
1/2 rho L^4, the rudder term with 1/2 rho L^3):

* I_z = 61.01 kg m^2 (phoenix-facts sec. 5); N_rdot = -4.7e-4 (line 369);
* N_ur = -3.90e-3 (line 376, "surge-related yaw damping"), N_rr = -5.48e-3 (line 399),
  N_r = N_rr / 57.3 (line 410, the file's linear damping at 1 deg/s) - all three kept;
* rudder: Y_uu_delta_rb = Y_uu_delta_rs = 1.18e-2 (lines 236-237) acting at the rudder
  stations x = +0.283 L and -0.377 L (lines 192-193), so N_delta' = (0.283 + 0.377) *
  1.18e-2 = 7.79e-3. ASSUMPTION (stated): the file writes N_uu_delta = 0.283 * L * Y with L
  in FEET (its own comment: 0.0244), i.e. it multiplies the nondimensional moment arm by
  7.3 ft once more; we use the dimensionally consistent arm (a side force at x = 0.283 L
  gives the moment 0.283 L * Y), which is 7.3x smaller;
* rho = 999.8 kg/m^3 and L = 2.2256 m: the file's values (1.94 slug/ft^3, 87.625 in);
* forward speed: default 0.6096 m/s, the file's steady "2.0 ft/s per 700 rpm" (line 215).

ASSUMPTIONS (stated): sway is dropped (the Phoenix set has N_uv = 0, so sway feeds yaw only
through N_vdot = -1.78e-3 added-mass coupling and m x_G = 0.6 kg m, both neglected), speed
is constant, no roll coupling. Linearised at r = 0 this is the first-order Nomoto model
T r' + r = K delta with T = I / d, K = b / d (:func:`nomoto`): about T = 2.3 s,
K = 0.50 1/s at the default speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from plant.integrate import _check_dt, rk4_step

RHO_KG_M3 = 999.8
"""Water density of SUBmodel.h (1.94 slug/ft^3, fresh water), kg/m^3."""
LENGTH_M = 2.2256
"""Hull length of SUBmodel.h (87.625 in), m."""
IZ_KG_M2 = 61.01
"""Yaw moment of inertia (phoenix-facts sec. 5), kg m^2."""
N_RDOT = -4.7e-4
N_UR = -3.90e-3
N_RR = -5.48e-3
N_R = N_RR / 57.3
Y_UU_DELTA_R = 1.18e-2
RUDDER_ARMS_L = (0.283, 0.377)
"""Bow and stern rudder stations |x| / L (SUBmodel.h X_rb, X_rs)."""
RUDDER_LIMIT_RAD = 0.4
"""Rudder travel, rad (phoenix-facts sec. 5)."""
SPEED_MPS = 2.0 * 0.3048
"""Steady forward speed of SUBmodel.h's speed_per_rpm (2 ft/s at 700 rpm), m/s."""


@dataclass(frozen=True)
class YawParams:
    """Dimensional coefficients of the yaw equation (module docstring).

    inertia_kg_m2: I_z minus the added inertia; damping_n_m_s: linear damping d (N m per
    rad/s); quad_damping_n_m_s2: d_rr (N m per (rad/s)^2); rudder_n_m_rad: b = rudder moment
    per rad of delta (N m/rad); rudder_limit_rad: |delta| allowed.
    """

    inertia_kg_m2: float
    damping_n_m_s: float
    quad_damping_n_m_s2: float
    rudder_n_m_rad: float
    rudder_limit_rad: float = RUDDER_LIMIT_RAD


def phoenix(speed_mps: float = SPEED_MPS, rho: float = RHO_KG_M3) -> YawParams:
    """The Phoenix yaw coefficients at forward speed ``speed_mps`` (m/s, > 0)."""
    u = float(speed_mps)
    if not math.isfinite(u) or u <= 0.0:
        raise ValueError(f"speed_mps must be a finite positive speed in m/s, got {speed_mps!r}")
    r3, r4, r5 = (0.5 * rho * LENGTH_M ** n for n in (3, 4, 5))
    return YawParams(
        inertia_kg_m2=IZ_KG_M2 - r5 * N_RDOT,
        damping_n_m_s=-(r4 * N_UR * u + r5 * N_R),
        quad_damping_n_m_s2=-r5 * N_RR,
        rudder_n_m_rad=r3 * sum(RUDDER_ARMS_L) * Y_UU_DELTA_R * u * u,
    )


def nomoto(p: YawParams) -> tuple[float, float]:
    """(K in 1/s, T in s) of the first-order Nomoto model linearised at r = 0."""
    return p.rudder_n_m_rad / p.damping_n_m_s, p.inertia_kg_m2 / p.damping_n_m_s


def steady_rate(p: YawParams, delta: float) -> float:
    """Steady yaw rate (rad/s) under a constant rudder ``delta`` (rad), quadratic damping
    included: the root of d r + d_rr r|r| = b delta."""
    m = p.rudder_n_m_rad * abs(delta)
    d, q = p.damping_n_m_s, p.quad_damping_n_m_s2
    r = m / d if q == 0 else (-d + math.sqrt(d * d + 4.0 * q * m)) / (2.0 * q)
    return math.copysign(r, delta)


def _check_rudder(delta: np.ndarray, p: YawParams) -> np.ndarray:
    if not np.all(np.isfinite(delta)):
        raise ValueError(f"rudder angle must be finite (rad), got {delta!r}")
    if np.any(np.abs(delta) > p.rudder_limit_rad + 1e-12):
        raise ValueError(f"rudder angle {delta!r} rad exceeds the +/-{p.rudder_limit_rad:g} "
                         f"rad travel (the autopilot must saturate it)")
    return delta


def derivative(y: ArrayLike, delta: ArrayLike, p: YawParams) -> np.ndarray:
    """dy/dt (..., 2) = (r, r') for state y (..., 2) and rudder delta (...,) rad."""
    y = np.asarray(y, float)
    delta = _check_rudder(np.asarray(delta, float), p)
    r = y[..., 1]
    rdot = (p.rudder_n_m_rad * delta - p.damping_n_m_s * r
            - p.quad_damping_n_m_s2 * r * np.abs(r)) / p.inertia_kg_m2
    return np.stack(np.broadcast_arrays(r, rdot), axis=-1)


def step(y: ArrayLike, delta: ArrayLike, dt: float, p: YawParams,
         substeps: int = 10) -> np.ndarray:
    """State after ``dt`` s with the rudder ``delta`` (rad) held: ``substeps`` RK4 steps
    (h = dt/substeps; at the 8 Hz loop h = 12.5 ms against T = 2.3 s)."""
    dt = _check_dt(dt)
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    delta = _check_rudder(np.asarray(delta, float), p)
    y = np.asarray(y, float)
    if y.shape[-1:] != (2,):
        raise ValueError(f"yaw state must have shape (..., 2) = (psi rad, r rad/s), got "
                         f"{y.shape}")
    h = dt / substeps
    for k in range(int(substeps)):
        y = rk4_step(lambda _t, s: derivative(s, delta, p), k * h, y, h)
    return y
