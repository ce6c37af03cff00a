"""``arfit``: AR models of a wave record vs order (dissertation III.D, Figs. 3.5-3.7).

For each order p the AR(p) model is fitted by batch least squares (all orders in one QR on
a common window, :func:`firmware_sim.control.ar.fit_ar_nested`) and Yule-Walker
(:func:`firmware_sim.control.ar.fit_ar`, whose least-squares fit is the one the DCC's EKF
model comes from at run start)
and, at the orders of :func:`rls_orders`, by recursive least squares
(:func:`firmware_sim.control.ar.fit_ar_rls`, chapter III's algorithm; its innovation variance
is the mean squared a-priori residual of the record's second half). Reported per order:
the innovation variance normalised by the series variance, and the spectral mismatch
between the AR spectrum S(f) = 2 sigma_e^2 / fs / |1 - sum a_k exp(-i 2 pi f k / fs)|^2
and the Welch PSD (scipy.signal.welch, Hann, ``nperseg`` samples): the mean of
|log10(S_AR / S_Welch)| over the frequencies where the Welch PSD exceeds 1 % of its peak
(0.1 = 26 % average misfit, 0.3 = a factor 2).

"Flattens": the smallest order whose normalised innovation variance is within
:data:`FLAT_TOL` (10 %) of the value at the highest order fitted.

Series: ``elevation`` (z, m) of a Spotter displacement record (the shipped buoy record by
default), or ``velocity`` - the north water-particle velocity (m/s) at ``depth`` by the
plant's FFT depth transfer (chapter III.E, :func:`plant.seaway.record.velocity_from_displacements`);
``fs`` resamples (scipy.signal.resample_poly) e.g. to the firmware's 8 Hz for an EKF model.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

FLAT_TOL = 0.10
NPERSEG = 512


@dataclass(frozen=True)
class Series:
    values: np.ndarray
    fs: float
    what: str
    unit: str


def load_series(record: str, series: str = "elevation", depth_m: float = 22.5,
                water_depth_m: float = 45.0, fs: float | None = None) -> Series:
    """The record's elevation or velocity series (module doc); ValueError naming the problem."""
    from plant.seaway.record import load_spotter_csv, sample_rate, velocity_from_displacements

    if record == "buoy":
        from hil.data import BUOY_RECORD, data_file

        path = data_file(BUOY_RECORD)
    else:
        path = Path(record)
        if not path.is_file():
            raise ValueError(f"RECORD: no such file {record!r} (or 'buoy' for the shipped one)")
    t, x, y, z = load_spotter_csv(path)
    for name, v in (("x", x), ("y", y), ("z", z)):
        if not np.all(np.isfinite(v)):
            raise ValueError(f"RECORD {path}: column {name} holds NaN/inf")
    f0 = sample_rate(t)
    if series == "elevation":
        v, unit = z - z.mean(), "m"
    elif series == "velocity":
        v = velocity_from_displacements(x, y, z, f0, depth_m, water_depth_m)[:, 0]
        unit = "m/s"
    else:
        raise ValueError(f"--series: unknown {series!r}; use elevation or velocity")
    what = f"{series} of {path.name}" + (f" at {depth_m:g} m in {water_depth_m:g} m"
                                        if series == "velocity" else "")
    if fs is not None and abs(fs - f0) > 1e-9:
        from scipy.signal import resample_poly

        r = Fraction(fs / f0).limit_denominator(1000)
        v = resample_poly(v, r.numerator, r.denominator)
        what += f", resampled {f0:g} -> {fs:g} Hz"
        f0 = float(f0 * r)
    return Series(np.asarray(v, float), float(f0), what, unit)


def ar_spectrum(coeffs: np.ndarray, var: float, fs: float, f: np.ndarray) -> np.ndarray:
    """One-sided AR spectrum (units^2/Hz) at frequencies f (Hz)."""
    k = np.arange(1, coeffs.size + 1)
    z = np.exp(-2j * np.pi * np.outer(f, k) / fs)
    return 2.0 * var / fs / np.abs(1.0 - z @ coeffs) ** 2


def rls_orders(orders: list[int]) -> list[int]:
    """Orders also fitted by RLS (a Python loop, p^2 per sample): <= 16 and multiples of 25."""
    return [p for p in orders if p <= 16 or p % 25 == 0]


