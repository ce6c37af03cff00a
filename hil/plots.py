"""PNG plots in the style of the dissertation's figures (matplotlib, Agg backend).

:func:`plot_run`: position (Fig. 5.26 / 6.3 / 8.3), propeller rpm (Fig. 5.27 / 8.4), fluid
velocity estimate vs truth (Fig. 6.8 / 8.7) and thrust estimate vs truth (Fig. 6.4 / 8.8)
for one run of a :class:`hil.study.StudyResult`. :func:`plot_sweep`: DRR vs normalised
input (Fig. 8.9). :func:`plot_freqresp`: closed-loop |X/u_f| over the sea spectrum
(Fig. 5.31) and the ADV -> propeller transfer (Figs. 6.11-12).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Lay out ``fig``, write it to ``path`` (folders made), close it; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_run(result, path: Path, index: int = 0, title: str = "") -> Path:
    """Four stacked panels of run ``index``: X (m), n (rpm), u_f (m/s), F (m/s^2)."""
    t = result.t
    est = result.est
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    ax[0].plot(t, result.x[index], "k-", lw=0.8, label="simulated")
    if "x" in est:
        ax[0].plot(t, est["x"][index], "r--", lw=0.8, label="estimated")
    ax[0].axhline(result.scenario.run.setpoint_m, color="0.6", lw=0.6)
    ax[0].set_ylabel("Position (m)")
    ax[1].plot(t, result.n_cmd[index] * 60.0, "k-", lw=0.8)
    n_max = result.scenario.controller.smc.n_max_rpm
    for sgn in (-1, 1):
        ax[1].axhline(sgn * n_max, color="r", lw=0.6, ls=":")
    ax[1].set_ylabel("Propeller Revs (RPM)")
    ax[2].plot(t, result.u_f[index], "k-", lw=0.8, label="actual")
    if "u_f" in est:
        ax[2].plot(t, est["u_f"][index], "r--", lw=0.8, label="estimated")
    ax[2].set_ylabel("Fluid velocity (m/s)")
    ax[3].plot(t, result.thrust[index], "k-", lw=0.8, label="actual")
    if "thrust" in est:
        ax[3].plot(t, est["thrust"][index], "r--", lw=0.8, label="estimated")
    ax[3].set_ylabel("Thrust (m/s$^2$)")
    ax[3].set_xlabel("Time (s)")
    for a in ax:
        a.grid(True, lw=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="upper right", fontsize=8)
    if title:
        ax[0].set_title(title)
    return save_figure(fig, path)


def plot_sweep(points: Sequence[dict], path: Path, title: str = "",
               published: bool = True, one_shaft: Sequence[dict] | None = None) -> Path:
    """Fig. 8.9: DRR vs sigma_n/n_max, one marker per gain (mean with the seed spread as
    error bars), the free-drift point at zero input; ``one_shaft``: the same sweep with the
    starboard shaft stopped (dashed). ``published`` superimposes each Table 8.1 run
    (:data:`hil.table81.TABLE_8_1`) labelled with its gain, joined by a dotted line to the
    simulated point of that gain (and of one shaft for the single-shaft run); short runs
    are triangles, the single-shaft run a square, the ADV-noise runs crosses; the two runs
    whose sigma_n/n_max unit is unclear are drawn hollow at the simulated input of their
    gain. ``points``: dicts with label, eta, input, drr, input_sd, drr_sd."""
    from hil.table81 import ETA_OF_GAIN, TABLE_8_1

    fig, ax = plt.subplots(figsize=(8, 6))
    curves = [(points, "k", "-", "simulation, both shafts")]
    if one_shaft:
        curves.append((one_shaft, "tab:blue", "--", "simulation, starboard shaft stopped"))
    sim: dict[tuple[bool, float], dict] = {}
    for pts, color, ls, label in curves:
        if not pts:
            continue
        ax.plot([p["input"] for p in pts], [p["drr"] for p in pts], color=color, ls=ls, lw=0.8,
                label=label)
        for p in pts:
            sim[(pts is one_shaft, p["eta"])] = p
            ax.errorbar(p["input"], p["drr"], xerr=p.get("input_sd", 0),
                        yerr=p.get("drr_sd", 0), fmt="o", color=color, ms=4, capsize=2)
            gain = next((g for g, e in ETA_OF_GAIN.items() if e == p["eta"]), None)
            ax.annotate(f"{gain} ({p['label']})" if gain else p["label"],
                        (p["input"], p["drr"]), textcoords="offset points",
                        xytext=(5, -10 if pts is one_shaft else 5), fontsize=8, color=color)
    if published:
        seen: set[str] = set()
        for r in TABLE_8_1:
            ref = sim.get((r.single_shaft and bool(one_shaft), r.eta))
            x = r.rpm_std_norm if r.rpm_std_norm is not None else (
                ref["input"] if ref else None)
            if x is None:
                continue
            kind = ("short run (4 min)" if r.short else "single shaft" if r.single_shaft
                    else "ADV noise problem")
            marker = {"short run (4 min)": "^", "single shaft": "s",
                      "ADV noise problem": "x"}[kind]
            hollow = r.rpm_std_norm is None
            ax.plot(x, r.drr, marker, color="tab:red", ms=7,
                    mfc="none" if hollow or marker == "^" else "tab:red",
                    label=None if kind in seen else f"Table 8.1: {kind}")
            seen.add(kind)
            ax.annotate(r.gain + (" (sigma_n unit?)" if hollow else ""), (x, r.drr),
                        textcoords="offset points", xytext=(6, 2), fontsize=7,
                        color="tab:red")
            if ref:
                ax.plot([x, ref["input"]], [r.drr, ref["drr"]], ":", color="tab:red", lw=0.6)
    ax.axhline(1.0, color="0.5", lw=0.6, ls=":")
    ax.set_xlabel("normalized input  ($\\sigma_n / n_{max}$)")
    ax.set_ylabel("disturbance rejection ratio  ($\\sigma_{u_g}/\\sigma_{u_f}$)")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper right", fontsize=7)
    if title:
        ax.set_title(title)
    return save_figure(fig, path)


def plot_freqresp(f_sea: np.ndarray, s_sea: np.ndarray, curves: dict[str, tuple],
                  adv: dict[str, tuple], path: Path, ground: dict[str, tuple] | None = None,
                  analytic: dict[str, tuple] | None = None) -> Path:
    """Top: |X/u_f| (s) per gain over the normalised sea spectrum; then (with ``ground``)
    |u_g/u_f| per gain, with ``analytic`` (the closed-loop analysis, same labels) dashed in
    the same colour; bottom (when ``adv`` is not empty): |n/u_ADV| per R_ADV (rev/s per
    m/s). Every dict: label -> (f Hz, magnitude)."""
    rows = 1 + bool(ground) + bool(adv)
    fig, ax = plt.subplots(rows, 1, figsize=(8, 4 * rows), squeeze=False)
    ax = ax[:, 0]
    for label, (f, mag) in curves.items():
        ax[0].loglog(f, mag, lw=1.0, label=label)
    ax2 = ax[0].twinx()
    ax2.plot(f_sea, s_sea / np.max(s_sea), "k:", lw=0.8, label="u_f spectrum (norm.)")
    ax2.set_ylabel("normalised u_f PSD")
    ax[0].set_xlabel("Frequency (Hz)")
    ax[0].set_ylabel("|X / u_f| (s)")
    ax[0].legend(loc="lower left", fontsize=8)
    ax[0].grid(True, which="both", lw=0.3)
    if ground:
        for label, (f, mag) in ground.items():
            (line,) = ax[1].semilogx(f, mag, lw=1.0, label=f"{label} simulated")
            if analytic and label in analytic:
                fa, ma = analytic[label]
                ax[1].semilogx(fa, ma, "--", color=line.get_color(), lw=1.0,
                               label=f"{label} analytic")
        ax3 = ax[1].twinx()
        ax3.plot(f_sea, s_sea / np.max(s_sea), "k:", lw=0.8)
        ax3.set_ylabel("normalised u_f PSD")
        ax[1].axhline(1.0, color="0.5", lw=0.5)
        ax[1].set_xlabel("Frequency (Hz)")
        ax[1].set_ylabel("|u_g / u_f|")
        ax[1].legend(loc="upper left", fontsize=7)
        ax[1].grid(True, which="both", lw=0.3)
    if adv:
        a = ax[-1]
        for label, (f, mag) in adv.items():
            a.loglog(f, mag, lw=1.0, label=label)
        a.set_xlabel("Frequency (Hz)")
        a.set_ylabel("|n / u_ADV| ((rev/s)/(m/s))")
        a.legend(fontsize=8)
        a.grid(True, which="both", lw=0.3)
    return save_figure(fig, path)
