"""The NPS Phoenix hull: one table of its published numbers, shared by every vehicle model.

:mod:`plant.sixdof` (the 6-DOF model), :mod:`plant.yaw` (its hovering/rudder yaw reduction)
and :mod:`plant.surge` (its surge reduction) take their coefficients from here; nothing
else types these numbers. Units SI; body axes x forward, y starboard, z down; angles rad.

Sources (quoted in reference/phoenix-6dof.md and phoenix-facts.md sec. 5):

* [A]  dissertation Appendix A (physical parameters, control inputs and their limits);
* [S]  NPSNET-IV ``SUBmodel.h`` "NPS AUV Phoenix" (line numbers as quoted), British-unit
  branch; its nondimensional derivatives use the 1/2 rho L^n convention (forces: velocity
  products x 1/2 rho L^2, velocity x rate x 1/2 rho L^3, rate products x 1/2 rho L^4;
  moments one power of L higher);
* [U]  NPSNET-IV ``UUVbody.cc`` line 1467 (the tunnel thrusters' V|V| law).

Derivatives are nondimensional (suffix-free names as in the file: ``N_RDOT`` is N_rdot').
Terms the Phoenix set leaves at zero ("these aren't in Bahrke thesis model") are absent.
"""

from __future__ import annotations

G = 9.80665
"""Standard gravity, m/s^2."""

# ---------------------------------------------------------------- scaling of [S]
RHO_KG_M3 = 999.8
"""Water density of [S] (1.94 slug/ft^3, fresh water), kg/m^3: the density of the yaw
model's coefficients (plant.yaw); the 6-DOF model scales with the scenario's sea."""
LENGTH_M = 2.2256
"""Hull length of [S] (87.625 in, line 139), m: the L of the 1/2 rho L^n scaling."""

# ---------------------------------------------------------------- rigid body [A]
MASS_KG = 197.2
"""Mass [A] (W = B = 1934.9 N)."""
INERTIA_KG_M2 = (3.66, 56.94, 61.01)
"""Ixx, Iyy, Izz about the body origin [A]; products of inertia 0."""
IZ_KG_M2 = INERTIA_KG_M2[2]
R_G_M = (0.003, 0.003, 0.0128)
"""Centre of gravity from the body origin [A] (zG > 0: below; the righting arm BG)."""
R_B_M = (0.003, 0.0, 0.0)
"""Centre of buoyancy from the body origin [A]."""

# ---------------------------------------------------------------- added mass [S]
X_UDOT = -2.82e-3  # line 176
Y_VDOT = -3.43e-2  # line 223
Y_RDOT = -1.78e-3  # line 227 (= N_VDOT: symmetric)
Z_WDOT = -9.34e-2  # line 253
Z_QDOT = -2.53e-3  # line 255 (= M_WDOT: symmetric)
K_PDOT = -2.4e-4  # line 284
M_QDOT = -6.25e-3  # line 322
N_RDOT = -4.7e-4  # line 369

# ---------------------------------------------------------------- damping and lift [S]
Y_UV = -1.07e-1  # line 230: sway lift of the hull, x |u_r| v_r
Z_UW = -7.844e-1  # line 259: heave lift, x |u_r| w_r
K_UP = -5.4e-3  # line 291
K_PP = -2.02e-2  # line 306 ("test value")
K_P = K_PP / 57.3  # line 311: the file's linear damping at 1 deg/s
M_UQ = -1.53e-2  # line 331
M_QQ = -7.00e-3  # line 351
M_Q = M_QQ / 57.3  # line 357
N_UR = -3.90e-3  # line 376: "surge-related yaw damping"
N_RR = -5.48e-3  # line 399
N_R = N_RR / 57.3  # line 410
C_DY = 0.5  # line 246: cross-flow drag coefficient, sway (box hull)
C_DZ = 0.6  # line 276: cross-flow drag coefficient, heave
HEIGHT_M = 0.79 * 0.3048
"""Main hull height H (0.79 ft, line 100), m: the side area H*L of the sway cross-flow."""
BEAM_M = 0.41
"""Hull beam, m - ASSUMPTION: not in the quoted sources; a round figure for the box hull
(about 1.7 x its height), used only for the plan area BEAM_M*L of the heave cross-flow."""

# ---------------------------------------------------------------- control surfaces [S], [A]
X_UU_DELTA2 = -1.018e-2
"""Drag of each deflected surface, x u_r|u_r| delta^2 (lines 195-197)."""
Y_UU_DELTA_R = 1.18e-2
"""Side force per rad of each rudder (bow, stern), x u_r|u_r| (lines 236-237)."""
Z_UU_DELTA_P = -2.11e-2
"""Heave force per rad of each plane (bow, stern), x u_r|u_r| (lines 265-266)."""
RUDDER_ARMS_L = (0.283, 0.377)
"""Bow and stern surface stations |x| / L (X_rb = +0.283 L, X_rs = -0.377 L; lines
192-193): the rudders' and the planes'."""
RUDDER_LIMIT_RAD = 0.4
"""Travel of every rudder and plane, rad [A]."""

# ---------------------------------------------------------------- propulsion [A], [S], [U]
PROPELLER_Y_M = (-0.10, 0.10)
"""Port and starboard main propeller y [A] (SUBmodel: +/-0.313 ft = 0.095 m)."""
SPEED_MPS = 2.0 * 0.3048
"""Steady forward speed of [S]'s speed_per_rpm (2 ft/s at 700 rpm, line 215), m/s."""
LATERAL_THRUSTER_X_M = (1.92 * 0.3048, -1.92 * 0.3048)
"""Bow and stern lateral tunnel thruster stations x, m (+/-1.92 ft, [S] 165-166; [A]
+/-0.585 m)."""
VERTICAL_THRUSTER_X_M = (0.432, -0.432)
"""Bow and stern vertical tunnel thruster stations x, m [A] ([S]: +/-1.41 ft = 0.430 m)."""
THRUSTER_FORCE_N = 22.25
"""Tunnel thruster force at the reference voltage, N: +/-22.25 N (5 lbf) each of the four
[A] ([U] line 1467 has 2.0 lbf = 8.90 N, presumably the smaller 3.5-in units)."""
THRUSTER_REF_V = 24.0
"""Reference (and battery-limit) voltage of the tunnel thruster force law, V."""
