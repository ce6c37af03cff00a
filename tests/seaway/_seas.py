"""Synthetic seas for the seaway-estimator tests, made with the PLANT's synthesis
(plant.seaway.synthesis, cos-2s spreading) - the code the estimator is checked against and
shares nothing with - and sampled at a fixed or moving sensor."""

from __future__ import annotations

import numpy as np

from plant.seaway.synthesis import Seaway

WATER_DEPTH = 30.0


def sea(direction_from_deg: float, s: float, tp: float, hs: float, seed: int,
        n_freq: int = 1000, n_dir: int = 12) -> Seaway:
    """A JONSWAP sea with cos-2s spreading (equal-energy bands: most lines near the peak)."""
    return Seaway.from_spectrum("jonswap", WATER_DEPTH, np.random.default_rng(seed),
                                n_freq=n_freq, n_dir=n_dir, direction_from_deg=direction_from_deg,
                                spreading_s=s, hs=hs, tp=tp, equal_energy=True)


def truth(sw: Seaway) -> tuple[float, float]:
    """(bulk mean direction from [deg true], Kuik spread [deg]) of the realised components,
    weighted by their elevation variance a^2/2."""
    w = sw.amplitude**2
    th = sw.direction_from
    c, s_ = (w * np.cos(th)).sum() / w.sum(), (w * np.sin(th)).sum() / w.sum()
    return (float(np.degrees(np.arctan2(s_, c)) % 360.0),
            float(np.degrees(np.sqrt(2.0 * (1.0 - np.hypot(c, s_))))))


def sample(sw: Seaway, fs: float, duration_s: float, depth: float, speed: float = 0.0,
           heading_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
    """(up, east, north) water velocity [m/s] along a straight track, and (v_north, v_east)."""
    h = np.radians(heading_deg)
    vne = (speed * np.cos(h), speed * np.sin(h))
    kin = sw.straight_track(0.0, 1.0 / fs, int(duration_s * fs), 0.0, 0.0, *vne, depth)
    u = kin.velocity
    return -u[:, 2], u[:, 1], u[:, 0], vne


def angle_diff(a: float, b: float) -> float:
    """a - b wrapped to (-180, 180] [deg]."""
    return float((a - b + 180.0) % 360.0 - 180.0)
