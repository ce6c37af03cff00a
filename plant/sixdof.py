"""The 6-DOF nonlinear model of the NPS Phoenix (dissertation ch. II eq. 2.87-2.91, App. A).

Frames: NED earth axes (north, east, down; the scenario's seabed origin), body axes x
forward, y starboard, z down at the body origin; Euler angles roll phi, pitch theta, yaw psi
(rad, "roll, pitch, yaw" Tait-Bryan order, ch. II.B.2; psi clockwise from north, NOT wrapped).

State (..., 16), indices below: [north, east, down (m), phi, theta, psi (rad), u, v, w (m/s,
body, over ground), p, q, r (rad/s, body), n_port, n_stbd (rev/s), F_port, F_stbd (m/s^2)].
F_i is shaft i's generalised thrust of the surge model (plant.surge: "units of an
acceleration"); the hull feels the force (m - X_udot) F_i along body x.

Actuators (..., 10), held over a step (zero-order hold): [V_port, V_stbd (motor volts),
bow-lateral, stern-lateral, bow-vertical, stern-vertical (tunnel thruster volts; positive =
thrust to starboard / down), rudder_bow, rudder_stern, plane_bow, plane_stern (rad)].
Sign convention of the surfaces: a positive deflection of either rudder yaws the bow to
starboard (+r) and of either plane pitches the bow up (+q); bow and stern deflected together
give a pure moment. (SUBmodel.h has the stern rudder's side force and the stern plane's
moment with the other sign of deflection; plant.yaw flies both rudders with one delta.)
Surfaces stop at +/-0.4 rad and thruster/motor volts at the 24 V battery: beyond that the
input saturates (the actuator's physics), as plant.propulsion's drives do.

Water: the particle velocity v_f and acceleration a_f (NED, m/s and m/s^2, current
included) at the vehicle, ``water(t) -> (v_f, a_f)`` sampled at every RK4 stage time (or a
pair held over the step). Body-frame relative velocity nu_r = nu - [R^T v_f, 0]; the water
is irrotational (no angular part).

Equation of motion (M = M_RB + M_A, both constant and symmetric)::

    M nu' = tau_hyd(nu_r) + tau_ctrl + g(eta) - C_RB(nu) nu
            + M_A [R^T a_f - omega x R^T v_f ; 0]         (added mass on the relative accel.)
            + [rho Vol R^T a_f ; r_B x rho Vol R^T a_f]    (Froude-Krylov, at the CB)
    north', east', down' = R nu_1;  (phi, theta, psi)' = T(phi, theta) omega   (eq. 2.11)
    n_i' = (n_ss(V_i) - n_i) / tau_m                    (plant.propulsion's shaft lag)
    F_i' = (c_i eta(n_i) (beta/2 n_i|n_i| + gamma/2 |n_i| u_r) - F_i) / tau   (plant.surge)

Over ground, M_RB nu' + C_RB(nu) nu is the rigid body's exact inertial reaction, and with
M_A acting on the relative acceleration the wave terms are eq. 2.87's: for a neutrally
buoyant hull (rho Vol = m) the fluid acceleration drops out of the translational
relative-velocity equations and still drives the moments (CG and CB apart), as ch. II.H
says; a buoyant hull adds the buoyancy-mismatch excitation (rho Vol - m) a_f.

Terms (coefficients: plant.hull, sources there; r_n = 1/2 rho L^n, rho the sea's density
``vehicle.surge.rho``):

* rigid body: m, Ixx/Iyy/Izz about the origin, CG r_G and CB r_B offsets (App. A);
  C_RB from M_RB (Fossen's parametrisation, skew: no work);
* added mass M_A: X_udot (the surge model's, plant.surge.SurgeParams.added_mass), Y_vdot,
  Z_wdot, K_pdot, M_qdot, N_rdot, and the couplings Y_rdot = N_vdot, Z_qdot = M_wdot;
  ASSUMPTION (stated): no added-mass Coriolis C_A - the Phoenix derivative set, like the
  Healey-Lienard NPS AUV model it follows (MSS npsauv.m), lumps the Munk terms into its
  measured derivatives (with its N_uv = M_uw = 0 a separate C_A would make a Munk moment
  nothing opposes);
* surge: the identified Table 4.1 drag alpha (m - X_udot) u_r|u_r| (replaces SUBmodel's
  C_d0, the identified value for this very vehicle) and the surfaces' drag X_uu delta^2;
* lift of the hull (the state-dependent "lift matrix" of eq. 2.74): Y_uv |u_r| v_r,
  Z_uw |u_r| w_r; rate damping K_up |u_r| p, K_p p, K_pp p|p|, M_uq |u_r| q, M_q q,
  M_qq q|q|, N_ur |u_r| r, N_r r, N_rr r|r| (|u_r|: damping astern too, as plant.yaw);
* cross-flow drag of the box hull (eq. 2.72): -1/2 rho C_dy H L v_r|v_r| and
  -1/2 rho C_dz B L w_r|w_r|; ASSUMPTION (stated): translational only - the rotational
  cross-flow is SUBmodel's N_rr / M_qq, not integrated a second time;
* restoring g(eta): weight W = m g at r_G, buoyancy B = W + net_buoyancy at r_B;
* control: twin propellers at y = -/+0.10 m (their thrust difference yaws), four tunnel
  thrusters with plant.yaw's force law F_24 V|V|/24^2 (lateral x = +/-0.585 m, vertical
  x = +/-0.432 m), rudders and planes Y_uu delta, Z_uu delta x u_r|u_r| at x = +0.283 L
  (bow) and -0.377 L (stern). ASSUMPTION: thruster force independent of forward speed.

Reductions (tests/plant/test_sixdof.py): with only surge free (``free_dof``), the surge
equation is plant.surge's eq. 2.94 exactly (same alpha, beta, gamma, tau, X_udot and the
buoyancy-mismatch gain k_b); with only yaw free, the yaw equation is plant.yaw's.

Pitch singularity: the Euler-rate matrix T has 1/cos(theta). |cos(theta)| is floored at
:data:`COS_THETA_MIN` (1e-3, i.e. |theta| within 0.057 deg of 90 deg) with its sign kept:
the derivative stays finite and the integration goes on; :func:`near_singularity` tells
when it is in force. The Phoenix never pitches near 90 deg (restoring zG), so this only
guards the arithmetic.

Implementation: one compiled kernel (numba; ``_rhs`` / ``_integrate``, ``.py_func`` is the
same code interpreted, used by bench/bench_sixdof.py) loops over the leading batch axis;
the Python wrapper checks and broadcasts the inputs and samples the water.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numba
import numpy as np
from numpy.typing import ArrayLike

from plant import hull, propulsion, yaw
from plant.checks import finite, finite_float
from plant.propulsion import Failures
from plant.vehicle import NO_FAILURES, VehicleParams, shaft_targets

STATE_SIZE = 16
(NORTH, EAST, DOWN, PHI, THETA, PSI, U, V, W, P, Q, R, N_PORT, N_STBD, F_PORT,
 F_STBD) = range(STATE_SIZE)
"""Indices into the 6-DOF state."""
STATE_NAMES = ("north", "east", "down", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
               "n_port", "n_stbd", "F_port", "F_stbd")

ACTUATOR_SIZE = 10
(V_PORT, V_STBD, THR_BOW_LAT, THR_STERN_LAT, THR_BOW_VERT, THR_STERN_VERT, RUDDER_BOW,
 RUDDER_STERN, PLANE_BOW, PLANE_STERN) = range(ACTUATOR_SIZE)
"""Indices into the actuator input."""
ACTUATOR_NAMES = ("v_port", "v_stbd", "bow_lateral_v", "stern_lateral_v", "bow_vertical_v",
                  "stern_vertical_v", "rudder_bow_rad", "rudder_stern_rad", "plane_bow_rad",
                  "plane_stern_rad")

DOF_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")
COS_THETA_MIN = 1e-3
"""Floor of |cos(theta)| in the Euler-rate kinematics (the pitch-singularity guard)."""

Water = Callable[[float], tuple[ArrayLike, ArrayLike]]
"""``t (s) -> (particle velocity NED (..., 3) m/s, acceleration NED (..., 3) m/s^2)``."""

# packed parameter vector (the kernel's view of SixDofParams)
(_M, _A11, _ALPHA, _BETA, _GAMMA, _TAU, _ASTERN, _WEIGHT, _BUOY, _RHOVOL, _XG, _YG, _ZG, _XB,
 _YB, _ZB, _IX, _IY, _IZ, _XFIN, _YUV, _YCF, _YDR, _ZUW, _ZCF, _ZDP, _KUP, _KP, _KPP, _MUQ,
 _MQ, _MQQ, _NUR, _NR, _NRR, _XBOW, _XSTERN, _YPORT, _YSTBD, _XBLT, _XSLT, _XBVT, _XSVT,
 _TAUM_P, _TAUM_S, _NPARAM) = range(46)


def _skew(a) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@dataclass(frozen=True)
class SixDofParams:
    """Parameters of the 6-DOF model (module docstring; numbers from plant.hull).

    vehicle: the surge model (alpha, beta, gamma, tau, mass, X_udot, net buoyancy, rho,
    astern efficiency) and the two shafts - the very parameters of plant.vehicle.
    thrusters: the tunnel thrusters' force law (plant.yaw.ThrusterYawParams: force at the
    reference voltage, voltage limit; its lateral stations). free_dof: which of
    (surge, sway, heave, roll, pitch, yaw) move; a held one keeps its velocity (the
    reductions of the module docstring). Geometry in m, inertia in kg m^2."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    thrusters: yaw.ThrusterYawParams = field(default_factory=yaw.thrusters)
    length_m: float = hull.LENGTH_M
    inertia_kg_m2: tuple[float, float, float] = hull.INERTIA_KG_M2
    r_g_m: tuple[float, float, float] = hull.R_G_M
    r_b_m: tuple[float, float, float] = hull.R_B_M
    height_m: float = hull.HEIGHT_M
    beam_m: float = hull.BEAM_M
    fin_limit_rad: float = hull.RUDDER_LIMIT_RAD
    free_dof: tuple[bool, bool, bool, bool, bool, bool] = (True,) * 6

    def __post_init__(self) -> None:
        if len(self.free_dof) != 6:
            raise ValueError(f"free_dof: need 6 flags {DOF_NAMES}, got {self.free_dof!r}")
        for name in ("length_m", "height_m", "beam_m", "fin_limit_rad"):
            finite_float(f"SixDofParams.{name}", getattr(self, name), positive=True)
        for name in ("inertia_kg_m2", "r_g_m", "r_b_m"):
            finite(f"SixDofParams.{name}", getattr(self, name), last_dim=3)

    @property
    def rho(self) -> float:
        return self.vehicle.surge.rho

    def scale(self, n: int) -> float:
        """1/2 rho L^n (the nondimensionalisation of plant.hull's derivatives)."""
        return 0.5 * self.rho * self.length_m ** n

    @property
    def weight_n(self) -> float:
        return self.vehicle.surge.mass * hull.G

    @property
    def buoyancy_n(self) -> float:
        return self.weight_n + self.vehicle.surge.net_buoyancy_n

    @cached_property
    def rigid_body_mass(self) -> np.ndarray:
        """M_RB (6x6) about the body origin."""
        m = self.vehicle.surge.mass
        s = _skew(self.r_g_m)
        out = np.zeros((6, 6))
        out[:3, :3] = m * np.eye(3)
        out[:3, 3:] = -m * s
        out[3:, :3] = m * s
        out[3:, 3:] = np.diag(self.inertia_kg_m2)
        return out

    @cached_property
    def added_mass(self) -> np.ndarray:
        """M_A (6x6), positive definite: minus the added-mass derivatives, scaled."""
        r3, r4, r5 = self.scale(3), self.scale(4), self.scale(5)
        a = np.diag([self.vehicle.surge.added_mass, -hull.Y_VDOT * r3, -hull.Z_WDOT * r3,
                     -hull.K_PDOT * r5, -hull.M_QDOT * r5, -hull.N_RDOT * r5])
        a[1, 5] = a[5, 1] = -hull.Y_RDOT * r4
        a[2, 4] = a[4, 2] = -hull.Z_QDOT * r4
        return a

    @cached_property
    def mass_matrix(self) -> np.ndarray:
        """M = M_RB + M_A."""
        return self.rigid_body_mass + self.added_mass

    @cached_property
    def inverse_mass(self) -> np.ndarray:
        """M^-1 restricted to the free DOF (rows and columns of held DOF are zero)."""
        free = np.flatnonzero(np.asarray(self.free_dof, bool))
        out = np.zeros((6, 6))
        if free.size:
            out[np.ix_(free, free)] = np.linalg.inv(self.mass_matrix[np.ix_(free, free)])
        return out

    @cached_property
    def packed(self) -> np.ndarray:
        """The kernel's parameter vector (indices ``_M`` ...)."""
        s, v = self.vehicle.surge, self.vehicle
        r2, r3, r4, r5 = (self.scale(n) for n in (2, 3, 4, 5))
        L = self.length_m
        p = np.zeros(_NPARAM)
        p[_M], p[_A11] = s.mass, s.added_mass
        p[_ALPHA], p[_BETA], p[_GAMMA], p[_TAU] = s.alpha, s.beta, s.gamma, s.tau
        p[_ASTERN] = s.astern_efficiency
        p[_WEIGHT], p[_BUOY] = self.weight_n, self.buoyancy_n
        p[_RHOVOL] = self.buoyancy_n / hull.G
        p[_XG], p[_YG], p[_ZG] = self.r_g_m
        p[_XB], p[_YB], p[_ZB] = self.r_b_m
        p[_IX], p[_IY], p[_IZ] = self.inertia_kg_m2
        p[_XFIN] = r2 * hull.X_UU_DELTA2
        p[_YUV], p[_YCF], p[_YDR] = (r2 * hull.Y_UV, 0.5 * self.rho * hull.C_DY * self.height_m
                                     * L, r2 * hull.Y_UU_DELTA_R)
        p[_ZUW], p[_ZCF], p[_ZDP] = (r2 * hull.Z_UW, 0.5 * self.rho * hull.C_DZ * self.beam_m
                                     * L, r2 * hull.Z_UU_DELTA_P)
        p[_KUP], p[_KP], p[_KPP] = r4 * hull.K_UP, r5 * hull.K_P, r5 * hull.K_PP
        p[_MUQ], p[_MQ], p[_MQQ] = r4 * hull.M_UQ, r5 * hull.M_Q, r5 * hull.M_QQ
        p[_NUR], p[_NR], p[_NRR] = r4 * hull.N_UR, r5 * hull.N_R, r5 * hull.N_RR
        p[_XBOW], p[_XSTERN] = hull.RUDDER_ARMS_L[0] * L, -hull.RUDDER_ARMS_L[1] * L
        p[_YPORT], p[_YSTBD] = hull.PROPELLER_Y_M
        p[_XBLT], p[_XSLT] = self.thrusters.thruster_x_m
        p[_XBVT], p[_XSVT] = hull.VERTICAL_THRUSTER_X_M
        p[_TAUM_P], p[_TAUM_S] = v.port.time_constant_s, v.starboard.time_constant_s
        p.setflags(write=False)
        return p


