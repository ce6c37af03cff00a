"""Asynchronous EKF of the DCC (dissertation chapter VI.N): vehicle states and water velocity.

State (7 for an AR(4) disturbance model; 3 + p in general)::

    [X (m), u_r (m/s), F (m/s^2), d[k], d[k-1], ..., d[k-p+1]]    u_f = ar.mean + d[k]

Dynamics: the firmware design model (firmware_sim.model) discretised by forward Euler at T,
with X' = u_r + u_f, augmented by the AR model of the water velocity in companion form
("a four state AR model for the wave dynamics ... the AR coefficients are found using the
procedure outlined in Chapter V"); the AR mean is the steady current seen in the record the
model was fitted to.

Measurements, linear in the state ("h = C since the measurements are linear in the state"):

* ``x``   navigation-filter position, 8 Hz           -> X
* ``u_r`` ADV relative water velocity, 6 Hz          -> u_r
* ``u_g`` DVL ground velocity u_r + u_f, 2 Hz        -> u_r + ar.mean + d[k]

Each tick the measurement matrix is switched to the channels that actually updated this
tick ("dynamic switching of the measurement matrix, C"); a channel that did not update is
not fused at all, so a zero-order-held (stale) value is never fused twice. Callers that hand
in zero-order-held streams pass ``stamps`` (sample times) and the filter drops any sample not
newer than the last one it fused on that channel.

Noise units. The measurement-noise variances are given in the millimetre system
(r_x in mm^2, r_adv and r_dvl in (mm/s)^2) and converted to SI inside. In these units the
dissertation's two ADV settings read as follows: R_ADV = 10 (mm/s)^2 (sigma 3.2 mm/s) is the
order of the vendor-advertised ADV noise (about 1 % of range, i.e. 2-5 mm/s on the +/-20 or
+/-50 cm/s ranges) that the asynchronous simulator imposed (VI.O) - the design figure
flown first, with which "the filter tracks the signals extremely well, including the
noise" once in-water noise proved "far beyond the level which the vendor advertised";
R_ADV = 100 (mm/s)^2 (sigma 1 cm/s) is the ten-fold de-weighting that attenuated the
ADV-to-propeller transfer (Figs 6.11-6.12). Read in (m/s)^2 both settings would mean metres
per second of noise and the filter would ignore the ADV either way; only ratios of R to Q
matter, and these defaults keep Q in the same SI units documented below.

``SurgeEKF`` is the firmware's filter, built on filterpy's ExtendedKalmanFilter (nonlinear
predict by overriding predict_x; per-tick (m, 1) z with a full m x m R). ``BatchSurgeEKF``
runs the same arithmetic vectorised over a batch of independent runs for the studies; a
test shows the two agree to 1e-9.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from filterpy.kalman import ExtendedKalmanFilter
from numpy.typing import ArrayLike

from firmware_sim.control.ar import ARModel
from firmware_sim.model import SCALAR, SurgeModel, check_finite, finite

__all__ = ["CHANNELS", "EKFDesign", "SurgeEKF", "BatchSurgeEKF"]

CHANNELS = ("x", "u_r", "u_g")
MM = 1e-3  # m per mm


@dataclass(frozen=True)
class EKFDesign:
    """Everything both filters share: model, AR model, noise settings, initial conditions.

    r_x mm^2, r_adv (mm/s)^2, r_dvl (mm/s)^2 (measurement variances, see module docstring).
    q_x m^2, q_ur (m/s)^2, q_F (m/s^2)^2: process-noise variances per step of T on the vehicle
    states (model uncertainty); the AR innovation variance drives d[k]. p0_*: initial
    standard deviations (m, m/s, m/s^2) of X, u_r, F; the AR block starts at its
    stationary covariance.
    """

    model: SurgeModel
    ar: ARModel
    r_x: float = 100.0
    r_adv: float = 10.0
    r_dvl: float = 9.0
    q_x: float = 1e-8
    q_ur: float = 1e-6
    q_F: float = 4e-6
    p0_x: float = 1.0
    p0_ur: float = 0.1
    p0_F: float = 0.05

    def __post_init__(self) -> None:
        for name in ("r_x", "r_adv", "r_dvl", "q_x", "q_ur", "q_F", "p0_x", "p0_ur", "p0_F"):
            v = getattr(self, name)
            if not isinstance(v, numbers.Real) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"EKF {name} must be a finite number > 0, got {v!r}")
        if not self.ar.is_stable():
            raise ValueError("EKF ar model must be stable (poles inside the unit circle)")

    @property
    def dim(self) -> int:
        """State dimension: [X, u_r, F] plus the AR disturbance states."""
        return 3 + self.ar.order

    def r_of(self, channel: str) -> float:
        """Measurement variance of a channel in SI units (m^2 or (m/s)^2)."""
        return {"x": self.r_x, "u_r": self.r_adv, "u_g": self.r_dvl}[channel] * MM * MM

    def h_row(self, channel: str) -> np.ndarray:
        """Measurement row of ``channel``: x -> X (m), u_r -> u_r (ADV, m/s), u_g -> u_r + the
        first AR state (DVL ground speed = relative speed + water speed, m/s; the AR mean
        is :meth:`h_offset`)."""
        h = np.zeros(self.dim)
        if channel == "x":
            h[0] = 1.0
        elif channel == "u_r":
            h[1] = 1.0
        else:
            h[1] = 1.0
            h[3] = 1.0
        return h

    def h_offset(self, channel: str) -> float:
        """Constant part of the measurement (the AR mean enters the DVL channel)."""
        return self.ar.mean if channel == "u_g" else 0.0

    def Q(self) -> np.ndarray:
        """Process noise per tick: q_x, q_ur, q_F on [X, u_r, F] (m^2, (m/s)^2, (m/s^2)^2)
        and the AR innovation variance through its input vector G ((m/s)^2)."""
        Phi, G, _ = self.ar.companion()
        q = np.zeros((self.dim, self.dim))
        q[0, 0], q[1, 1], q[2, 2] = self.q_x, self.q_ur, self.q_F
        q[3:, 3:] = G @ G.T * self.ar.innovation_var
        return q

    def P0(self) -> np.ndarray:
        """Initial covariance: p0_x^2, p0_ur^2, p0_F^2 on [X, u_r, F] and the stationary
        covariance of the AR disturbance states (discrete Lyapunov equation)."""
        Phi, G, _ = self.ar.companion()
        p = np.zeros((self.dim, self.dim))
        p[0, 0], p[1, 1], p[2, 2] = self.p0_x**2, self.p0_ur**2, self.p0_F**2
        p[3:, 3:] = scipy.linalg.solve_discrete_lyapunov(Phi, G @ G.T * self.ar.innovation_var)
        return p

    def x0(self, X0: float = 0.0) -> np.ndarray:
        """Initial state: holding X0 in the AR model's mean current, AR states zero."""
        xh, _ = self.model.holding_point(self.ar.mean, X_d=X0)
        x = np.zeros(self.dim)
        x[:3] = xh
        return x

    def f(self, x: np.ndarray, n: ArrayLike) -> np.ndarray:
        """Euler transition over T of state(s) x (..., dim) under propeller n (rev/s)."""
        Phi, _, _ = self.ar.companion()
        u_f = self.ar.mean + x[..., 3]
        out = np.empty_like(x)
        out[..., :3] = self.model.euler_step(x[..., :3], n, u_f)
        out[..., 3:] = x[..., 3:] @ Phi.T
        return out

    def F_jac(self, x: np.ndarray, n: ArrayLike) -> np.ndarray:
        """Jacobian of f() (..., dim, dim)."""
        Phi, _, _ = self.ar.companion()
        T = self.model.params.T
        A, _, E = self.model.jacobians(x[..., :3], n)
        J = np.zeros(x.shape[:-1] + (self.dim, self.dim))
        J[..., :3, :3] = np.eye(3) + T * A
        J[..., :3, 3] = T * E
        J[..., 3:, 3:] = Phi
        return J

    def outputs(self, x: np.ndarray) -> tuple:
        """(X, u_r, F, u_f) of state(s) x."""
        return x[..., 0], x[..., 1], x[..., 2], self.ar.mean + x[..., 3]


