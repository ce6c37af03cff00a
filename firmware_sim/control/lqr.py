"""Chapter V baselines: Case I (LQR) and Case II (LQR with an AR disturbance model).

Case I: the design model linearised about holding station in a steady current u_c
(-0.1 m/s in the case studies) and Euler-discretised at T (eq. 5.16), discrete LQR with the
steady-state Riccati solution from scipy.linalg.solve_discrete_are::

    dn[k] = -K dx[k],      n = n0 + dn,   dx = [X - X_d, u_r - u_r0, F - F0]

Case II: the same model augmented with an AR(p) model of the disturbance
d = u_f - u_c in companion form (eq. 5.19-5.22)::

    [dx]+ = [Ad  Ed c] [dx] + [Bd] dn,      dn = -K1 dx - K2 z_hat
    [z ]    [0   Phi ] [z ]   [0 ]

and a steady-state Kalman estimator of z fed by the measured u_f (eq. 5.23; gain from the
dual Riccati equation, again solve_discrete_are). The augmentation leaves the estimator
unaffected since the disturbance states are uncontrollable (V.I.2). Q weights dx (m, m/s,
m/s^2 squared), R weights dn (rev/s squared); Case II uses the same Q on dx and zero on z,
so Case I and II at "equal control weight" share Q and R. Defaults Q = diag(1, 0, 0),
R = 1e-3 are a high-gain design choice (the text's weights did not survive).

Saturation: n is clipped at +/- n_max when n_max_rpm is set (None reproduces the unlimited
propellers of Case I); the clipped flag is exposed. The laws are static state feedback plus
an estimator driven by the measured u_f, not by n, so clipping winds nothing up.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from firmware_sim.control.ar import ARModel
from firmware_sim.model import LinearSurgeModel, SurgeModel, check_finite

__all__ = ["LQRController", "LQRARController", "dlqr"]

RPM_PER_REV_S = 60.0
DEFAULT_R = 1e-3  # (rev/s)^-2 against Q = diag(1, 0, 0) m^-2: a high-gain design (Case I)


def dlqr(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Discrete LQR gain K (u = -K x) and Riccati solution S via scipy's DARE solver."""
    S = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    return K, S


def _weights(Q, R, nx: int) -> tuple[np.ndarray, np.ndarray]:
    Q = np.diag([1.0, 0.0, 0.0]) if Q is None else np.atleast_2d(np.asarray(Q, float))
    R = np.array([[DEFAULT_R]]) if R is None else np.atleast_2d(np.asarray(R, float))
    if Q.shape != (nx, nx):
        raise ValueError(f"Q must be {nx}x{nx}, got shape {Q.shape}")
    if R.shape != (1, 1):
        raise ValueError(f"R must be a scalar (single input), got shape {R.shape}")
    check_finite(Q=Q, R=R)
    if not np.allclose(Q, Q.T) or np.min(np.linalg.eigvalsh(Q)) < -1e-12:
        raise ValueError("Q must be symmetric positive semi-definite")
    if R[0, 0] <= 0:
        raise ValueError(f"R must be > 0, got {R[0, 0]}")
    return Q, R


def _n_max(n_max_rpm: float | None) -> float | None:
    if n_max_rpm is None:
        return None
    if not math.isfinite(n_max_rpm) or n_max_rpm <= 0:
        raise ValueError(f"n_max_rpm must be > 0 or None, got {n_max_rpm}")
    return n_max_rpm / RPM_PER_REV_S


