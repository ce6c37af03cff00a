"""The full-stack drills (lockstep by default, realtime on request): each drives
:func:`hil.drills.core.hil_run` (:mod:`hil.runner`: plant process, device bridge,
executive) and measures the safety task's events, the serial counters and the bus fields
in the run's MCAP log.

failed-shaft and current-step hand their physical fault to a plant process started for
the drill; leak and low-battery go to the runner's plant too (the plant's truth -> the
aux board's leak / battery lines -> aux task -> safety task; leak's drive-home override
written by the runner, ``RunConfig.override_at_s``); dvl-dropout, adv-garbage and
compass-stuck hand their device fault to the device bridge (``RunConfig.faults``:
FaultyDevice around the emulator, polled at t = k * period). Each has an in-process or
device-level fallback in :mod:`hil.drills.inprocess` (``mode="inprocess"``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from hil.faults import plan

from . import inprocess
from .core import (
    FAILED_SHAFT_AT_S,
    Check,
    Drill,
    DrillResult,
    completed,
    dn_std_series,
    either,
    first_event,
    gt,
    hil_run,
    log_seq,
    log_series,
    lt,
    new_samples,
    sim_value,
    truth_x,
    window_x,
)


def dvl_dropout_stack(seed: int = 1, start_s: float = 200.0, duration_s: float = 30.0,
                      run_s: float = 400.0, mode: str = "lockstep", out_dir=None
                      ) -> DrillResult:
    """dvl-dropout through the full stack: the device bridge's FaultyDevice silences the
    DVL emulator (``off``); the safety task degrades the DVL (the DCC's EKF dead-reckons
    without it) and recovers when the pings return; station is held. The fault's effect:
    DVL samples reaching the bus in the window vs the equally long window before it."""

    spec = f"off:target=dvl,start_s={start_s:g},duration_s={duration_s:g}"
    fp = plan(cli=[spec])
    end = start_s + duration_s
    with hil_run(seed, run_s, out_dir=out_dir, mode=mode, faults=[spec],
                 settle_s=min(60.0, 0.5 * start_s)) as (summary, run, _):
        t, seq, _ = log_seq(run, "dvl_vel_body")
        tu, _, use = log_seq(run, "safety_use")
    ev = summary.get("safety_events", [])
    deg = first_event(ev, "dvl", "degrade", start_s)
    rec = first_event(ev, "dvl", "recovered", end)
    win = (tu >= start_s + 2.5) & (tu < end)
    x_win, x_after = window_x(run, start_s, end), window_x(run, start_s, end + 30.0)
    m = {"dvl_samples_in_window": new_samples(t, seq, start_s, end),
         "dvl_samples_window_before": new_samples(t, seq, max(0.0, start_s - duration_s),
                                                   start_s),
         "dcc_dvl_dropped_pct": 100.0 * float(np.mean([not u[0] for u, w in zip(
             use, win, strict=True) if w])) if win.any() else math.nan,
         "position_std_m_window": float(np.std(x_win)) if x_win.size else math.nan,
         "excursion_m": float(np.max(np.abs(x_after))) if x_after.size else math.nan,
         "degrade_after_s": (deg["t"] - start_s) if deg else math.nan,
         "recovered_after_s": (rec["t"] - end) if rec else math.nan,
         "false_alarms_before": float(sum(e["t"] < start_s for e in ev if e["cause"] == "dvl"))}
    expected = 2.0 * min(duration_s, start_s)  # 2 Hz pings
    checks = [
        completed(summary, run_s),
        Check("monitor degrades within 2.5 s (stale DVL)", m["degrade_after_s"],
              deg is not None and 0 <= m["degrade_after_s"] <= 2.5, "s"),
        Check("monitor recovers within 1 s of the DVL's return", m["recovered_after_s"],
              rec is not None and 0 <= m["recovered_after_s"] <= 1.0, "s"),
        Check("no DVL event before the dropout", m["false_alarms_before"],
              m["false_alarms_before"] == 0),
        gt("DCC told to drop the DVL (safety_use) in the window", m["dcc_dvl_dropped_pct"],
            95.0, "%"),
        lt("position std during the dropout", 100 * m["position_std_m_window"], 15.0, "cm"),
        lt("max |X| during and 30 s after", m["excursion_m"], 1.0, "m"),
        Check(f"fault took effect: DVL samples on the bus in the window (window before: "
              f"{m['dvl_samples_window_before']})", m["dvl_samples_in_window"],
              m["dvl_samples_in_window"] == 0
              and m["dvl_samples_window_before"] >= 0.9 * expected),
    ]
    return DrillResult("dvl-dropout", mode, checks, fp.as_list(), ev,
                       "DVL emulator silenced in the device bridge (FaultyDevice off)", m)


AUX_REPORT_S = 1.0
"""s between the aux board's leak / battery reports (1 Hz serial lines, the run's counters):
the full stack's alarm latency is up to one report plus one tick."""