class _NonlinearEKF(ExtendedKalmanFilter):
    """filterpy EKF whose state prediction is the nonlinear design model.

    One run's tick in Python floats where the arithmetic is elementwise (the surge model's
    rates and Jacobian entries: :meth:`SurgeModel.rates`, :meth:`SurgeModel.jacobian_terms`
    with :data:`firmware_sim.model.SCALAR`), numpy where it is a product of matrices (the
    AR block, the covariances): the same operations in the same order as
    :meth:`EKFDesign.f` / :meth:`EKFDesign.F_jac`, so the same bits, without a dozen small
    arrays per tick. ``F`` is one array rewritten in place each tick (filterpy reads it in
    ``predict`` only)."""

    def __init__(self, design: EKFDesign):
        super().__init__(dim_x=design.dim, dim_z=len(CHANNELS))
        self._design = design
        self._model = design.model
        self._T = design.model.params.T
        self._mean = design.ar.mean
        Phi, _, _ = design.ar.companion()
        self._PhiT = Phi.T  # the view f() multiplies by (same layout, same BLAS call)
        self._J = design.F_jac(np.zeros(design.dim), 0.0)  # constant entries; 2 set per tick

    def set_jacobian(self, n: float) -> None:
        """F = :meth:`EKFDesign.F_jac` at the current state and propeller ``n`` (rev/s)."""
        a11, a21 = self._model.jacobian_terms(float(self.x[1, 0]), n, SCALAR)
        T, J = self._T, self._J
        J[1, 1] = 1.0 + T * a11  # np.eye(3) + T * A, entry by entry
        J[2, 1] = 0.0 + T * a21
        self.F = J

    def predict_x(self, u: ArrayLike = 0) -> None:
        x = self.x[:, 0]
        X, u_r, F, d0 = x[:4].tolist()
        rates = self._model.rates(u_r, F, float(u), self._mean + d0, SCALAR)
        T = self._T
        out = np.empty(x.shape[0])
        out[0], out[1], out[2] = X + T * rates[0], u_r + T * rates[1], F + T * rates[2]
        out[3:] = x[3:] @ self._PhiT
        self.x = out.reshape(-1, 1)