def analyse(s: Series, orders: list[int], rls: list[int] | None = None) -> dict[str, Any]:
    """Per-order fits, variance and mismatch curves, the flattening order; RLS at the
    orders ``rls`` (default :func:`rls_orders`)."""
    from scipy.signal import welch

    from firmware_sim.control.ar import fit_ar, fit_ar_nested, fit_ar_rls

    x = s.values
    if x.size < 4 * max(orders) + 1:
        raise ValueError(f"RECORD: {x.size} samples are too short for order {max(orders)} "
                         f"(need >= {4 * max(orders) + 1})")
    var0 = float(np.var(x))
    f, pw = welch(x, fs=s.fs, nperseg=min(NPERSEG, x.size))
    band = pw >= 0.01 * pw.max()
    rls_at = rls_orders(orders) if rls is None else list(rls)
    rows = []
    nested = fit_ar_nested(x, max(orders))
    for p in orders:
        ls = nested[p - 1]
        yw = fit_ar(x, p, "yule-walker")
        row = {"order": p, "ls_var_norm": ls.innovation_var / var0,
               "yw_var_norm": yw.innovation_var / var0, "ls_stable": ls.is_stable(),
               "mismatch_ls": float(np.mean(np.abs(np.log10(
                   ar_spectrum(ls.coeffs, ls.innovation_var, s.fs, f[band]) / pw[band]))))}
        if p in rls_at:
            r = fit_ar_rls(x, p)
            row["rls_var_norm"] = r.innovation_var / var0
            row["rls_vs_ls_coeff_max_abs_diff"] = float(np.max(np.abs(r.coeffs - ls.coeffs)))
        rows.append(row)
    v = np.array([r["ls_var_norm"] for r in rows])
    flat = next(r["order"] for r, vv in zip(rows, v, strict=True) if vv <= (1 + FLAT_TOL) * v[-1])
    drop = next(r["order"] for r, vv in zip(rows, v, strict=True)
                if v[0] - vv >= 0.9 * (v[0] - v[-1]))
    mm = np.array([r["mismatch_ls"] for r in rows])
    return {"series": s.what, "unit": s.unit, "fs_hz": s.fs, "samples": int(x.size),
            "variance": var0, "orders": rows, "flattens_at_order": int(flat),
            "flat_tolerance": FLAT_TOL, "order_90pct_of_decrease": int(drop),
            "best_mismatch_order": int(orders[int(np.argmin(mm))]),
            "_welch": (f, pw, band)}


def export(s: Series, order: int) -> dict[str, Any]:
    """The AR(order) least-squares model in the DccTask ``ar`` form (firmware_sim.tasks.dcc:
    coeffs a_1..a_p, innovation_var, mean; the EKF needs the series at its period T)."""
    from firmware_sim.control.ar import fit_ar

    m = fit_ar(s.values, order, "ls")
    return {"coeffs": [float(c) for c in m.coeffs], "innovation_var": float(m.innovation_var),
            "mean": float(m.mean), "fs_hz": s.fs, "stable": m.is_stable(), "unit": s.unit}


def export_toml(ar: dict[str, Any], what: str) -> str:
    return (f"# phoenix-hil arfit: AR({len(ar['coeffs'])}) of {what} at {ar['fs_hz']:g} Hz "
            f"(DccTask 'ar' parameters; stable: {ar['stable']})\n[ar]\n"
            f"coeffs = [{', '.join(f'{c:.10g}' for c in ar['coeffs'])}]\n"
            f"innovation_var = {ar['innovation_var']:.10g}\nmean = {ar['mean']:.10g}\n")


def plot(s: Series, result: dict[str, Any], path: Path, show_orders: tuple[int, ...]) -> None:
    """PNG: variance vs order (Fig. 3.5), mismatch vs order, AR spectra vs Welch (3.6-3.7)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from firmware_sim.control.ar import fit_ar

    rows = result["orders"]
    o = [r["order"] for r in rows]
    fig, ax = plt.subplots(3, 1, figsize=(8, 10))
    ax[0].plot(o, [r["ls_var_norm"] for r in rows], ".-", label="least squares")
    ax[0].plot(o, [r["yw_var_norm"] for r in rows], "--", label="Yule-Walker")
    ro = [r for r in rows if "rls_var_norm" in r]
    ax[0].plot([r["order"] for r in ro], [r["rls_var_norm"] for r in ro], "s", label="RLS")
    ax[0].axvline(result["flattens_at_order"], color="0.6")
    ax[0].set_yscale("log")
    ax[0].set_xlabel("AR order")
    ax[0].set_ylabel("innovation variance / variance")
    ax[0].set_title(f"{s.what}: flattens at order {result['flattens_at_order']} (cf. Fig. 3.5)")
    ax[0].legend()
    ax[1].plot(o, [r["mismatch_ls"] for r in rows], ".-")
    ax[1].set_xlabel("AR order")
    ax[1].set_ylabel("mean |log10(S_AR/S_Welch)|")
    f, pw, band = result["_welch"]
    ax[2].semilogy(f, pw, "k", lw=2, label="Welch PSD")
    for p in show_orders:
        m = fit_ar(s.values, p, "ls")
        ax[2].semilogy(f, ar_spectrum(m.coeffs, m.innovation_var, s.fs, f), label=f"AR({p})")
    ax[2].set_xlim(0, min(1.0, s.fs / 2))
    ax[2].set_ylim(pw[band].min() * 0.01, pw.max() * 10)
    ax[2].set_xlabel("frequency (Hz)")
    ax[2].set_ylabel(f"PSD ({s.unit}^2/Hz)")
    ax[2].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