def _volts(run: Any, t0: float, t1: float) -> np.ndarray:
    """Commanded propeller voltages (V, port/stbd) of the ticks with t0 <= t < t1 (s)."""
    ks = sorted(k for k in run.series.volts if t0 <= k * run.stack.period < t1)
    return np.array([run.series.volts[k] for k in ks], float).reshape(-1, 2)


def leak_stack(seed: int = 1, at_s: float = 150.0, override_s: float = 210.0,
               run_s: float = 450.0, mode: str = "lockstep", out_dir=None) -> DrillResult:
    """leak through the full stack: the plant's leak fault reaches the aux board's leak
    line (device bridge) -> aux task -> safety task, which aborts (motors to 0 V); at
    ``override_s`` the runner (the operator) sets the drive-home override and the DCC
    brings the vehicle back."""

    spec = f"leak:start_s={at_s:g}"
    fp = plan(cli=[spec])
    with hil_run(seed, run_s, out_dir=out_dir, mode=mode, faults=[spec],
                 settle_s=min(60.0, 0.5 * at_s), override_at_s=override_s) as (summary, run, _):
        ev = summary.get("safety_events", [])
    ab = first_event(ev, "leak", "abort", at_s)
    home = next((e for e in ev if e["action"] == "drive_home"), None)
    t_ab = ab["t"] if ab else at_s
    v_abort = _volts(run, t_ab + run.stack.period, override_s)
    x_abort = window_x(run, at_s, override_s)
    x_end = window_x(run, run_s - 30.0, run_s)
    m = {"abort_after_s": (ab["t"] - at_s) if ab else math.nan,
         "max_abs_volts_during_abort": float(np.max(np.abs(v_abort))) if v_abort.size
         else math.nan,
         "drift_during_abort_m": float(np.max(np.abs(x_abort - run.s.run.setpoint_m)))
         if x_abort.size else math.nan,
         "final_error_m": float(np.mean(np.abs(x_end - run.s.run.setpoint_m)))
         if x_end.size else math.nan,
         "drive_home_after_override_s": (home["t"] - override_s) if home else math.nan}
    checks = [
        completed(summary, run_s),
        Check(f"abort within {AUX_REPORT_S:g} s (1 Hz leak line) + 1 tick of the leak",
              m["abort_after_s"], ab is not None
              and 0 <= m["abort_after_s"] <= AUX_REPORT_S + run.stack.period + 1e-9, "s"),
        lt("commanded voltage during the abort: max |V|", m["max_abs_volts_during_abort"],
            1e-9, "V"),
        gt("fault took effect: drift while aborted", m["drift_during_abort_m"], 0.5, "m"),
        Check("override -> drive home within 1 tick", m["drive_home_after_override_s"],
              home is not None and 0 <= m["drive_home_after_override_s"] <= run.stack.period
              + 1e-9, "s"),
        lt("drive home works: mean |X| over the last 30 s", 100 * m["final_error_m"],
            20.0, "cm"),
    ]
    return DrillResult("leak", mode, checks, fp.as_list(), ev,
                       "plant leak -> aux leak line -> safety task; override by the runner", m)


