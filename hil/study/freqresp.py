"""Closed-loop frequency responses estimated from the in-process simulation.

Method (documented choice): the responses are *measured* on the nonlinear closed loop,
not derived from a linearisation - cross-spectral (H1) estimates
H(f) = sum_b P_xy,b(f) / sum_b P_xx,b(f) over a batch of seeds, with Welch/CSD segments
of ``nperseg`` ticks (scipy.signal.csd / welch, Hann window, 50 % overlap) on the settled
part of each run. Averaging P_xy and P_xx over seeds before dividing keeps the estimate
unbiased by output noise that is uncorrelated with the input.

* :func:`disturbance_responses` (Fig. 5.31): input u_f (along-hull water velocity, m/s),
  outputs X (m; |H| in s) and the ground velocity u_g (m/s; |H| dimensionless, the DRR's
  ratio frequency by frequency). Free drift gives |X/u_f| = 1/(2 pi f) (X is the integral
  of u_f) and |u_g/u_f| = 1. Beside each estimate, ``linear`` is the firmware's own
  closed-loop analysis (:meth:`firmware_sim.control.smc.SlidingModeController.error_response`)
  at the same frequencies; :func:`drr_over_spectrum` turns either into a DRR over the sea.
  The estimate is only meaningful where the sea has energy (elsewhere window leakage of
  the large low-frequency position wander dominates): :func:`energetic_band` gives the band
  where the u_f spectrum exceeds 1 % of its peak, as in Fig. 5.31 which superimposes the
  response over the disturbance spectrum.
* :func:`adv_to_propeller` (Figs. 6.11-12): input the ADV measurement noise held at each
  tick (m/s), output the propeller command n (rev/s), for the DCC with two EKF settings
  R_ADV. Paired runs: each seed is run twice, with and without the ADV noise (same sea,
  same draws of every other noise), and the output is the difference of the two propeller
  commands - the part of n the ADV noise caused. Without the pairing the sea-driven
  propeller motion swamps the coherence in the 0.1-0.3 Hz wave band. Cross-check: the
  firmware's linearised loop (:func:`firmware_sim.control.linear_dcc.adv_to_propeller`,
  every channel fused each tick with rate-scaled variance - the dissertation's "linear
  design techniques") is returned beside it as ``linear``; the simulated held 6 Hz ADV
  transmits somewhat less (about 0.6-1x of the linear gain).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.signal

from hil import study, world
from hil.scenario import Scenario


@dataclass(frozen=True)
class Response:
    """|H(f)| and coherence of one configuration; ``f`` Hz."""

    label: str
    f: np.ndarray
    mag: np.ndarray
    coherence: np.ndarray
    stats: dict
    linear: np.ndarray | None = None


def h1(x: np.ndarray, y: np.ndarray, fs: float, nperseg: int
       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(f, |H1|, coherence) of y over x, each (B, N), spectra averaged over B first."""
    f, pxy = scipy.signal.csd(x, y, fs=fs, nperseg=nperseg, axis=-1)
    _, pxx = scipy.signal.welch(x, fs=fs, nperseg=nperseg, axis=-1)
    _, pyy = scipy.signal.welch(y, fs=fs, nperseg=nperseg, axis=-1)
    sxy, sxx, syy = pxy.mean(axis=0), pxx.mean(axis=0), pyy.mean(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return f, np.abs(sxy) / sxx, np.abs(sxy) ** 2 / (sxx * syy)


def _settled(r: study.StudyResult, *series: np.ndarray) -> list[np.ndarray]:
    m = r.t >= r.scenario.run.settle_s
    return [np.asarray(x)[:, m] for x in series]


def sea_spectrum(s: Scenario, seeds: Sequence[int], nperseg: int = 512
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(f Hz, one-sided PSD of u_f (m/s)^2/Hz) of the scenario's sea, seed-averaged."""
    r = study.simulate(study.with_controller(s, "none"), seeds=seeds)
    (u,) = _settled(r, r.u_f)
    f, p = scipy.signal.welch(u, fs=s.run.control_rate_hz, nperseg=nperseg, axis=-1)
    return f, p.mean(axis=0)


def disturbance_responses(s: Scenario, etas: Sequence[float], seeds: Sequence[int],
                          nperseg: int = 512) -> dict[str, list[Response]]:
    """``{"x": |X/u_f| (s), "u_g": |u_g/u_f|}`` of ``s``'s SMC-family controller (smc or
    dcc) for each eta, and free drift (last), from one batch; each Response's ``linear`` is
    the analytic closed loop of the firmware SMC at that eta (free drift: 1/w and 1)."""
    from firmware_sim.control.smc import SlidingModeController
    from hil.study.controllers import smc_params

    seeds = list(seeds)
    ns = len(seeds)
    etas = [float(e) for e in etas]
    free = np.concatenate([np.zeros(len(etas) * ns, bool), np.ones(ns, bool)])
    eta = np.concatenate([np.repeat(etas, ns), np.full(ns, etas[0])])
    r = study.simulate(s, seeds=np.tile(seeds, len(etas) + 1), gains={"eta": eta, "free": free},
                       ekf="batch")
    st = r.stats()
    u, x, ug = _settled(r, r.u_f, r.x, r.u_g)
    out: dict[str, list[Response]] = {"x": [], "u_g": []}
    labels = [f"eta={e:g}" for e in etas] + ["free drift"]
    for i, label in enumerate(labels):
        sel = slice(i * ns, (i + 1) * ns)
        stats = {k: float(np.mean(v[sel])) for k, v in st.items()}
        for key, y in (("x", x), ("u_g", ug)):
            f, mag, coh = h1(u[sel], y[sel], s.run.control_rate_hz, nperseg)
            w = 2 * np.pi * f
            with np.errstate(divide="ignore"):
                if i < len(etas):
                    law = SlidingModeController(smc_params(s, etas[i]))
                    lin = np.abs(law.error_response(w, key))
                else:
                    lin = 1.0 / w if key == "x" else np.ones_like(w)
            out[key].append(Response(label, f, mag, coh, stats, lin))
    return out


def compare_with_analysis(f_sea: np.ndarray, p_sea: np.ndarray, ground: Sequence[Response]
                          ) -> dict:
    """Each ``ground`` response (|u_g/u_f| of :func:`disturbance_responses`, same frequency
    grid as the sea PSD ``p_sea`` at ``f_sea`` Hz) against its analysis: at the u_f spectral
    peak (``peak_hz``) the measured and analytic |u_g/u_f|, and the simulated DRR beside the
    DRR the analysis gives over the sea (:func:`drr_over_spectrum`)."""
    peak = int(np.argmax(np.where(f_sea > 0, p_sea, 0.0)))
    return {"peak_hz": float(f_sea[peak]), "gains": [
        {"label": g.label, "drr_sim": g.stats["drr"],
         "drr_analytic": drr_over_spectrum(f_sea, p_sea, g.linear),
         "mag_at_peak_sim": float(g.mag[peak]), "mag_at_peak_analytic": float(g.linear[peak])}
        for g in ground]}


def drr_over_spectrum(f: np.ndarray, psd: np.ndarray, mag: np.ndarray) -> float:
    """The DRR a linear loop with |u_g/u_f| = ``mag`` at ``f`` (Hz) gives on a sea whose
    u_f has the one-sided PSD ``psd`` on the same grid: sqrt(sum |H|^2 S / sum S), f > 0."""
    m = (f > 0) & np.isfinite(mag)
    return float(np.sqrt(np.sum(mag[m] ** 2 * psd[m]) / np.sum(psd[m])))


def energetic_band(f: np.ndarray, psd: np.ndarray, frac: float = 0.01) -> np.ndarray:
    """Mask of the frequencies where ``psd`` is at least ``frac`` of its peak."""
    return psd >= frac * np.max(psd)


def adv_to_propeller(s: Scenario, r_advs: Sequence[float], seeds: Sequence[int],
                     nperseg: int = 256) -> list[Response]:
    """|n/u_ADV| (rev/s per m/s) of the DCC for each EKF setting R_ADV ((mm/s)^2): all
    runs in one batch, paired with and without ADV noise (module docstring). ``stats`` are
    those of the noisy runs (what the vehicle does with that filter)."""
    s = study.with_controller(s, "dcc")
    seeds = list(seeds)
    ns, nr = len(seeds), len(r_advs)
    r_adv = np.repeat([float(v) for v in r_advs], 2 * ns)
    scale = np.tile(np.repeat([1.0, 0.0], ns), nr)
    r = study.simulate(s, seeds=np.tile(seeds, 2 * nr),
                       gains={"r_adv": r_adv, "adv_noise_scale": scale}, ekf="batch")
    st = r.stats()
    e, n = _settled(r, r.meas_noise["u_r"], r.n_cmd)
    out = []
    for i, ra in enumerate(r_advs):
        noisy = slice(2 * i * ns, (2 * i + 1) * ns)
        clean = slice((2 * i + 1) * ns, (2 * i + 2) * ns)
        f, mag, coh = h1(e[noisy], n[noisy] - n[clean], s.run.control_rate_hz, nperseg)
        out.append(Response(f"R_ADV={ra:g}", f, mag, coh,
                            {k: float(np.mean(v[noisy])) for k, v in st.items()},
                            linear_adv_to_propeller(s, ra, f)))
    return out


def linear_adv_to_propeller(s: Scenario, r_adv: float, f: np.ndarray) -> np.ndarray:
    """|n/u_ADV| of the firmware's linearised DCC loop at ``f`` (NaN at 0 and Nyquist)."""
    from firmware_sim.control import linear_dcc
    from firmware_sim.control.smc import SlidingModeController
    from hil.study.controllers import ekf_design, smc_params

    out = np.full(f.shape, np.nan)
    inside = (f > 0) & (f < 0.5 * s.run.control_rate_hz)
    ctrl = SlidingModeController(smc_params(s))
    u_c = world.current_along_hull(s) if s.current.speed_mps > 0 else 0.0
    out[inside] = np.abs(linear_dcc.adv_to_propeller(ekf_design(s, r_adv), ctrl, u_c,
                                                     f[inside]))
    return out