DEFAULT_PARAMS = SixDofParams()
"""The Phoenix as published (immutable; its matrices are computed once)."""


# ------------------------------------------------------------------ the compiled kernel


@numba.njit(cache=True)
def _rhs(y, nss, fac, forces, fins, vf, af, prm, ma, minv, out):
    """dy/dt of one vehicle into ``out`` (16,). nss: steady shaft speeds (2,); fac: thrust
    factors (2,); forces: tunnel thruster forces N [bow-lat, stern-lat, bow-vert,
    stern-vert]; fins: [rudder bow, rudder stern, plane bow, plane stern] rad (limited);
    vf, af: water velocity / acceleration NED (3,); prm: packed parameters; ma: M_A;
    minv: M^-1 of the free DOF."""
    cph, sph = math.cos(y[3]), math.sin(y[3])
    cth, sth = math.cos(y[4]), math.sin(y[4])
    cps, sps = math.cos(y[5]), math.sin(y[5])
    # R: body -> NED
    r00, r01, r02 = cps * cth, -sps * cph + cps * sth * sph, sps * sph + cps * cph * sth
    r10, r11, r12 = sps * cth, cps * cph + sph * sth * sps, -cps * sph + sth * sps * cph
    r20, r21, r22 = -sth, cth * sph, cth * cph
    u, v, w, p, q, r = y[6], y[7], y[8], y[9], y[10], y[11]
    # water in body axes, R^T v_f and R^T a_f
    fu = r00 * vf[0] + r10 * vf[1] + r20 * vf[2]
    fv = r01 * vf[0] + r11 * vf[1] + r21 * vf[2]
    fw = r02 * vf[0] + r12 * vf[1] + r22 * vf[2]
    au = r00 * af[0] + r10 * af[1] + r20 * af[2]
    av = r01 * af[0] + r11 * af[1] + r21 * af[2]
    aw = r02 * af[0] + r12 * af[1] + r22 * af[2]
    ur, vr, wr = u - fu, v - fv, w - fw
    aur = abs(ur)
    uu = ur * aur
    fp, fs = y[14], y[15]
    m = prm[_M]
    mx = m + prm[_A11]
    dbr, dsr, dbp, dsp = fins[0], fins[1], fins[2], fins[3]
    # --- hydrodynamic and control forces
    t0 = mx * (prm[_ALPHA] * uu + fp + fs) + prm[_XFIN] * uu * (
        dbr * dbr + dsr * dsr + dbp * dbp + dsp * dsp)
    yb, ys = prm[_YDR] * uu * dbr, -prm[_YDR] * uu * dsr
    t1 = prm[_YUV] * aur * vr - prm[_YCF] * vr * abs(vr) + yb + ys + forces[0] + forces[1]
    zb, zs = prm[_ZDP] * uu * dbp, -prm[_ZDP] * uu * dsp
    t2 = prm[_ZUW] * aur * wr - prm[_ZCF] * wr * abs(wr) + zb + zs + forces[2] + forces[3]
    t3 = prm[_KUP] * aur * p + prm[_KP] * p + prm[_KPP] * p * abs(p)
    t4 = (prm[_MUQ] * aur * q + prm[_MQ] * q + prm[_MQQ] * q * abs(q)
          - prm[_XBOW] * zb - prm[_XSTERN] * zs - prm[_XBVT] * forces[2]
          - prm[_XSVT] * forces[3])
    t5 = (prm[_NUR] * aur * r + prm[_NR] * r + prm[_NRR] * r * abs(r)
          + prm[_XBOW] * yb + prm[_XSTERN] * ys + prm[_XBLT] * forces[0]
          + prm[_XSLT] * forces[1] - mx * (prm[_YPORT] * fp + prm[_YSTBD] * fs))
    # --- restoring: W at r_G, B at r_B; s = R^T e3 (down in body axes)
    s0, s1, s2 = r20, r21, r22
    wt, bu = prm[_WEIGHT], prm[_BUOY]
    xg, yg, zg = prm[_XG], prm[_YG], prm[_ZG]
    xb, yb_, zb_ = prm[_XB], prm[_YB], prm[_ZB]
    t0 += (wt - bu) * s0
    t1 += (wt - bu) * s1
    t2 += (wt - bu) * s2
    t3 += wt * (yg * s2 - zg * s1) - bu * (yb_ * s2 - zb_ * s1)
    t4 += wt * (zg * s0 - xg * s2) - bu * (zb_ * s0 - xb * s2)
    t5 += wt * (xg * s1 - yg * s0) - bu * (xb * s1 - yb_ * s0)
    # --- Froude-Krylov: rho Vol a_f at the CB
    rv = prm[_RHOVOL]
    k0, k1, k2 = rv * au, rv * av, rv * aw
    t0 += k0
    t1 += k1
    t2 += k2
    t3 += yb_ * k2 - zb_ * k1
    t4 += zb_ * k0 - xb * k2
    t5 += xb * k1 - yb_ * k0
    # --- added mass on the fluid's acceleration seen in the body: R^T a_f - omega x R^T v_f
    d0 = au - (q * fw - r * fv)
    d1 = av - (r * fu - p * fw)
    d2 = aw - (p * fv - q * fu)
    # --- rigid-body Coriolis: a = m (nu1 + omega x r_G), b = m r_G x nu1 + I0 omega
    a0 = m * (u + q * zg - r * yg)
    a1 = m * (v + r * xg - p * zg)
    a2 = m * (w + p * yg - q * xg)
    b0 = m * (yg * w - zg * v) + prm[_IX] * p
    b1 = m * (zg * u - xg * w) + prm[_IY] * q
    b2 = m * (xg * v - yg * u) + prm[_IZ] * r
    t0 -= q * a2 - r * a1
    t1 -= r * a0 - p * a2
    t2 -= p * a1 - q * a0
    t3 -= (v * a2 - w * a1) + (q * b2 - r * b1)
    t4 -= (w * a0 - u * a2) + (r * b0 - p * b2)
    t5 -= (u * a1 - v * a0) + (p * b1 - q * b0)
    tau = (t0 + ma[0, 0] * d0 + ma[0, 1] * d1 + ma[0, 2] * d2,
           t1 + ma[1, 0] * d0 + ma[1, 1] * d1 + ma[1, 2] * d2,
           t2 + ma[2, 0] * d0 + ma[2, 1] * d1 + ma[2, 2] * d2,
           t3 + ma[3, 0] * d0 + ma[3, 1] * d1 + ma[3, 2] * d2,
           t4 + ma[4, 0] * d0 + ma[4, 1] * d1 + ma[4, 2] * d2,
           t5 + ma[5, 0] * d0 + ma[5, 1] * d1 + ma[5, 2] * d2)
    for j in range(6):  # nu' = M^-1 tau (free DOF only)
        acc = 0.0
        for i in range(6):
            acc += minv[j, i] * tau[i]
        out[6 + j] = acc
    # --- kinematics (eq. 2.8, 2.11) with the pitch guard
    out[0] = r00 * u + r01 * v + r02 * w
    out[1] = r10 * u + r11 * v + r12 * w
    out[2] = r20 * u + r21 * v + r22 * w
    c = cth if abs(cth) >= COS_THETA_MIN else math.copysign(COS_THETA_MIN, cth)
    qr = q * sph + r * cph
    out[3] = p + qr * sth / c
    out[4] = q * cph - r * sph
    out[5] = qr / c
    # --- shafts and thrust lag (plant.propulsion, plant.surge)
    out[12] = (nss[0] - y[12]) / prm[_TAUM_P]
    out[13] = (nss[1] - y[13]) / prm[_TAUM_S]
    for i in range(2):
        n = y[12 + i]
        eta = prm[_ASTERN] if n < 0.0 else 1.0
        drive = 0.5 * fac[i] * eta * abs(n) * (prm[_BETA] * n + prm[_GAMMA] * ur)
        out[14 + i] = (drive - y[14 + i]) / prm[_TAU]