def low_battery_stack(seed: int = 1, at_s: float = 150.0, volts: float = 20.5,
                      run_s: float = 250.0, mode: str = "lockstep", out_dir=None
                      ) -> DrillResult:
    """low-battery through the full stack: the plant's battery voltage drops below the
    abort threshold; the aux board's battery line -> aux task -> safety task warns, then
    aborts after its debounce (motors to 0 V) and the vehicle drifts."""

    from firmware_sim.safety import SafetyPolicy

    spec = f"low_battery:start_s={at_s:g},voltage_v={volts:g}"
    fp = plan(cli=[spec])
    with hil_run(seed, run_s, out_dir=out_dir, mode=mode, faults=[spec],
                 settle_s=min(60.0, 0.5 * at_s)) as (summary, run, _):
        ev = summary.get("safety_events", [])
    ab = first_event(ev, "low_battery", "abort", at_s)
    warn = first_event(ev, "low_battery", "warn", at_s)
    deb = SafetyPolicy().battery_debounce_s
    t_ab = ab["t"] if ab else run_s
    v_after = _volts(run, t_ab + run.stack.period, run_s)
    x_after = window_x(run, at_s, run_s)
    m = {"abort_after_s": (ab["t"] - at_s) if ab else math.nan,
         "warned": float(warn is not None),
         "max_abs_volts_after_abort": float(np.max(np.abs(v_after))) if v_after.size
         else math.nan,
         "drift_after_abort_m": float(np.max(np.abs(x_after - run.s.run.setpoint_m)))
         if x_after.size else math.nan,
         "false_alarms_before": float(sum(e["t"] < at_s for e in ev))}
    checks = [
        completed(summary, run_s),
        Check(f"abort {deb:g} s (debounce) after the drop, + up to {AUX_REPORT_S:g} s "
              f"(1 Hz battery line) + 1 tick", m["abort_after_s"], ab is not None
              and deb - 1e-9 <= m["abort_after_s"] <= deb + AUX_REPORT_S + run.stack.period + 1e-9,
              "s"),
        Check("warning logged first", m["warned"], warn is not None
              and (ab is None or warn["t"] <= ab["t"])),
        Check("no safety event before the drop", m["false_alarms_before"],
              m["false_alarms_before"] == 0),
        lt("commanded voltage after the abort: max |V|", m["max_abs_volts_after_abort"],
            1e-9, "V"),
        gt("fault took effect: drift after the abort", m["drift_after_abort_m"], 0.5, "m"),
    ]
    return DrillResult("low-battery", mode, checks, fp.as_list(), ev,
                       "plant battery -> aux battery line -> safety task", m)


def adv_garbage_stack(seed: int = 1, start_s: float = 20.0, duration_s: float = 60.0,
                      rate: float = 0.01, run_s: float | None = None, mode: str = "lockstep",
                      out_dir=None) -> DrillResult:
    """adv-garbage through the full stack: the device bridge's FaultyDevice flips a bit in
    ``rate`` of the ADV's bytes; the ADV task's checksum rejects the bad frames (the
    run's serial counters), no corrupt value reaches the bus, the channel stays fresh for
    the safety task and station is held."""

    run_s = start_s + duration_s + 10.0 if run_s is None else run_s
    spec = f"garbage:target=adv,start_s={start_s:g},duration_s={duration_s:g},rate={rate:g}"
    fp = plan(cli=[spec])
    end = start_s + duration_s
    with hil_run(seed, run_s, out_dir=out_dir, mode=mode, faults=[spec],
                 settle_s=min(60.0, 0.5 * start_s)) as (summary, run, _):
        t, seq, val = log_seq(run, "adv_vel_body")
    adv = summary.get("serial", {}).get("adv", {})
    u = np.array([v[0] for v in val], float)
    inside, before = (t >= start_s) & (t < end), (t >= 0.5 * start_s) & (t < start_s)
    x = window_x(run, start_s, end + 10.0)
    ev = summary.get("safety_events", [])
    m = {"frames_bad": float(adv.get("frames_bad") or 0),
         "frames_ok": float(adv.get("frames_ok") or 0),
         "bits_flipped": float(adv.get("faults", {}).get("bits_flipped", 0)),
         "good_samples_in_window_pct": 100.0 * new_samples(t, seq, start_s, end)
         / (6.0 * duration_s),
         "u_std_ratio_window_before": float(np.std(u[inside]) / np.std(u[before]))
         if inside.any() and before.any() else math.nan,
         "position_std_m": sim_value(summary, "position_std_m"),
         "excursion_m": float(np.max(np.abs(x))) if x.size else math.nan}
    checks = [
        completed(summary, run_s),
        gt("fault took effect: ADV frames rejected by the checksum (serial counters)",
            m["frames_bad"], 0),
        lt("accepted ADV values: std(u) in the window / before (no corrupt value)",
            m["u_std_ratio_window_before"], 2.0),
        gt("ADV samples reaching the bus inside the fault window", m[
            "good_samples_in_window_pct"], 50.0, "%"),
        Check("safety monitor: ADV never stale", float(sum(e["cause"] == "adv" for e in ev)),
              not any(e["cause"] == "adv" for e in ev)),
        lt("position std (after settle)", 100 * m["position_std_m"], 15.0, "cm"),
        lt("max |X| during and 10 s after", m["excursion_m"], 1.0, "m"),
    ]
    return DrillResult("adv-garbage", mode, checks, fp.as_list(), ev,
                       f"{m['bits_flipped']:.0f} bits flipped by the bridge's FaultyDevice", m)