def _augmented(lin: LinearSurgeModel, Phi: np.ndarray, c: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """(A_a, B_a) of the surge model augmented with the AR disturbance states."""
    p = Phi.shape[0]
    Aa = np.block([[lin.Ad, lin.Ed @ c], [np.zeros((p, 3)), Phi]])
    Ba = np.vstack([lin.Bd, np.zeros((p, 1))])
    return Aa, Ba


class _Saturating:
    """What both LQR laws share: the state deviation from the linearisation point and
    output clipping at n_max with an exposed flag."""

    lin: LinearSurgeModel
    n_max: float | None

    def _deviation(self, X, u_r, F, X_d) -> np.ndarray:
        """(..., 3) deviation (X - X_d [m], u_r - u_r0 [m/s], F - F0 [m/s^2])."""
        x0 = self.lin.x0
        return np.stack(np.broadcast_arrays(np.asarray(X, float) - X_d,
                                            np.asarray(u_r, float) - x0[1],
                                            np.asarray(F, float) - x0[2]), axis=-1)
    last_saturated: np.ndarray | None = None
    last_n_unsat: np.ndarray | None = None

    def _clip(self, n: np.ndarray):
        self.last_n_unsat = n
        if self.n_max is None:
            self.last_saturated = np.zeros(np.shape(n), bool)
            out = n
        else:
            self.last_saturated = np.abs(n) > self.n_max
            out = np.clip(n, -self.n_max, self.n_max)
        return float(out) if np.ndim(out) == 0 else out


class LQRController(_Saturating):
    """Case I: LQR about holding station. Use :meth:`design`."""

    def __init__(
        self, lin: LinearSurgeModel, K: np.ndarray, S: np.ndarray, n_max: float | None
    ) -> None:
        self.lin, self.K, self.S, self.n_max = lin, K, S, n_max

    @classmethod
    def design(
        cls,
        model: SurgeModel | None = None,
        u_c: float = -0.1,
        Q: ArrayLike | None = None,
        R: ArrayLike | None = None,
        method: str = "euler",
        n_max_rpm: float | None = 800.0,
    ) -> LQRController:
        """Linearise model in current u_c (m/s), discretise (method), solve the DARE."""
        model = model if model is not None else SurgeModel()
        Q, R = _weights(Q, R, 3)
        lin = model.linearise(u_c, method=method)
        K, S = dlqr(lin.Ad, lin.Bd, Q, R)
        return cls(lin, K, S, _n_max(n_max_rpm))

    def closed_loop_matrix(self) -> np.ndarray:
        """Discrete closed loop Ad - Bd K on the [X, u_r, F] deviations (unsaturated)."""
        return self.lin.Ad - self.lin.Bd @ self.K

    def step(self, X: ArrayLike, u_r: ArrayLike, F: ArrayLike, X_d: ArrayLike = 0.0
             ) -> float | np.ndarray:
        """Propeller command n (rev/s) from X (m), u_r (m/s), F (m/s^2); batch-friendly."""
        check_finite(X=X, u_r=u_r, F=F, X_d=X_d)
        dx = self._deviation(X, u_r, F, X_d)
        n = self.lin.n0 - dx @ self.K[0]
        return self._clip(n)


class LQRARController(_Saturating):
    """Case II: LQR on the AR-augmented model plus a disturbance estimator fed by u_f.

    The estimator state z_hat (one per run) persists between steps; call :meth:`reset` to
    restart it. step() accepts a leading batch dimension (the estimator state follows it).
    """

    def __init__(
        self,
        lin: LinearSurgeModel,
        ar: ARModel,
        K: np.ndarray,
        S: np.ndarray,
        L: np.ndarray,
        n_max: float | None,
    ) -> None:
        self.lin, self.ar, self.K, self.S, self.L, self.n_max = lin, ar, K, S, L, n_max
        self.Phi, self.G, self.c = ar.companion()
        self.z_pred: np.ndarray | None = None
        self.z_hat: np.ndarray | None = None

    @classmethod
    def design(
        cls,
        ar: ARModel,
        model: SurgeModel | None = None,
        u_c: float = -0.1,
        Q: ArrayLike | None = None,
        R: ArrayLike | None = None,
        r_meas: float = 1e-8,
        method: str = "euler",
        n_max_rpm: float | None = 800.0,
    ) -> LQRARController:
        """Augment with ``ar`` (model of u_f - u_c), solve the control and estimator DAREs.

        r_meas: variance of the u_f measurement noise assumed by the estimator, (m/s)^2.
        """
        model = model if model is not None else SurgeModel()
        Q, R = _weights(Q, R, 3)
        if not (math.isfinite(r_meas) and r_meas > 0):
            raise ValueError(f"r_meas must be > 0, got {r_meas}")
        if not ar.is_stable():
            raise ValueError("ar model must be stable (poles inside the unit circle)")
        lin = model.linearise(u_c, method=method)
        Phi, G, c = ar.companion()
        p = ar.order
        Aa, Ba = _augmented(lin, Phi, c)
        Qa = scipy.linalg.block_diag(Q, np.zeros((p, p)))
        K, S = dlqr(Aa, Ba, Qa, R)
        W = G @ G.T * max(ar.innovation_var, 1e-300)
        Pe = scipy.linalg.solve_discrete_are(Phi.T, c.T, W, np.array([[r_meas]]))
        L = Pe @ c.T / (c @ Pe @ c.T + r_meas)
        return cls(lin, ar, K, S, L[:, 0], _n_max(n_max_rpm))

    def reset(self) -> None:
        self.z_pred = None
        self.z_hat = None

    def closed_loop_matrix(self) -> np.ndarray:
        """Augmented closed loop with full disturbance-state knowledge."""
        Aa, Ba = _augmented(self.lin, self.Phi, self.c)
        return Aa - Ba @ self.K

    def step(self, X: ArrayLike, u_r: ArrayLike, F: ArrayLike, u_f: ArrayLike,
             X_d: ArrayLike = 0.0) -> float | np.ndarray:
        """Propeller command n (rev/s) from the state and the measured u_f (m/s)."""
        check_finite(X=X, u_r=u_r, F=F, u_f=u_f, X_d=X_d)
        dx = self._deviation(X, u_r, F, X_d)
        y = np.broadcast_to(np.asarray(u_f, float) - self.lin.u_c, dx.shape[:-1])
        if self.z_pred is None or self.z_pred.shape[:-1] != y.shape:
            self.z_pred = np.zeros(y.shape + (self.ar.order,))
        innov = y - self.z_pred[..., 0]
        z = self.z_pred + innov[..., None] * self.L
        self.z_hat = z
        self.z_pred = z @ self.Phi.T
        n = self.lin.n0 - dx @ self.K[0, :3] - z @ self.K[0, 3:]
        return self._clip(n)