class SurgeEKF:
    """The firmware's asynchronous EKF (one run), on filterpy."""

    def __init__(self, design: EKFDesign, X0: float = 0.0) -> None:
        self.design = design
        kf = _NonlinearEKF(design)
        kf.x = design.x0(X0).reshape(-1, 1)
        kf.P = design.P0()
        kf.Q = design.Q()
        self.kf = kf
        self.fused_counts = {c: 0 for c in CHANNELS}
        self.stale_dropped = {c: 0 for c in CHANNELS}
        self.last_channels: tuple[str, ...] = ()
        self._last_stamp: dict[str, float] = {}
        self._meas: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def select(self, z: Mapping[str, float], stamps: Mapping[str, float] | None) -> list[str]:
        """Channels of z to fuse this tick (known, fresh), in CHANNELS order."""
        unknown = set(z) - set(CHANNELS)
        if unknown:
            raise ValueError(f"unknown measurement channel(s) {sorted(unknown)}; use {CHANNELS}")
        chosen = []
        for c in CHANNELS:
            if c not in z:
                continue
            if stamps is not None:
                if c not in stamps:
                    raise ValueError(f"stamps given but missing channel {c!r}")
                if c in self._last_stamp and stamps[c] <= self._last_stamp[c]:
                    self.stale_dropped[c] += 1
                    continue
            chosen.append(c)
        return chosen

    def step(
        self,
        n_cmd: float,
        z: Mapping[str, float],
        stamps: Mapping[str, float] | None = None,
    ) -> tuple[float, float, float, float]:
        """Predict over one tick with the command held over it (rev/s), fuse fresh channels.

        z maps channel ("x" m, "u_r" m/s, "u_g" m/s) to the sample that arrived this tick.
        Returns the posterior (X, u_r, F, u_f).
        """
        if not (finite(n_cmd) and all(finite(v) for v in z.values())):  # names them
            check_finite(n_cmd=n_cmd, **{f"z[{k!r}]": v for k, v in z.items()})
        chosen = self.select(z, stamps)
        kf = self.kf
        kf.set_jacobian(float(n_cmd))
        kf.predict(u=float(n_cmd))
        if chosen:
            H, off, R = self._measurement(tuple(chosen))
            zv = np.array([[float(z[c])] for c in chosen])
            kf.update(zv, HJacobian=lambda _x: H, Hx=lambda x: H @ x + off, R=R)
            for c in chosen:
                self.fused_counts[c] += 1
                if stamps is not None:
                    self._last_stamp[c] = float(stamps[c])
        else:
            kf.update(None, HJacobian=None, Hx=None)
        self.last_channels = tuple(chosen)
        X, u_r, F, d0 = kf.x[:4, 0].tolist()
        return X, u_r, F, self.design.ar.mean + d0  # EKFDesign.outputs

    def _measurement(self, chosen: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
        """(H (m, dim), offset (m, 1), R (m, m)) of a set of channels, built once per set."""
        got = self._meas.get(chosen)
        if got is None:
            d = self.design
            got = (np.stack([d.h_row(c) for c in chosen]),
                   np.array([[d.h_offset(c)] for c in chosen]),
                   np.diag([d.r_of(c) for c in chosen]))
            self._meas[chosen] = got
        return got

    @property
    def x(self) -> np.ndarray:
        return self.kf.x[:, 0].copy()

    @property
    def P(self) -> np.ndarray:
        return self.kf.P.copy()


class BatchSurgeEKF:
    """The same filter vectorised over B independent runs (numpy), for the studies.

    step(n_cmd (B,), z {channel: (B,)}, mask {channel: (B,) bool} | None): a channel present
    in z is fused for the runs where mask is True (all runs when mask is None or lacks it).
    The arithmetic mirrors filterpy's (inv(S), Joseph-form covariance update).
    """

    def __init__(self, design: EKFDesign, batch: int, X0=0.0) -> None:
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        self.design = design
        self.batch = batch
        X0 = np.broadcast_to(np.asarray(X0, float), (batch,))
        self.x = np.stack([design.x0(float(v)) for v in X0])
        self.P = np.broadcast_to(design.P0(), (batch, design.dim, design.dim)).copy()
        self.Q = design.Q()
        self.fused_counts = {c: np.zeros(batch, int) for c in CHANNELS}

    def step(
        self,
        n_cmd: ArrayLike,
        z: Mapping[str, np.ndarray],
        mask: Mapping[str, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        d = self.design
        B = self.batch
        n_cmd = np.broadcast_to(np.asarray(n_cmd, float), (B,))
        check_finite(n_cmd=n_cmd, **{f"z[{k!r}]": v for k, v in z.items()})
        unknown = set(z) - set(CHANNELS)
        if unknown:
            raise ValueError(f"unknown measurement channel(s) {sorted(unknown)}; use {CHANNELS}")
        Fj = d.F_jac(self.x, n_cmd)
        self.x = d.f(self.x, n_cmd)
        self.P = Fj @ self.P @ np.swapaxes(Fj, -1, -2) + self.Q
        present = [c for c in CHANNELS if c in z]
        if present and (mask is None or not any(c in mask for c in present)):
            self._update(slice(None), present, z)  # lock-step schedule: one group
            for c in present:
                self.fused_counts[c] += 1
        elif present:
            avail = np.ones((B, len(present)), bool)
            for j, c in enumerate(present):
                if mask is not None and c in mask:
                    avail[:, j] = np.broadcast_to(np.asarray(mask[c], bool), (B,))
            patterns, inv = np.unique(avail, axis=0, return_inverse=True)
            inv = np.asarray(inv).reshape(-1)
            for pi, pat in enumerate(patterns):
                chans = [c for c, on in zip(present, pat, strict=True) if on]
                if not chans:
                    continue
                idx = np.flatnonzero(inv == pi)
                self._update(idx, chans, z)
                for c in chans:
                    self.fused_counts[c][idx] += 1
        return d.outputs(self.x)

    def _update(
        self, idx: np.ndarray | slice, chans: list[str], z: Mapping[str, np.ndarray]
    ) -> None:
        d = self.design
        H = np.stack([d.h_row(c) for c in chans])  # (m, n)
        off = np.array([d.h_offset(c) for c in chans])
        R = np.diag([d.r_of(c) for c in chans])
        zv = np.stack(
            [np.broadcast_to(np.asarray(z[c], float), (self.batch,))[idx] for c in chans], axis=-1
        )  # (b, m)
        x = self.x[idx]
        P = self.P[idx]
        PHT = P @ H.T  # (b, n, m)
        S = H @ PHT + R  # (b, m, m)
        SI = np.linalg.inv(S)
        K = PHT @ SI
        y = zv - (x @ H.T + off)
        x = x + np.einsum("bnm,bm->bn", K, y)
        I_KH = np.eye(d.dim) - K @ H
        P = I_KH @ P @ np.swapaxes(I_KH, -1, -2) + K @ R @ np.swapaxes(K, -1, -2)
        self.x[idx] = x
        self.P[idx] = P