def compass_stuck_stack(seed: int = 1, start_s: float = 30.0, duration_s: float = 30.0,
                        run_s: float | None = None, mode: str = "lockstep", out_dir=None
                        ) -> DrillResult:
    """compass-stuck through the full stack: the device bridge's FaultyDevice repeats the
    TCM2's first frame of the fault window (valid bytes, frozen heading); the safety task's
    stuck detector degrades the compass and clears it when the heading moves again."""

    from firmware_sim.safety import PHOENIX_CHANNELS

    run_s = start_s + duration_s + 20.0 if run_s is None else run_s
    spec = f"stuck:target=compass,start_s={start_s:g},duration_s={duration_s:g}"
    fp = plan(cli=[spec])
    end = start_s + duration_s
    ch = next(c for c in PHOENIX_CHANNELS if c.name == "compass")
    with hil_run(seed, run_s, out_dir=out_dir, mode=mode, faults=[spec],
                 settle_s=min(60.0, 0.5 * start_s)) as (summary, run, _):
        t, _, val = log_seq(run, "compass_heading_deg")
    ev = summary.get("safety_events", [])
    deg = first_event(ev, "compass", "degrade", start_s)
    rec = first_event(ev, "compass", "recovered", end)
    h = np.array(val, float)
    inside = (t >= start_s + 1.0) & (t < end)
    m = {"detect_after_s": (deg["t"] - start_s) if deg else math.nan,
         "recover_after_s": (rec["t"] - end) if rec else math.nan,
         "false_alarms_before": float(sum(e["t"] < start_s for e in ev
                                          if e["cause"] == "compass")),
         "distinct_headings_in_window": float(len(np.unique(h[inside]))),
         "distinct_headings_before": float(len(np.unique(h[(t >= start_s - duration_s + 1.0)
                                                           & (t < start_s)])))}
    checks = [
        completed(summary, run_s),
        Check(f"stuck detected within {ch.stuck_s + 0.5:g} s of freezing", m["detect_after_s"],
              deg is not None and 0 < m["detect_after_s"] <= ch.stuck_s + 0.5, "s"),
        Check("recovered within 1 s after", m["recover_after_s"],
              rec is not None and 0 <= m["recover_after_s"] <= 1.0, "s"),
        Check("no false alarm on the live compass before", m["false_alarms_before"],
              m["false_alarms_before"] == 0),
        Check(f"fault took effect: distinct headings on the bus in the window (before: "
              f"{m['distinct_headings_before']:g})", m["distinct_headings_in_window"],
              m["distinct_headings_in_window"] == 1 and m["distinct_headings_before"] > 1),
    ]
    return DrillResult("compass-stuck", mode, checks, fp.as_list(), ev,
                       "TCM2 frames frozen in the device bridge (FaultyDevice stuck)", m)


