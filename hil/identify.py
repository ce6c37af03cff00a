"""``identify``: the chapter-IV surge identification of a run, end to end.

Data (:mod:`hil.ident_data`) -> split into an identification part (the first
1 - ``holdout`` of the ticks) and a held-out tail -> stage 1, the chapter-IV Kalman filter /
RLS on the Euler regression (:func:`firmware_sim.control.ident.kf_rls`, C1..C5 -> alpha,
beta, gamma, tau by the delta method) on the velocity interpolated to the tick grid from the
densest channel -> stage 2, output error of the continuous model on every selected channel
at its own sample instants, started from stage 1 -> the model of stage 2 simulated from the
input alone over the whole record and compared with the held-out samples (NRMSE =
RMS(simulated - measured) / std(measured)) -> residual whiteness (autocorrelation and
Ljung-Box, 20 lags) of the stage-1 innovations (Fig. 4.7) and of the stage-2 residuals ->
per-shaft cubic speed -> voltage maps (:class:`firmware_sim.control.voltage_map.VoltageMap`,
the fit the motor task loads) from the steady (voltage, speed) pairs.

Published values: :data:`plant.surge.TABLE_4_1`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from firmware_sim.control import ident as est
from hil.ident_data import DataError, IdentData

FALLBACK_START = (-1.0, 0.02, -0.05, 2.0)
"""Stage-2 start when stage 1 is not physical (alpha >= 0, beta <= 0 or tau outside
0.2-60 s): generic magnitudes, not the published values."""

MIN_SAMPLES = 100
"""Velocity samples a channel needs in the identification part (a quarter of it held out)."""
LAGS = 20


@dataclass(frozen=True)
class IdentifyConfig:
    """``velocity``: adv, dvl or both; ``holdout``: fraction of the ticks held out (tail);
    ``r``, ``q``, ``forgetting``: stage-1 filter (R, q_ii, lambda); ``z``: bound width in
    sigmas; ``substeps``: RK4 steps per tick in stage 2."""

    velocity: str = "both"
    holdout: float = 0.3
    r: float = 0.01
    q: float = 0.0
    forgetting: float = 1.0
    z: float = est.Z95
    substeps: int = 2


def _published() -> dict[str, Any]:
    from plant.surge import TABLE_4_1

    return TABLE_4_1


def _split(ch: est.Channel, n_id: int) -> tuple[est.Channel, est.Channel]:
    a = ch.pos < n_id - 1
    b = ch.pos >= n_id
    return (est.Channel(ch.name, ch.pos[a], ch.values[a]),
            est.Channel(ch.name, ch.pos[b], ch.values[b]))


def _physical(v: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(v)) and v[0] < 0 and v[1] > 0 and 0.2 < v[3] < 60.0)


def _compare(e: est.Estimate) -> dict[str, dict[str, Any]]:
    pub = _published()
    d = e.as_dict()
    for name, row in d.items():
        b = pub[name]
        row["published"] = b.estimate
        row["published_band"] = [b.lower, b.upper]
        row["in_published_band"] = bool(b.lower <= row["estimate"] <= b.upper)
        row["error_pct"] = 100.0 * (row["estimate"] - b.estimate) / abs(b.estimate)
    return d


def identify(data: IdentData, cfg: IdentifyConfig = IdentifyConfig()) -> dict[str, Any]:
    """The identification summary (plain JSON types) plus ``_arrays`` for the plots."""
    if cfg.velocity not in ("adv", "dvl", "both"):
        raise DataError(f"--velocity: unknown {cfg.velocity!r}; use adv, dvl or both")
    if not (0.05 <= cfg.holdout <= 0.7):
        raise DataError(f"--holdout: {cfg.holdout} outside 0.05-0.7")
    wanted = ("adv", "dvl") if cfg.velocity == "both" else (cfg.velocity,)
    missing = [c for c in wanted if c not in data.channels]
    if cfg.velocity != "both" and missing:
        cols = "adv_u_r / adv_vel_body" if missing[0] == "adv" else "dvl_u_g / dvl_vel_body"
        raise DataError(f"{data.source}: no {missing[0]} velocity channel ({cols})")
    chans = [data.channels[c] for c in wanted if c in data.channels]
    if not chans:
        raise DataError(f"{data.source}: no velocity channel (ADV or DVL)")
    n_ticks = data.t.size
    n_id = int(round((1.0 - cfg.holdout) * n_ticks))
    ident, held = {}, {}
    for ch in chans:
        a, b = _split(ch, n_id)
        if a.pos.size < MIN_SAMPLES or b.pos.size < MIN_SAMPLES // 4:
            raise DataError(f"{data.source}: too short: channel {ch.name} has {a.pos.size} "
                            f"identification and {b.pos.size} held-out samples (need "
                            f">= {MIN_SAMPLES} and >= {MIN_SAMPLES // 4}; {n_ticks} ticks "
                            f"in all)")
        ident[ch.name], held[ch.name] = a, b
    if np.ptp(data.n2[:n_id]) == 0:
        raise DataError(f"{data.source}: the input is constant over the identification part "
                        f"(no excitation to identify from)")
    T = data.T
    # ---- stage 1: chapter IV KF/RLS on the Euler regression
    dense = max(ident.values(), key=lambda c: c.pos.size)
    grid = np.arange(n_id)
    u_grid = np.interp(grid, dense.pos, dense.values)
    y, phi = est.regression(u_grid, data.n2[:n_id], data.n1[:n_id])
    kf = est.kf_rls(y, phi, r=cfg.r, q=cfg.q, forgetting=cfg.forgetting)
    st1 = est.euler_map(kf.coeffs, kf.cov, T, cfg.z)
    # ---- stage 2: output error of the continuous model
    start = st1.values if _physical(st1.values) else np.asarray(FALLBACK_START)
    u0 = float(dense.values[0]) if dense.pos[0] < 2 else 0.0
    oe = est.output_error(list(ident.values()), data.n2[:n_id], data.n1[:n_id], T, start, u0,
                          cfg.substeps, cfg.z)
    th = oe.estimate.values
    # ---- held-out comparison: free-run simulation over the whole record
    sim = est.simulate(th, data.n2, data.n1, T, u0, substeps=cfg.substeps)
    sim1 = est.simulate(st1.values, data.n2, data.n1, T, u0, substeps=cfg.substeps) \
        if _physical(st1.values) else np.full(n_ticks, np.nan)
    held_out = {}
    for name, ch in held.items():
        s_at = np.interp(ch.pos, np.arange(n_ticks), sim)
        s1_at = np.interp(ch.pos, np.arange(n_ticks), sim1)
        held_out[name] = {"samples": int(ch.pos.size), "nrmse": est.nrmse(s_at, ch.values),
                          "rms_error_mps": float(np.sqrt(np.mean((s_at - ch.values) ** 2))),
                          "nrmse_stage1": est.nrmse(s1_at, ch.values)
                          if np.all(np.isfinite(s1_at)) else None}
    # ---- whiteness
    burn = max(10, kf.innovations.size // 10)
    innov = kf.innovations[burn:]
    q1, p1 = est.ljung_box(innov, LAGS)
    white = {"stage1_innovations": {"ljung_box_q": q1, "p_value": p1, "lags": LAGS,
                                    "white_at_5pct": bool(p1 > 0.05),
                                    "mean": float(np.mean(innov)), "std": float(np.std(innov))}}
    for name, r in oe.residuals.items():
        q2, p2 = est.ljung_box(r, LAGS)
        white[f"stage2_{name}"] = {"ljung_box_q": q2, "p_value": p2, "lags": LAGS,
                                   "white_at_5pct": bool(p2 > 0.05),
                                   "mean": float(np.mean(r)), "std": float(np.std(r))}
    maps, map_note = voltage_maps(data)
    summary: dict[str, Any] = {
        "source": data.source, "T_s": T, "ticks": int(n_ticks), "identification_ticks": n_id,
        "holdout_fraction": cfg.holdout, "input": data.input_source,
        "velocity_channels": {c: int(ident[c].pos.size) for c in ident},
        "stage1": {"method": st1.method, "R": cfg.r, "q_ii": cfg.q,
                   "forgetting": cfg.forgetting, "coefficients_C1_C5": kf.coeffs.tolist(),
                   "C3_implied_minus_C2_C1": float(-kf.coeffs[1] * kf.coeffs[0]),
                   "parameters": _compare(st1), "velocity_from": dense.name},
        "stage2": {"method": oe.estimate.method, "parameters": _compare(oe.estimate),
                   "channel_sigma_mps": oe.sigma, "nfev": oe.nfev, "converged": oe.success,
                   "started_from": "stage 1" if _physical(st1.values) else
                   "generic start (stage 1 not physical)"},
        "bounds": f"+/- {cfg.z:.2f} sigma of the covariance (stage 1: delta method on "
                  f"P*s^2/R; stage 2: s^2 (J^T W J)^-1)",
        "held_out": held_out, "nrmse_definition": "RMS(simulated - measured) / std(measured) "
        "on the held-out samples; the model is simulated from the input alone from t = 0",
        "whiteness": white, "voltage_maps": maps, "notes": list(data.notes),
    }
    if map_note:
        summary["notes"].append(map_note)
    summary["_arrays"] = {"kf": kf, "T": T, "sim": sim, "sim1": sim1, "channels": data.channels,
                          "n_id": n_id, "t": data.t, "residuals": oe.residuals,
                          "innovations": innov, "pairs": data.steady_pairs(), "maps": maps}
    return summary


def voltage_maps(data: IdentData) -> tuple[dict[str, Any] | None, str]:
    """Per-shaft cubic V(n) fitted to the steady pairs with the firmware's VoltageMap."""
    from firmware_sim.control.voltage_map import VoltageMap

    pairs = data.steady_pairs()
    if pairs is None:
        return None, "no shaft voltages/speeds in the data: no voltage maps fitted"
    out = {}
    notes = []
    for name, (v, n) in pairs.items():
        turning = np.abs(n) > 0.05
        try:
            m = VoltageMap.fit(v[turning], n[turning], degree=3)
        except ValueError as exc:
            notes.append(f"{name} voltage map: {exc}")
            continue
        pred = m.raw_voltage(n[turning])
        out[name] = {"poly_coeffs_ascending": [float(c) for c in m.poly.coef],
                     "odd_extension": m.odd_extension, "speed_range_rps": list(m.speed_range),
                     "pairs": int(turning.sum()),
                     "rms_fit_error_v": float(np.sqrt(np.mean((pred - v[turning]) ** 2))),
                     "speed_at_24v_rps": m.max_speed()}
    return out or None, "; ".join(notes)


