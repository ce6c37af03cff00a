"""Case III / DCC surge controller: sliding mode control with measured-u_f feedforward.

Sliding surface of relative degree three on the position error e = X - X_d (dissertation
eq. 5.24; propeller speed reaches X through three integrations)::

    sigma = e'' + 2*lam*e' + lam^2*e                                   [m/s^2]

with, from the design model (firmware_sim.model) and only the measured u_f fed forward
(its derivatives dropped, "the station-keeping improvements associated with including all
components ... is very small", sec. V.J.3.b)::

    e'  = u_r + u_f - Xd'
    e'' = alpha*u_r|u_r| + F - Xd''

Differentiating once more and imposing the reaching law gives the equivalent command
(eq. 5.27 with the thrust-reduction term dropped, eq. 5.37)::

    beta*n|n| = F + tau*[ -2*alpha*|u_r|*(alpha*u_r|u_r| + F) - 2*lam*e'' - lam^2*e' + Xd''' ]
                - beta*eta*sat(sigma/phi)                                          (*)

and n = sign(.)*sqrt(|.|) ("using the signed square root of Equation 5.27").

Scaling of eta (the research item of phoenix-facts sec. 2)
----------------------------------------------------------
The text's own symbols did not survive ("Controller parameters which provided a balanced
design consisted of ( = 100, ( = 1.0, and ( = 0.5", V.J.3.b; "a controller gain parameter
of ( = 100, a high gain", VIII). Read literally as sigma' = -eta*sat(sigma/phi) with eta in
m/s^3, the boundary-layer dynamics inside phi have the rate eta/phi = 100 1/s; at the 8 Hz
loop of the DCC (T = 0.125 s, chapters VI, VIII) one tick multiplies sigma by
(1 - eta*T/phi) = -11.5, so the law chatters rail to rail for any eta/phi > 2/T = 16 1/s.
The design was explicitly "tuned ... to meet bandwidth requirements, limit propulsion
system oscillations and avoid chattering", and the firmware runs at 8 Hz, so that literal
reading cannot be the design that was flown.

This module therefore takes eta as the switching gain *of the control law that eq. 5.27 is
solved for*: the equation is an explicit expression for n|n| ("solve ... for the control
input", "the commanded control input is a function of ... the 'to-be computed' control
input"), and in the Slotine & Li (1991) form the text cites ("standard SMC techniques,
[Slotine 1991]") the robustness term is added to the computed input, u = u_eq - k*sat(s/phi).
Here u = n|n|, so eta carries the units of n|n| (rev^2/s^2), exactly as in (*); in terms of
the surface, sigma' = -(beta/tau)*eta*sat(sigma/phi). Consequences that agree with the text
without any fitting: eta = 100 rev^2/s^2 is a switching authority of sqrt(100) = 10 rev/s
= 600 rpm, inside the 800 rpm limit ("always within propulsion system limits"); the labels
100/50/25/10 (high/medium-high/medium-low/low) span 600-190 rpm; the surface rate
beta*eta/(tau*phi) = 1.16 1/s at eta = 100, phi = 1 m/s^2 is well inside the 8 Hz loop
(no chattering), and it falls below lam for the low gains, where the closed loop amplifies
low-frequency water motion (DRR > 1), as chapter V reports for low/medium gains.
Table 8.1 supports the reading: the in-water propeller activity sigma_n/n_max at
high / medium-high / medium-low / low gain (0.27 / 0.19-0.20 / 0.13-0.14 / 0.083) falls as
sqrt(eta) (1 : 0.71 : 0.50 : 0.32), the signature of a switching term in n|n|, whereas the
literal law at 8 Hz would sit at the rail (sigma_n/n_max ~ 1) for every gain above 16.
``eta_acts_on="sigma_dot"`` gives the literal reading for comparison (it chatters at 8 Hz,
which a unit test demonstrates).

Closed loop on the design model (inside the boundary layer, only u_f fed forward): with
k = surface_rate (1/s) the position error obeys, to the 8 Hz sampling,

    e/u_f = s*(s + 2*lam + k) / ((s + k)*(s + lam)^2)

(the unmeasured u_f' enters through e''), against 1/s for free drift; feeding u_f' and u_f''
forward as well cancels the disturbance exactly (Case IIIa). The ground velocity is
u_g = e' (regulator), so u_g/u_f = s*e/u_f (:meth:`SlidingModeController.error_response`).
This ratio is not monotone in k: at a given frequency w it can rise with k before it falls
(at w = 1.18 rad/s, lam 0.5: 1.16 at k = 0.12 /s, 1.26 at 1.16 /s, 0.92 at 11.6 /s; at
w = 0.8 rad/s it falls, 1.22 / 1.17 / 0.78), so which gains excite the vehicle depends on
where the water velocity has its energy (the simulated loops follow this analysis to ~1 %,
``phoenix-hil freqresp --analytic``).

Saturation: |n| <= n_max (800 rpm). The law is memoryless (no integrator), so clipping the
output cannot wind anything up: the next tick recomputes from the measured state. The
clipped command, not the unsaturated one, must be fed to the estimator (the EKF's n_cmd);
``last_saturated`` and ``last_n_unsat`` expose the clipping so nothing clips silently.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from firmware_sim.model import SCALAR, SurgeModel, check_finite, thrust_root

__all__ = ["SMCParams", "SlidingModeController", "RPM_PER_REV_S"]

RPM_PER_REV_S = 60.0


@dataclass(frozen=True)
class SMCParams:
    """SMC design parameters.

    eta: switching gain, rev^2/s^2 (units of n|n|; see module docstring) - labels
    100/50/25/10 = high/medium-high/medium-low/low. phi: boundary-layer thickness of sigma,
    m/s^2. lam: surface bandwidth lambda, 1/s. n_max_rpm: propeller limit, rpm.
    drop_thrust_reduction: drop the gamma*|n|*u_r term when solving for n (as flown);
    False solves the quadratic in |n| exactly. eta_acts_on: "n_abs_n" (default) or
    "sigma_dot" (literal sigma' = -eta*sat(sigma/phi), eta in m/s^3).
    """

    eta: float = 100.0
    phi: float = 1.0
    lam: float = 0.5
    n_max_rpm: float = 800.0
    drop_thrust_reduction: bool = True
    eta_acts_on: Literal["n_abs_n", "sigma_dot"] = "n_abs_n"

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type in ("float",) and (not isinstance(v, numbers.Real) or not math.isfinite(v)):
                raise ValueError(f"SMCParams.{f.name} must be a finite number, got {v!r}")
        for name in ("eta", "phi", "lam", "n_max_rpm"):
            if getattr(self, name) <= 0:
                raise ValueError(f"SMCParams.{name} must be > 0, got {getattr(self, name)}")
        if self.eta_acts_on not in ("n_abs_n", "sigma_dot"):
            raise ValueError(
                f"SMCParams.eta_acts_on must be 'n_abs_n' or 'sigma_dot', got {self.eta_acts_on!r}"
            )

    def surface_rate(self, beta: float, tau: float) -> float:
        """Linear-region rate k of sigma' = -k*sigma (1/s) for model beta (m/rev^2), tau (s)."""
        if self.eta_acts_on == "sigma_dot":
            return self.eta / self.phi
        return beta * self.eta / (tau * self.phi)

    @property
    def n_max(self) -> float:
        """Propeller limit, rev/s."""
        return self.n_max_rpm / RPM_PER_REV_S


class SlidingModeController:
    """Memoryless SMC surge law; step() works on scalars or on a batch of independent runs."""

    def __init__(self, params: SMCParams | None = None, model: SurgeModel | None = None) -> None:
        self.params = params if params is not None else SMCParams()
        self.model = model if model is not None else SurgeModel()
        # of the last step: arrays for a batch, floats / bool for one run's scalars
        self.last_sigma: np.ndarray | float | None = None
        self.last_n_unsat: np.ndarray | float | None = None
        self.last_saturated: np.ndarray | bool | None = None

    def error_response(self, omega: ArrayLike, output: Literal["x", "u_g"] = "x"
                       ) -> np.ndarray:
        """The closed-loop analysis above at angular frequencies ``omega`` (rad/s): complex
        e/u_f (s; ``output="x"``) or u_g/u_f (dimensionless; ``"u_g"``) with
        k = :meth:`SMCParams.surface_rate` of this controller's model."""
        mp, lam = self.model.params, self.params.lam
        k = self.params.surface_rate(mp.beta, mp.tau)
        s = 1j * np.asarray(omega, dtype=float)
        e = s * (s + 2.0 * lam + k) / ((s + k) * (s + lam) ** 2)
        return e * s if output == "u_g" else e

    def step(
        self,
        X: ArrayLike,
        u_r: ArrayLike,
        F: ArrayLike,
        u_f: ArrayLike,
        X_d: ArrayLike = 0.0,
        Xd_dot: ArrayLike = 0.0,
        Xd_ddot: ArrayLike = 0.0,
        Xd_dddot: ArrayLike = 0.0,
        u_f_dot: ArrayLike = 0.0,
        u_f_ddot: ArrayLike = 0.0,
    ) -> np.ndarray | float:
        """Propeller command n (rev/s, saturated at +/- n_max) from the state and measured u_f.

        X m, u_r m/s, F m/s^2, u_f m/s; X_d and its derivatives (m, m/s, m/s^2, m/s^3) must be
        kinematically consistent (regulator: all zero but X_d). Positive error -> astern.
        u_f_dot (m/s^2) and u_f_ddot (m/s^3) are the disturbance derivatives of the full law
        eq. 5.27 (Case IIIa, "perfect cancellation"); the flown law leaves them 0.
        """
        check_finite(X=X, u_r=u_r, F=F, u_f=u_f, X_d=X_d, u_f_dot=u_f_dot, u_f_ddot=u_f_ddot)
        args = (X, u_r, F, u_f, X_d, Xd_dot, Xd_ddot, Xd_dddot, u_f_dot, u_f_ddot)
        if all(type(v) is float or type(v) is int for v in args):  # one run's tick
            out = self._law(float(X), float(u_r), float(F), float(u_f), *args[4:], ops=SCALAR)
            return float(out)
        out = self._law(np.asarray(X, float), np.asarray(u_r, float), np.asarray(F, float),
                        np.asarray(u_f, float), *args[4:], ops=np)
        return float(out) if out.ndim == 0 else out

    def _law(self, X, u_r, F, u_f, X_d, Xd_dot, Xd_ddot, Xd_dddot, u_f_dot, u_f_ddot, ops):
        """The law of :meth:`step` on arrays (``ops`` numpy) or floats (``ops``
        :data:`firmware_sim.model.SCALAR`): one formula, the same operations in the same
        order either way."""
        mp, cp = self.model.params, self.params
        a, lam = mp.alpha, cp.lam
        e = X - X_d
        e1 = u_r + u_f - Xd_dot
        acc = a * u_r * ops.abs(u_r) + F
        e2 = acc + u_f_dot - Xd_ddot
        s = e2 + 2.0 * lam * e1 + lam * lam * e
        sat = ops.clip(s / cp.phi, -1.0, 1.0)
        # Known part of e''' (without the n-dependent thrust) and the target sigma'.
        known = 2.0 * a * ops.abs(u_r) * acc - F / mp.tau + u_f_ddot - Xd_dddot
        target = -2.0 * lam * e2 - lam * lam * e1
        if cp.eta_acts_on == "sigma_dot":
            target = target - cp.eta * sat
            y = mp.tau * (target - known)  # = beta*n|n| + gamma*|n|*u_r
        else:
            y = mp.tau * (target - known) - mp.beta * cp.eta * sat
        gamma = 0.0 if cp.drop_thrust_reduction else mp.gamma
        n = thrust_root(y, u_r, mp.beta, gamma, ops)
        n_max = cp.n_max
        out = ops.clip(n, -n_max, n_max)
        self.last_sigma = s
        self.last_n_unsat = n
        self.last_saturated = ops.abs(n) > n_max
        return out