def failed_shaft_stack(seed: int = 1, duration_s: float = 600.0, mode: str = "lockstep",
                       out_dir=None, scenario: str = "harbor") -> DrillResult:
    """failed-shaft through the full stack: the plant process stops the starboard shaft
    (station keep of ``scenario``; default ``harbor``, the harbour sea fitted to this very
    run, hil.harbour)."""

    spec = f"shaft_stopped:target=shaft_stbd,start_s={FAILED_SHAFT_AT_S:g}"
    fp = plan(cli=[spec])
    with hil_run(seed, duration_s, out_dir=out_dir, mode=mode, plant_faults=[spec],
                 settle_s=60.0, scenario=scenario) as (summary, run, _):
        t, n = log_series(run, "shaft_speed_rps")
    tx, x = truth_x(run)
    after = t >= FAILED_SHAFT_AT_S + 2.0
    before = (t >= 10.0) & (t < FAILED_SHAFT_AT_S)
    m = {"position_std_m": sim_value(summary, "position_std_m"),
         "ground_velocity_std_mps": sim_value(summary, "ground_velocity_std_mps"),
         "drr": sim_value(summary, "drr"), "rpm_std_norm": sim_value(summary, "rpm_std_norm"),
         "stbd_rps_after": float(np.max(np.abs(n[after, 1]))) if after.any() else math.nan,
         "stbd_rps_before": float(np.max(np.abs(n[before, 1]))) if before.any() else math.nan,
         "exit_code": float(summary.get("exit_code", 1)),
         "excursion_m": float(np.max(np.abs(x[tx >= FAILED_SHAFT_AT_S]))) if x.size
         else math.nan}
    checks = [
        completed(summary, duration_s),
        lt("position std (after settle)", 100 * m["position_std_m"], 15.0, "cm"),
        lt("max |X| after the failure", m["excursion_m"], 1.0, "m"),
        lt("DRR", m["drr"], 0.8),
        lt("fault took effect: max |n_stbd| (motor status) from 52 s / before", m[
            "stbd_rps_after"] / m["stbd_rps_before"], 0.01),
    ]
    return DrillResult("failed-shaft", mode, checks, fp.as_list(), summary.get(
        "safety_events", []), f"{scenario}; exit_reason: {summary.get('exit_reason')}", m)


def adv_noise_stack(seed: int = 1, duration_s: float = 300.0, mode: str = "lockstep",
                    out_dir=None) -> DrillResult:
    """adv-noise through the full stack: the ADV emulator at 10x its vendor noise (the
    permanent ``adv_noise`` fault is the emulator's ``excess_noise`` setting), the DccTask's
    EKF at R_ADV = 10 and 100, and a vendor-noise R_ADV = 10 run for the effect."""

    fp = plan(cli=["adv_noise:factor=10"])
    factor = fp.faults[0]["factor"]
    out: dict[str, tuple[dict[str, Any], float]] = {}
    for key, noise, r_adv in (("r10", factor, 10.0), ("r100", factor, 100.0),
                              ("r10_vendor", 1.0, 10.0)):
        ov = {"sensors.excess_noise": noise, "controller.ekf.r_adv": r_adv}
        with hil_run(seed, duration_s, out_dir=out_dir, mode=mode, settle_s=60.0,
                     overrides=ov) as (summary, run, _):
            t, n = log_series(run, "n_cmd")
        out[key] = (summary, dn_std_series(t, n, 60.0))
    (s10, dn10), (s100, dn100), (_, dnv) = out["r10"], out["r100"], out["r10_vendor"]
    p10, p100 = sim_value(s10, "position_std_m"), sim_value(s100, "position_std_m")
    m = {"rpm_std_norm_r10": sim_value(s10, "rpm_std_norm"),
         "rpm_std_norm_r100": sim_value(s100, "rpm_std_norm"),
         "position_std_m_r10": p10, "position_std_m_r100": p100,
         "dn_std_rps_r10": dn10, "dn_std_rps_r100": dn100, "dn_std_rps_r10_vendor_noise": dnv,
         "exit_codes": float(sum(x[0].get("exit_code", 1) for x in out.values()))}
    checks = [
        Check("three runs completed", m["exit_codes"], m["exit_codes"] == 0),
        lt("sigma_n/n_max R_ADV=100 / R_ADV=10", m["rpm_std_norm_r100"] /
            m["rpm_std_norm_r10"], 1.0),
        lt("tick-to-tick std(dn) R_ADV=100 / R_ADV=10", dn100 / dn10, 1.0),
        lt("|pos std R10 - R100| / pos std R100", 100 * abs(p10 - p100) / p100, 30.0, "%"),
        gt("fault took effect: std(dn) at R_ADV=10, 10x noise / vendor noise", dn10 / dnv,
            1.2),
    ]
    return DrillResult("adv-noise", mode, checks, fp.as_list(), [],
                       f"{duration_s:g} s runs; the ADV emulator's excess_noise carries the "
                       f"fault", m)


