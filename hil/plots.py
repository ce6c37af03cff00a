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


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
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
    return _save(fig, path)


TABLE_8_1 = (  # published experiment (DRR, sigma_n/n_max, gain) - Table 8.1, for comparison
    (0.4312, 0.265, "high"), (0.5090, 0.285, "high"), (0.5508, 0.108, "high, one shaft"),
    (0.3620, 0.192, "medium-high"), (0.3978, 0.126, "medium-low"), (0.4957, 0.083, "low"),
    (0.3587, 0.202, "medium-high"), (0.4276, 0.144, "medium-low"),
)
"""Table 8.1 rows with a sigma_n/n_max in the stated unit (the 2.96 and 3.08 entries of the
4/2/99 runs 4-5 are not normalised and are left out)."""


def plot_sweep(points: Sequence[dict], path: Path, title: str = "",
               published: bool = True) -> Path:
    """DRR vs sigma_n/n_max, one marker per gain (mean with the seed spread as error bars),
    the free-drift point at zero input; ``published`` adds Table 8.1's experimental points
    as in Fig. 8.9. ``points``: dicts with label, input, drr, input_sd, drr_sd."""
    fig, ax = plt.subplots(figsize=(7, 5))
    if published:
        ax.plot([p[1] for p in TABLE_8_1], [p[0] for p in TABLE_8_1], "x", color="0.45",
                label="Table 8.1 (Monterey Harbor 1999)")
    xs = [p["input"] for p in points]
    ys = [p["drr"] for p in points]
    ax.plot(xs, ys, "k-", lw=0.8, label="simulation (this study)")
    for p in points:
        ax.errorbar(p["input"], p["drr"], xerr=p.get("input_sd", 0), yerr=p.get("drr_sd", 0),
                    fmt="o", color="k", ms=4, capsize=2)
        ax.annotate(p["label"], (p["input"], p["drr"]), textcoords="offset points",
                    xytext=(5, 5), fontsize=9)
    ax.axhline(1.0, color="0.5", lw=0.6, ls=":")
    ax.set_xlabel("normalized input  ($\\sigma_n / n_{max}$)")
    ax.set_ylabel("disturbance rejection ratio  ($\\sigma_{u_g}/\\sigma_{u_f}$)")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(True, lw=0.3)
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title)
    return _save(fig, path)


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
    return _save(fig, path)
