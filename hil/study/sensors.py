"""Simulated asynchronous sensors for the in-process study (no bytes, no ptys).

Channels (chapter VI, phoenix-facts sec. 6), each sampled at its own rate and read by the
8 Hz control loop with a zero-order hold (a channel that has not produced a new sample
since the last tick is reported as not updated; the EKF then skips it):

- ``x``   navigation-filter position (m), ``nav_rate_hz`` (8 Hz),
- ``u_r`` ADV relative water velocity along the hull (m/s), ``adv_rate_hz`` (6 Hz),
- ``u_g`` DVL ground velocity along the hull (m/s), ``dvl_rate_hz`` (2 Hz).

A sample taken at time t_s between two ticks sees the truth linearly interpolated between
the truths at those ticks (the plant is smooth on that scale), plus white Gaussian noise:

- ADV: 1 % of the velocity range at 25 Hz (vendor), averaged to the output rate, i.e.
  sigma = 0.01 * range * sqrt(rate / 25), times ``excess_noise``;
- DVL: the vendor's short-term 0.3 cm/s (at 1 m/s; taken speed-independent);
- nav: ``nav_noise_m`` (no vendor figure exists for the navigation filter's output).

The vendor accuracy terms (+/-1 % +/-0.25 cm/s ADV, +/-0.2 % +/-0.2 cm/s DVL) are bias-like
and not modelled. All noise of run b is drawn up front from ``rngs[b]`` in a fixed order,
so one run's noise does not depend on the batch it is simulated in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hil.scenario import SensorSpec

CHANNELS = ("x", "u_r", "u_g")


def noise_std(spec: SensorSpec) -> dict[str, float]:
    """White-noise std per channel (SI units) from the spec (vendor figure where < 0)."""
    adv = spec.adv_noise_mps
    if adv < 0:
        adv = 0.01 * spec.adv_range_cm_s / 100.0 * math.sqrt(spec.adv_rate_hz / 25.0)
    dvl = spec.dvl_noise_mps if spec.dvl_noise_mps >= 0 else 0.003
    return {"x": spec.nav_noise_m, "u_r": adv * spec.excess_noise, "u_g": dvl}


def rates(spec: SensorSpec) -> dict[str, float]:
    """Output rate per channel (Hz)."""
    return {"x": spec.nav_rate_hz, "u_r": spec.adv_rate_hz, "u_g": spec.dvl_rate_hz}


@dataclass(frozen=True)
class Schedule:
    """Which channels deliver a new sample at each tick, and when it was taken.

    ``index[c][k]``: number of the newest sample of channel c available at tick k (-1 none);
    ``updated[c][k]``: a new sample arrived in (t_{k-1}, t_k]; ``frac[c][k]``: its sampling
    instant as a fraction of the tick interval after t_{k-1} (1.0 = at t_k).
    """

    index: dict[str, np.ndarray]
    updated: dict[str, np.ndarray]
    frac: dict[str, np.ndarray]


def schedule(spec: SensorSpec, control_dt: float, n_ticks: int) -> Schedule:
    """The sample schedule of ticks 0..n_ticks-1 (tick k at t = k * control_dt).
    Each channel's first sample is at t = 0."""
    k = np.arange(n_ticks)
    idx, upd, frac = {}, {}, {}
    for c, f in rates(spec).items():
        # newest sample number m with m / f <= k * dt (tolerance for float grids)
        m = np.floor(k * control_dt * f + 1e-9).astype(np.int64)
        prev = np.concatenate(([-1], m[:-1]))
        idx[c] = m
        upd[c] = m > prev
        ts = m / f
        fr = np.where(k > 0, (ts - (k - 1) * control_dt) / control_dt, 1.0)
        frac[c] = np.clip(fr, 0.0, 1.0)
    return Schedule(idx, upd, frac)


class SimulatedSensors:
    """Noisy, asynchronous, zero-order-held sensors for a batch of runs.

    ``measure(k, truth_prev, truth_now)`` returns only the channels updated at tick k as
    arrays of the batch shape; ``held`` keeps the last sample of every channel (ZOH).
    """

    def __init__(self, spec: SensorSpec, control_dt: float, n_ticks: int,
                 rngs: Sequence[np.random.Generator],
                 scale: dict[str, np.ndarray] | None = None):
        """``scale``: optional per-run factor (B,) on a channel's noise, applied after the
        draw (so runs differing only in scale see the same noise shape; 0 = noiseless)."""
        self.spec = spec
        self.sched = schedule(spec, control_dt, n_ticks)
        self.sigma = noise_std(spec)
        n_samples = {c: int(self.sched.index[c][-1]) + 1 for c in CHANNELS}
        # one block of standard normals per run, channels in a fixed order
        self.noise = {c: np.empty((len(rngs), n_samples[c])) for c in CHANNELS}
        for b, rng in enumerate(rngs):
            for c in CHANNELS:
                self.noise[c][b] = rng.standard_normal(n_samples[c]) * self.sigma[c]
        for c, f in (scale or {}).items():
            if c not in self.noise:
                raise ValueError(f"scale: unknown channel {c!r}; known: {', '.join(CHANNELS)}")
            f = np.broadcast_to(np.asarray(f, float), (len(rngs),))
            if np.any(f < 0) or not np.all(np.isfinite(f)):
                raise ValueError(f"scale[{c!r}]: factors must be finite and >= 0")
            self.noise[c] *= f[:, None]
        self.held = {c: np.full(len(rngs), np.nan) for c in CHANNELS}

    def measure(self, k: int, truth_prev: dict[str, np.ndarray],
                truth_now: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """New samples at tick k: {channel: (B,) array} for the channels that updated."""
        out = {}
        for c in CHANNELS:
            if not self.sched.updated[c][k]:
                continue
            a = self.sched.frac[c][k]
            value = truth_prev[c] + a * (truth_now[c] - truth_prev[c])
            value = value + self.noise[c][:, self.sched.index[c][k]]
            self.held[c] = value
            out[c] = value
        return out
