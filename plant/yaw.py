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

One vehicle model: this is the yaw reduction of the 6-DOF model (plant.sixdof with only yaw
free; the numbers are plant.hull's, shared; equal in tests/plant/test_sixdof.py).

ASSUMPTIONS (stated): sway is dropped (the Phoenix set has N_uv = 0, so sway feeds yaw only
through N_vdot = -1.78e-3 added-mass coupling and m x_G = 0.6 kg m, both neglected), speed
is constant, no roll coupling. Linearised at r = 0 this is the first-order Nomoto model
T r' + r = K delta with T = I / d, K = b / d (:func:`nomoto`): about T = 2.3 s,
K = 0.50 1/s at the default speed.

Hovering (station keeping, u ~ 0) the rudders have no authority; heading is held with the
two LATERAL tunnel thrusters (:func:`thrusters`, :func:`thruster_step`): bow at
x = +0.585 m, stern at x = -0.585 m (SUBmodel.h lines 165-166, +/-1.92 ft), each pushing
F = F_24 V|V| / 24^2 to starboard for a command of V volts (the V|V| law of UUVbody.cc
line 1467; phoenix-6dof.md), F_24 = 5 lbf = 22.25 N, the dissertation's own figure for the
lateral thrusters (Appendix A table "Bow/Stern Lateral Thruster Force +/-22.25 N";
phoenix-facts sec. 5). UUVbody.cc writes 2.0 lbf (8.90 N), presumably the smaller 3.5-in
units of Appendix C; the dissertation's vehicle figure is taken. Yaw moment
N = x_bow F_bow + x_stern F_stern (a force to starboard ahead of the origin yaws the bow
to starboard); a pure turn drives them opposite. Equation, u the surge speed through the
water (m/s)::

    (I_z - N_rdot') r' = N - (d_ur |u| + d_r) r - d_rr r |r|

the same coefficients as above at the actual u. ASSUMPTION (stated): the surge-related
damping uses |u| (the boxy hull's cross-flow damping does not change sign when the water
comes from astern; the file's N_ur u would give negative damping at u < 0). At u = 0 the
linear damping is only d_r = 2.6 N m s (time constant I/d_r = 28 s): near hover the yaw
is a double integrator with quadratic damping; the thrusters' full moment 26.0 N m gives
a steady rate of 23.4 deg/s. No yaw moment from the waves or the current (not modelled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from plant.hull import (  # the hull's one table: yaw's numbers are the 6-DOF model's
    IZ_KG_M2,
    LATERAL_THRUSTER_X_M,
    LENGTH_M,
    N_R,
    N_RDOT,
    N_RR,
    N_UR,
    RHO_KG_M3,
    RUDDER_ARMS_L,
    RUDDER_LIMIT_RAD,
    SPEED_MPS,
    THRUSTER_FORCE_N,
    THRUSTER_REF_V,
    Y_UU_DELTA_R,
)
from plant.integrate import _check_dt, rk4_step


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
    return _steady(p.rudder_n_m_rad * delta, p.damping_n_m_s, p.quad_damping_n_m_s2)


def _steady(moment: float, d: float, q: float) -> float:
    """The root r of d r + q r|r| = moment (rad/s)."""
    m = abs(moment)
    r = m / d if q == 0 else (-d + math.sqrt(d * d + 4.0 * q * m)) / (2.0 * q)
    return math.copysign(r, moment)


def _check_rudder(delta: np.ndarray, p: YawParams) -> np.ndarray:
    if not np.all(np.isfinite(delta)):
        raise ValueError(f"rudder angle must be finite (rad), got {delta!r}")
    if np.any(np.abs(delta) > p.rudder_limit_rad + 1e-12):
        raise ValueError(f"rudder angle {delta!r} rad exceeds the +/-{p.rudder_limit_rad:g} "
                         f"rad travel (the autopilot must saturate it)")
    return delta


def _yaw_accel(r: np.ndarray, moment_nm: np.ndarray, inertia: float, damping,
               quad: float) -> np.ndarray:
    """r' (rad/s^2) = (N - d r - d_rr r|r|) / I: the one yaw equation both inputs share."""
    return (moment_nm - damping * r - quad * r * np.abs(r)) / inertia


def _integrate(y: np.ndarray, f, dt: float, substeps: int) -> np.ndarray:
    """``substeps`` RK4 steps of ``y' = f(y)`` over ``dt`` (input held)."""
    dt = _check_dt(dt)
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    if y.shape[-1:] != (2,):
        raise ValueError(f"yaw state must have shape (..., 2) = (psi rad, r rad/s), got "
                         f"{y.shape}")
    h = dt / substeps
    for k in range(int(substeps)):
        y = rk4_step(lambda _t, s: f(s), k * h, y, h)
    return y


def derivative(y: ArrayLike, delta: ArrayLike, p: YawParams) -> np.ndarray:
    """dy/dt (..., 2) = (r, r') for state y (..., 2) and rudder delta (...,) rad."""
    y = np.asarray(y, float)
    delta = _check_rudder(np.asarray(delta, float), p)
    r = y[..., 1]
    rdot = _yaw_accel(r, p.rudder_n_m_rad * delta, p.inertia_kg_m2, p.damping_n_m_s,
                      p.quad_damping_n_m_s2)
    return np.stack(np.broadcast_arrays(r, rdot), axis=-1)


def step(y: ArrayLike, delta: ArrayLike, dt: float, p: YawParams,
         substeps: int = 10) -> np.ndarray:
    """State after ``dt`` s with the rudder ``delta`` (rad) held: ``substeps`` RK4 steps
    (h = dt/substeps; at the 8 Hz loop h = 12.5 ms against T = 2.3 s)."""
    delta = _check_rudder(np.asarray(delta, float), p)
    return _integrate(np.asarray(y, float), lambda s: derivative(s, delta, p), dt, substeps)


# ---------------------------------------------------------------- hover: tunnel thrusters


@dataclass(frozen=True)
class ThrusterYawParams:
    """Dimensional coefficients of the hovering yaw equation (module docstring).

    inertia_kg_m2: I_z minus the added inertia; damping_n_m_s: d_r, the linear damping at
    u = 0 (N m per rad/s); surge_damping_n_s2: d_ur, the extra linear damping per m/s of
    |u| (N m s per (rad m)); quad_damping_n_m_s2: d_rr; thruster_x_m: (bow, stern) stations
    (m, forward positive); thruster_force_n: force of one thruster at ``thruster_ref_v``
    (N); thruster_limit_v: the drive's voltage limit (V, the battery)."""

    inertia_kg_m2: float
    damping_n_m_s: float
    surge_damping_n_s2: float
    quad_damping_n_m_s2: float
    thruster_x_m: tuple[float, float] = LATERAL_THRUSTER_X_M
    thruster_force_n: float = THRUSTER_FORCE_N
    thruster_ref_v: float = THRUSTER_REF_V
    thruster_limit_v: float = THRUSTER_REF_V

    def max_moment_n_m(self) -> float:
        """|N| (N m) with both thrusters at the limit, driven opposite (a pure turn)."""
        f = self.thruster_force_n * (self.thruster_limit_v / self.thruster_ref_v) ** 2
        return f * (abs(self.thruster_x_m[0]) + abs(self.thruster_x_m[1]))


def thrusters(rho: float = RHO_KG_M3) -> ThrusterYawParams:
    """The Phoenix's hovering yaw coefficients (SUBmodel.h; module docstring)."""
    r4, r5 = (0.5 * rho * LENGTH_M ** n for n in (4, 5))
    return ThrusterYawParams(inertia_kg_m2=IZ_KG_M2 - r5 * N_RDOT, damping_n_m_s=-r5 * N_R,
                             surge_damping_n_s2=-r4 * N_UR, quad_damping_n_m_s2=-r5 * N_RR)


def thruster_force(volts: ArrayLike, p: ThrusterYawParams) -> np.ndarray:
    """Lateral force (N, positive to starboard) of a tunnel thruster commanded ``volts``
    (V): F_24 Vc|Vc|/24^2, Vc the command limited by the drive to +/- thruster_limit_v.
    NaN/inf raises ValueError naming the input."""
    v = np.asarray(volts, float)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"thruster volts must be finite (V), got {volts!r}")
    v = np.clip(v, -p.thruster_limit_v, p.thruster_limit_v)
    return p.thruster_force_n * v * np.abs(v) / p.thruster_ref_v ** 2


def thruster_moment(volts: ArrayLike, p: ThrusterYawParams) -> np.ndarray:
    """Yaw moment N (N m, positive bow to starboard) of the lateral thrusters commanded
    ``volts`` (..., 2) = [bow, stern] V: x_bow F_bow + x_stern F_stern."""
    v = np.asarray(volts, float)
    if v.shape[-1:] != (2,):
        raise ValueError(f"thruster volts must have shape (..., 2) = [bow, stern] V, got "
                         f"{v.shape}")
    f = thruster_force(v, p)
    return p.thruster_x_m[0] * f[..., 0] + p.thruster_x_m[1] * f[..., 1]


def thruster_derivative(y: ArrayLike, moment_nm: ArrayLike, u_mps: ArrayLike,
                        p: ThrusterYawParams) -> np.ndarray:
    """dy/dt (..., 2) = (r, r') for state y (..., 2) under the yaw moment ``moment_nm``
    (...,) N m at surge speed through the water ``u_mps`` (...,) m/s."""
    y = np.asarray(y, float)
    r = y[..., 1]
    d = p.damping_n_m_s + p.surge_damping_n_s2 * np.abs(np.asarray(u_mps, float))
    rdot = _yaw_accel(r, np.asarray(moment_nm, float), p.inertia_kg_m2, d,
                      p.quad_damping_n_m_s2)
    return np.stack(np.broadcast_arrays(r, rdot), axis=-1)


def thruster_step(y: ArrayLike, volts: ArrayLike, u_mps: ArrayLike, dt: float,
                  p: ThrusterYawParams, substeps: int = 10) -> np.ndarray:
    """State after ``dt`` s with the lateral thruster volts (..., 2) = [bow, stern] and the
    surge speed ``u_mps`` (m/s through the water) held: ``substeps`` RK4 steps."""
    u = np.asarray(u_mps, float)
    if not np.all(np.isfinite(u)):
        raise ValueError(f"u_mps must be finite (m/s), got {u_mps!r}")
    m = thruster_moment(volts, p)
    return _integrate(np.asarray(y, float), lambda s: thruster_derivative(s, m, u, p), dt,
                      substeps)


def thruster_steady_rate(p: ThrusterYawParams, moment_nm: float, u_mps: float = 0.0
                         ) -> float:
    """Steady yaw rate (rad/s) under a constant moment (N m) at surge speed ``u_mps``."""
    return _steady(moment_nm, p.damping_n_m_s + p.surge_damping_n_s2 * abs(u_mps),
                   p.quad_damping_n_m_s2)