def toml_fragment(summary: dict[str, Any]) -> str:
    """The identified model as TOML a scenario takes: ``[controller.model]`` (the firmware's
    surge model, hil.scenario.ModelSpec) with the 95 % bounds, the held-out NRMSE and the
    per-shaft voltage maps (for the motor drivers' configuration) as comments."""
    st = summary["stage2"]["parameters"]
    lines = [f"# phoenix-hil identify {summary['source']}",
             f"# output-error estimates, bounds {summary['bounds']}",
             "[controller.model]"]
    for name in est.PARAMS:
        p = st[name]
        lines.append(f"{name} = {p['estimate']:.6g}  # [{p['lower']:.6g}, {p['upper']:.6g}]")
    for c, d in summary["held_out"].items():
        lines.append(f"# held-out NRMSE ({c}): {d['nrmse']:.4g}")
    for shaft, m in (summary.get("voltage_maps") or {}).items():
        lines.append(f"# voltage map {shaft} (V from rev/s, ascending, odd extension "
                     f"{'on' if m['odd_extension'] else 'off'}): "
                     + ", ".join(f"{c:.6g}" for c in m["poly_coeffs_ascending"]))
    return "\n".join(lines) + "\n"


def format_table(summary: dict[str, Any]) -> str:
    """Human-readable result: both stages against Table 4.1, NRMSE, whiteness."""
    out = [f"{summary['source']}: {summary['ticks']} ticks at T = {summary['T_s']:g} s, "
           f"identification on the first {summary['identification_ticks']}, input from "
           f"{summary['input']}",
           f"velocity samples: {summary['velocity_channels']}",
           f"{'param':6s} {'published [band]':>28s} {'stage 1 (Euler KF)':>20s} "
           f"{'stage 2 (output error) [bounds]':>40s}"]
    s1, s2 = summary["stage1"]["parameters"], summary["stage2"]["parameters"]
    for name in est.PARAMS:
        p = s2[name]
        lo, hi = p["published_band"]
        out.append(f"{name:6s} {p['published']:9.4f} [{lo:8.4f},{hi:8.4f}] "
                   f"{s1[name]['estimate']:10.4f} ({s1[name]['error_pct']:+6.1f}%) "
                   f"{p['estimate']:9.4f} [{p['lower']:8.4f},{p['upper']:8.4f}] "
                   f"({p['error_pct']:+5.1f}%, {'in' if p['in_published_band'] else 'OUT of'}"
                   f" band)")
    for c, d in summary["held_out"].items():
        s1n = d["nrmse_stage1"]
        out.append(f"held-out {c}: NRMSE {d['nrmse']:.3f} (RMS error {d['rms_error_mps']:.4f}"
                   f" m/s, {d['samples']} samples; stage-1 model "
                   f"{'n/a' if s1n is None else f'{s1n:.3f}'})")
    for k, w in summary["whiteness"].items():
        out.append(f"whiteness {k}: Ljung-Box Q({w['lags']}) = {w['ljung_box_q']:.1f}, "
                   f"p = {w['p_value']:.3g} ({'white' if w['white_at_5pct'] else 'not white'}"
                   f"), mean {w['mean']:+.4f}, std {w['std']:.4f} m/s")
    for shaft, m in (summary.get("voltage_maps") or {}).items():
        coeffs = ", ".join(f"{c:.4g}" for c in m["poly_coeffs_ascending"])
        out.append(f"voltage map {shaft}: V(n) coeffs [{coeffs}]"
                   f", {m['pairs']} steady pairs, RMS fit {m['rms_fit_error_v']:.3f} V, "
                   f"{m['speed_at_24v_rps']:.2f} rev/s at 24 V")
    out += [f"note: {n}" for n in summary["notes"]]
    return "\n".join(out)