def current_step_stack(seed: int = 1, at_s: float = 200.0, delta: float = -0.1,
                       run_s: float = 500.0, mode: str = "lockstep", out_dir=None
                       ) -> DrillResult:
    """current-step through the full stack: the plant process steps the current."""

    spec = f"current_step:start_s={at_s:g},delta_mps={delta:g}"
    fp = plan(cli=[spec])
    with hil_run(seed, run_s, out_dir=out_dir, mode=mode, plant_faults=[spec],
                 settle_s=60.0) as (summary, run, _):
        t, n = log_series(run, "n_cmd")
    tx, x = truth_x(run)
    late, early = t >= at_s + 100.0, (t >= 60.0) & (t < at_s)
    trim = float(np.mean(n[late]) - np.mean(n[early]))
    m = {"excursion_m": float(np.max(np.abs(x[tx >= at_s]))) if x.size else math.nan,
         "mean_offset_m_late": float(np.mean(x[tx >= at_s + 100.0])) if x.size else math.nan,
         "trim_change_rps": trim, "exit_code": float(summary.get("exit_code", 1))}
    checks = [
        completed(summary, None),
        lt("max |X| after the step", m["excursion_m"], 1.0, "m"),
        gt("fault took effect: mean n change (more thrust ahead)", trim, 0.2, "rev/s"),
    ]
    return DrillResult("current-step", mode, checks, fp.as_list(), [],
                       f"no integral action in the DCC: steady offset "
                       f"{100 * m['mean_offset_m_late']:+.1f} cm after the step", m)



def _both(description: str, stack: Callable[..., DrillResult],
          fallback: Callable[..., DrillResult], extra: bool = True) -> Drill:
    return Drill(description, either(stack, fallback), ("lockstep", "realtime", "inprocess"),
                 extra)


ORDER = 10
"""Position of these drills in the registry (hil.drills)."""
DRILLS = {
    "failed-shaft": _both("starboard shaft stops at 50 s of a 600 s station keep (harbor)",
                          failed_shaft_stack, inprocess.failed_shaft),
    "adv-noise": _both("ADV noise 10x spec, R_ADV = 10 vs 100", adv_noise_stack,
                       inprocess.adv_noise),
    "dvl-dropout": _both("DVL silent for 30 s", dvl_dropout_stack, inprocess.dvl_dropout),
    "current-step": _both("0.1 m/s current step", current_step_stack,
                          inprocess.current_step),
    "leak": _both("leak alarm: abort, then the drive-home override", leak_stack,
                  inprocess.leak),
    "low-battery": _both("battery below the abort threshold", low_battery_stack,
                         inprocess.low_battery),
    "adv-garbage": _both("1 % of the ADV's bytes corrupted", adv_garbage_stack,
                         inprocess.adv_garbage, extra=False),
    "compass-stuck": _both("TCM2 heading frozen while it keeps sending", compass_stuck_stack,
                           inprocess.compass_stuck, extra=False),
}