@numba.njit(cache=True)
def _integrate(y0, nss, fac, forces, fins, water, prm, ma, minv, h, substeps):
    """``substeps`` RK4 steps of h (s) for every vehicle b of the batch: y0 (B, 16),
    nss/fac (B, 2), forces/fins (B, 4), water (B, 2*substeps + 1, 6) = [v_f, a_f] NED at
    the stage times t0 + j h/2."""
    nb = y0.shape[0]
    out = np.empty_like(y0)
    k1 = np.empty(16)
    k2 = np.empty(16)
    k3 = np.empty(16)
    k4 = np.empty(16)
    tmp = np.empty(16)
    for b in range(nb):
        y = y0[b].copy()
        for k in range(substeps):
            w0, w1, w2 = water[b, 2 * k], water[b, 2 * k + 1], water[b, 2 * k + 2]
            _rhs(y, nss[b], fac[b], forces[b], fins[b], w0[:3], w0[3:], prm, ma, minv, k1)
            for i in range(16):
                tmp[i] = y[i] + 0.5 * h * k1[i]
            _rhs(tmp, nss[b], fac[b], forces[b], fins[b], w1[:3], w1[3:], prm, ma, minv, k2)
            for i in range(16):
                tmp[i] = y[i] + 0.5 * h * k2[i]
            _rhs(tmp, nss[b], fac[b], forces[b], fins[b], w1[:3], w1[3:], prm, ma, minv, k3)
            for i in range(16):
                tmp[i] = y[i] + h * k3[i]
            _rhs(tmp, nss[b], fac[b], forces[b], fins[b], w2[:3], w2[3:], prm, ma, minv, k4)
            for i in range(16):
                y[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        out[b] = y
    return out


# ------------------------------------------------------------------ the Python interface


STILL_WATER = (np.zeros(3), np.zeros(3))
"""No waves, no current: a (velocity, acceleration) NED pair for :func:`step`."""
STILL_WATER[0].setflags(write=False)
STILL_WATER[1].setflags(write=False)


def steady_current(current_ned: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """A uniform steady current (m/s NED) as a (velocity, acceleration) pair."""
    return finite("current_ned", current_ned, last_dim=3), np.zeros(3)


def actuators(v_port: float = 0.0, v_stbd: float = 0.0, lateral_v=(0.0, 0.0),
              vertical_v=(0.0, 0.0), rudders_rad=(0.0, 0.0), planes_rad=(0.0, 0.0)
              ) -> np.ndarray:
    """An actuator vector (10,): motor volts, [bow, stern] lateral and vertical thruster
    volts, [bow, stern] rudder and plane angles (rad)."""
    return np.array([v_port, v_stbd, *lateral_v, *vertical_v, *rudders_rad, *planes_rad],
                    dtype=float)


def initial_state(north: float = 0.0, east: float = 0.0, down: float = 0.0,
                  attitude=(0.0, 0.0, 0.0), velocity=(0.0,) * 6,
                  shaft_speeds=(0.0, 0.0), thrust=(0.0, 0.0)) -> np.ndarray:
    """A state vector (16,); attitude (phi, theta, psi) rad, velocity [u, v, w, p, q, r]
    over ground in body axes, shaft speeds rev/s, thrust states m/s^2 [port, stbd]."""
    y = np.array([north, east, down, *attitude, *velocity, *shaft_speeds, *thrust], float)
    return finite("state", y, last_dim=STATE_SIZE)


def trim_attitude(params: SixDofParams | None = None) -> tuple[float, float]:
    """(phi, theta) rad at which weight and buoyancy exert no moment on a neutrally
    buoyant hull at rest: the CG straight below the CB, R^T e3 parallel to r_G - r_B.
    App. A's y_G = 3 mm against z_G = 12.8 mm gives a static heel of 13 deg to starboard."""
    p = DEFAULT_PARAMS if params is None else params
    d = np.asarray(p.r_g_m) - np.asarray(p.r_b_m)
    if not np.any(d):
        return 0.0, 0.0
    d = d / np.linalg.norm(d)
    return math.atan2(d[1], d[2]), -math.asin(d[0])


def rotation(attitude: ArrayLike) -> np.ndarray:
    """R (..., 3, 3) body -> NED for attitude (..., 3) = (phi, theta, psi) rad."""
    a = np.asarray(attitude, float)
    cph, cth, cps = np.cos(a[..., 0]), np.cos(a[..., 1]), np.cos(a[..., 2])
    sph, sth, sps = np.sin(a[..., 0]), np.sin(a[..., 1]), np.sin(a[..., 2])
    rows = [[cps * cth, -sps * cph + cps * sth * sph, sps * sph + cps * cph * sth],
            [sps * cth, cps * cph + sph * sth * sps, -cps * sph + sth * sps * cph],
            [-sth, cth * sph, cth * cph]]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def near_singularity(state: ArrayLike) -> np.ndarray:
    """True where the pitch guard is in force (|cos theta| < COS_THETA_MIN)."""
    return np.abs(np.cos(np.asarray(state, float)[..., THETA])) < COS_THETA_MIN


def relative_velocity(state: ArrayLike, water_velocity_ned: ArrayLike) -> np.ndarray:
    """[u_r, v_r, w_r] (..., 3) m/s: the hull's velocity through the water, body axes."""
    y = np.asarray(state, float)
    rt = np.swapaxes(rotation(y[..., PHI:PSI + 1]), -1, -2)
    vfb = np.einsum("...ij,...j->...i", rt, np.asarray(water_velocity_ned, float))
    return y[..., U:W + 1] - vfb


def energy(state: ArrayLike, params: SixDofParams | None = None) -> np.ndarray:
    """Mechanical energy (J) in still water: kinetic 1/2 nu^T M nu (rigid body + added
    mass) plus the potential of weight and buoyancy about the origin's depth,
    -(W r_G - B r_B) . R^T e3 - (W - B) down. No input and no water: never increases."""
    p = DEFAULT_PARAMS if params is None else params
    y = np.asarray(state, float)
    nu = y[..., U:R + 1]
    kin = 0.5 * np.einsum("...i,ij,...j->...", nu, p.mass_matrix, nu)
    s = rotation(y[..., PHI:PSI + 1])[..., 2, :]
    arm = p.weight_n * np.asarray(p.r_g_m) - p.buoyancy_n * np.asarray(p.r_b_m)
    pot = -(s @ arm) - (p.weight_n - p.buoyancy_n) * y[..., DOWN]
    return kin + pot


def _water_samples(water, t: float, h: float, substeps: int) -> np.ndarray:
    """[v_f, a_f] NED at the 2*substeps + 1 stage times t + j h/2, shape
    (..., 2S+1, 6) with the water's own batch shape (() for one point); an array of that
    shape is taken as the samples themselves."""
    n = 2 * substeps + 1
    if isinstance(water, np.ndarray):
        if water.shape[-2:] != (n, 6):
            raise ValueError(f"water: samples need shape (..., {n}, 6) for {substeps} "
                             f"substeps, got {water.shape}")
        if not np.all(np.isfinite(water)):
            raise ValueError(f"water: non-finite particle velocity/acceleration near t={t}")
        return water
    if callable(water):
        samples = [water(t + 0.5 * h * j) for j in range(n)]
    else:
        samples = [water]
    vel0, acc0 = samples[0]
    shape = np.broadcast_shapes(np.shape(vel0), np.shape(acc0))
    if shape[-1:] != (3,):
        raise ValueError(f"water: velocity and acceleration need 3 NED components each, got "
                         f"shapes {np.shape(vel0)}, {np.shape(acc0)}")
    arr = np.empty(shape[:-1] + (len(samples), 6))
    for j, (vel, acc) in enumerate(samples):
        arr[..., j, :3] = vel
        arr[..., j, 3:] = acc
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"water: non-finite particle velocity/acceleration near t={t}")
    if len(samples) == 1:
        arr = np.broadcast_to(arr, shape[:-1] + (n, 6))
    return arr


def step(state: ArrayLike, actuators: ArrayLike, water: Water | tuple = STILL_WATER,
         params: SixDofParams | None = None, dt: float = 0.125, t: float = 0.0,
         substeps: int = 10, failures: Failures = NO_FAILURES,
         thrust_loss: ArrayLike = (0.0, 0.0)) -> np.ndarray:
    """Advance the state (..., 16) from ``t`` over ``dt`` (s) with ``actuators`` (..., 10)
    held: ``substeps`` RK4 steps of dt/substeps, the water sampled at every stage time.

    ``water``: :data:`Water` callable, a (velocity, acceleration) NED pair held over the
    step, or the samples [v_f, a_f] (..., 2*substeps + 1, 6) at the stage times t + j h/2;
    ``failures`` / ``thrust_loss`` per shaft [port, starboard] (plant.propulsion).
    Voltages beyond the drives' limits and surfaces beyond +/-fin_limit_rad saturate;
    NaN/inf, a wrong shape or dt <= 0 raise ValueError naming the argument."""
    p = DEFAULT_PARAMS if params is None else params
    y = finite("state", state, last_dim=STATE_SIZE)
    a = finite("actuators", actuators, last_dim=ACTUATOR_SIZE)
    dt = finite_float("dt", dt, positive=True)
    t = finite_float("t", t)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps: must be an integer >= 1, got {substeps!r}")
    failures = tuple(propulsion.as_failure("failures", f) for f in failures)
    factors = propulsion.thrust_factors(failures, thrust_loss)
    batch = np.broadcast_shapes(y.shape[:-1], a.shape[:-1])
    nss = shaft_targets(a[..., V_PORT:V_STBD + 1], p.vehicle, failures)
    forces = yaw.thruster_force(a[..., THR_BOW_LAT:THR_STERN_VERT + 1], p.thrusters)
    fins = np.clip(a[..., RUDDER_BOW:], -p.fin_limit_rad, p.fin_limit_rad)
    h = dt / substeps
    wat = _water_samples(water, t, h, substeps)
    batch = np.broadcast_shapes(batch, wat.shape[:-2])
    flat = math.prod(batch)

    def rows(x: np.ndarray, trailing: tuple[int, ...]) -> np.ndarray:
        if x.shape != batch + trailing:
            x = np.broadcast_to(x, batch + trailing)
        return np.ascontiguousarray(x.reshape((flat,) + trailing))

    out = _integrate(rows(y, (STATE_SIZE,)), rows(nss, (2,)), rows(factors, (2,)),
                     rows(forces, (4,)), rows(fins, (4,)), rows(wat, wat.shape[-2:]),
                     p.packed, p.added_mass, p.inverse_mass, h, substeps)
    return out.reshape(batch + (STATE_SIZE,))


def derivative(state: ArrayLike, actuators: ArrayLike, water_velocity_ned: ArrayLike = (0, 0, 0),
               water_acceleration_ned: ArrayLike = (0, 0, 0),
               params: SixDofParams | None = None, failures: Failures = NO_FAILURES,
               thrust_loss: ArrayLike = (0.0, 0.0)) -> np.ndarray:
    """dy/dt (16,) of one vehicle state (16,) with ``actuators`` (10,) and the water at
    the vehicle (NED m/s, m/s^2). The kernel of :func:`step`, for tests and analysis."""
    p = DEFAULT_PARAMS if params is None else params
    y = finite("state", state, last_dim=STATE_SIZE)
    a = finite("actuators", actuators, last_dim=ACTUATOR_SIZE)
    if y.ndim != 1 or a.ndim != 1:
        raise ValueError("derivative: one vehicle (state (16,), actuators (10,)); use step "
                         "for a batch")
    failures = tuple(propulsion.as_failure("failures", f) for f in failures)
    out = np.zeros(STATE_SIZE)
    _rhs(y, shaft_targets(a[:2], p.vehicle, failures),
         propulsion.thrust_factors(failures, thrust_loss),
         np.asarray(yaw.thruster_force(a[2:6], p.thrusters), float),
         np.clip(a[6:], -p.fin_limit_rad, p.fin_limit_rad),
         finite("water_velocity_ned", water_velocity_ned, last_dim=3),
         finite("water_acceleration_ned", water_acceleration_ned, last_dim=3),
         p.packed, p.added_mass, p.inverse_mass, out)
    return out