def plot(summary: dict[str, Any], path) -> None:
    """PNG: parameter and covariance evolution (stage 1), residual autocorrelation,
    simulated vs measured velocity (held-out part shaded), voltage maps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = summary["_arrays"]
    kf, T = a["kf"], a["T"]
    th = kf.theta
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = T / (1.0 - th[:, 1])
        hist = {"alpha": th[:, 0] / T, "beta": th[:, 4] * tau / T**2,
                "gamma": th[:, 3] * tau / T**2, "tau": tau}
    pub = _published()
    fig, ax = plt.subplots(3, 2, figsize=(12, 10))
    tk = (np.arange(th.shape[0]) + 2) * T
    for name, sty in zip(est.PARAMS, ("-", "--", "-.", ":"), strict=True):
        ax[0, 0].plot(tk, hist[name] / pub[name].estimate, sty, label=name)
    ax[0, 0].set_ylim(-1, 3)
    ax[0, 0].set_title("stage 1 parameter evolution / Table 4.1 (cf. Fig. 4.5)")
    ax[0, 0].legend()
    ax[0, 0].set_xlabel("time (s)")
    for i in range(5):
        ax[0, 1].semilogy(tk, kf.p_diag[:, i], label=f"P{i + 1}{i + 1} (C{i + 1})")
    ax[0, 1].set_title("stage 1 covariance evolution (cf. Fig. 4.6)")
    ax[0, 1].legend(fontsize=7)
    lags = np.arange(LAGS + 1)
    acf = est.autocorrelation(a["innovations"], LAGS)
    ax[1, 0].stem(lags, acf)
    band = 1.96 / math.sqrt(a["innovations"].size)
    ax[1, 0].axhspan(-band, band, color="0.85")
    for name, r in a["residuals"].items():
        ax[1, 0].plot(lags, est.autocorrelation(r, LAGS), "o--", ms=3, label=f"stage 2 {name}")
    ax[1, 0].set_title("residual autocorrelation (stage 1 stems; cf. Fig. 4.7)")
    ax[1, 0].legend(fontsize=7)
    ax[1, 0].set_xlabel("lag (samples)")
    t = a["t"] - a["t"][0]
    for name, ch in a["channels"].items():
        ax[1, 1].plot(ch.pos * T, ch.values, ".", ms=1.5, label=f"measured {name}")
    ax[1, 1].plot(t, a["sim"], "k-", lw=1, label="stage 2 model")
    if np.all(np.isfinite(a["sim1"])):
        ax[1, 1].plot(t, a["sim1"], "r-", lw=0.7, label="stage 1 model")
    ax[1, 1].axvspan(t[a["n_id"]], t[-1], color="0.9", zorder=0)
    ax[1, 1].set_title("simulated vs measured (held out shaded; cf. Fig. 4.8)")
    ax[1, 1].legend(fontsize=7)
    ax[1, 1].set_xlabel("time (s)")
    ax[1, 1].set_ylabel("u_r (m/s)")
    sel = t >= t[a["n_id"]]
    ax[2, 0].plot(t[sel], a["sim"][sel], "k-", lw=1)
    for ch in a["channels"].values():
        m = ch.pos >= a["n_id"]
        ax[2, 0].plot(ch.pos[m] * T, ch.values[m], ".", ms=2)
    ax[2, 0].set_title("held-out part")
    pairs, maps = a["pairs"], a["maps"] or {}
    if pairs is not None:
        from numpy.polynomial import Polynomial

        for name, (v, n) in pairs.items():
            ax[2, 1].plot(n, v, ".", ms=2, label=f"{name} steady pairs")
            if name in maps:
                g = np.linspace(min(n.min(), 0), n.max(), 100)
                p = Polynomial(maps[name]["poly_coeffs_ascending"])
                vv = np.sign(g) * p(np.abs(g)) if maps[name]["odd_extension"] else p(g)
                ax[2, 1].plot(g, vv, "-", label=f"{name} cubic")
        ax[2, 1].legend(fontsize=7)
    ax[2, 1].set_title("shaft speed -> motor voltage (cf. Fig. 4.9)")
    ax[2, 1].set_xlabel("shaft speed (rev/s)")
    ax[2, 1].set_ylabel("voltage (V)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
