"""Plots of a seaway estimate (matplotlib, Agg): the polar directional spectrum (MEM) and the
1-D spectrum with the mean direction and spread per frequency (dissertation Figs. 8.12-8.13).

Polar axes: angle = direction the waves come FROM, degrees true, north up, clockwise;
radius = frequency [Hz]; colour = E(f, theta) [m^2/Hz/rad].
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hil.plots import save_figure  # noqa: E402


def plot_seaway(est, path: Path, title: str = "") -> Path:
    """Polar E(f, theta) beside E(f) (corrected and at encounter frequency) and direction."""
    fig = plt.figure(figsize=(12, 5.5))
    ax = fig.add_subplot(1, 2, 1, projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    u = est.used
    f = est.f[u]
    spec = est.directional_spectrum()[u]
    th = np.deg2rad(np.append(est.grid_from_deg, 360.0))
    mesh = ax.pcolormesh(th, f, np.concatenate([spec, spec[:, :1]], axis=1), shading="auto",
                         cmap="viridis")
    fig.colorbar(mesh, ax=ax, pad=0.1, label="E(f, dir) (m$^2$/Hz/rad)")
    ax.set_title("MEM directional spectrum\n(direction waves come FROM, deg true; radius Hz)",
                 fontsize=9)
    ax1 = fig.add_subplot(1, 2, 2)
    ax1.plot(f, est.density[u], "k-", label="E(f), Doppler-corrected" if est.doppler
             else "E(f)")
    if est.doppler:
        enc = est.encounter_density
        ax1.plot(est.f[enc > 0], enc[enc > 0], "k:", label="E(f_e) uncorrected")
    ax1.set_xlabel("frequency (Hz)")
    ax1.set_ylabel("E (m$^2$/Hz)")
    ax2 = ax1.twinx()
    ax2.errorbar(f, est.mean_from_deg[u], yerr=est.spread_deg[u], fmt="r.", ms=3, lw=0.5,
                 label="mean direction +/- spread")
    ax2.set_ylabel("direction FROM (deg true)", color="r")
    ax2.set_ylim(0, 360)
    ax1.legend(loc="upper right", fontsize=8)
    ax1.set_title(f"Hs {est.hs_m:.2f} m, Tp {est.tp_s:.1f} s, bulk from "
                  f"{est.bulk_from_deg:.0f} deg true, spread {est.bulk_spread_deg:.0f} deg",
                  fontsize=9)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path, dpi=100)
