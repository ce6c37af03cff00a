"""A fault cell's expectation judged on one run: its summary (and MCAP log) -> checks.

Three shapes (:mod:`hil.campaign.spec`): ``cause`` - the safety monitor reports ``cause``
with ``action`` within ``within_s`` s of the onset; ``hold_m`` - the run completes and
sigma_x (truth position std after settling, m) stays below the bound; ``abort`` - within
``within_s`` s of the onset the monitor aborts for that cause (then every commanded
propeller voltage from the tick after its abort reaches the bus - ``safety_thrust_ok``
False in the log; the event's own time for a monitor on time, ticks later for a slowed
one, whose decision exists only once it has computed - is 0 V, read from the log), or
with ``stop`` the run stops itself naming the cause and the executive commands 0 V at its stop. With
``drive_within_s`` the 0 V is judged on the plant's side instead (the summary's
``can.drive``: the voltages the drives applied, after the motor controllers' command
watchdog): the drives are at 0 V within that many s of the abort - the contract for a
fault of the motor task itself, whose logged ``prop_voltage`` is the faulted output
(frozen or silent) and says nothing about the wire. Times are sim time (s since the run
start). A run that stopped before the onset has no latency (NaN) and fails.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hil.drills.core import Check, completed, first_event, lt

DETECT_ACTIONS = ("degrade", "abort", "warn")
"""Safety actions that count as a detection (detection latency = first one after onset)."""


def first_detection(events: list[dict[str, Any]], onset: float,
                    cause: str | None = None) -> dict[str, Any] | None:
    """The first degrade/abort/warn event at t >= ``onset`` s (of ``cause`` if given)."""
    return next((e for e in events if e["t"] >= onset and e["action"] in DETECT_ACTIONS
                 and (cause is None or e["cause"] == cause)), None)


def _log_ticks(log_path: Path) -> list[dict[str, Any]]:
    """The logged ticks' fields (empty without a log)."""
    from firmware_sim.logger import read_log

    return list(read_log(str(log_path)).ticks) if log_path.is_file() else []


def abort_lands(ticks: list[dict[str, Any]], t_event: float) -> float:
    """Stamp (s) of the first logged ``safety_thrust_ok`` False at or after the abort event
    at ``t_event`` s: when the abort reaches the bus (NaN if never). The monitor stamps
    its event with its release's time; a slowed monitor's output lands ticks later."""
    return next((float(r["safety_thrust_ok"]["stamp"]) for r in ticks
                 if "safety_thrust_ok" in r and not r["safety_thrust_ok"]["value"]
                 and r["safety_thrust_ok"]["stamp"] >= t_event - 1e-9), math.nan)


def volts_after(ticks: list[dict[str, Any]], t0: float) -> float:
    """max |commanded propeller voltage| (V, both shafts) of the logged ticks at t >= t0 s
    (NaN without such ticks)."""
    import numpy as np

    v = [r["prop_voltage"]["value"] for r in ticks
         if "prop_voltage" in r and r["prop_voltage"]["stamp"] >= t0 - 1e-9]
    return float(np.max(np.abs(np.asarray(v, float)))) if v else math.nan


def drives_cut(summary: dict[str, Any], t_abort: float, within_s: float) -> Check:
    """The plant's drives at 0 V within ``within_s`` s of the abort at ``t_abort`` s (NaN:
    none) and to the end: measured = the end of the last plant step with a non-zero
    applied voltage minus ``t_abort`` (s; <= 0 if none after it), NaN without the plant's
    record. The detail names the drives' watchdog trips."""
    can = summary.get("can") or {}
    drive = can.get("drive") or {}
    trips = (can.get("plant") or {}).get("watchdog_trips")
    what = f"drives at 0 V within {within_s:g} s of the abort (plant side)"
    if not drive.get("steps") or not math.isfinite(t_abort):
        return Check(what, math.nan, False, "s", "no abort or no plant drive record")
    last = drive.get("last_nonzero_s")
    m = -math.inf if last is None else float(last) - t_abort
    m = max(m, 0.0)
    return Check(what, m, m <= within_s + 1e-9, "s",
                 f"watchdog trips {trips}, final {drive.get('final_v')} V")


def judge(expect: dict[str, Any], summary: dict[str, Any], onset: float,
          log_path: Path, period_s: float = 0.125) -> tuple[list[Check], float]:
    """(checks, detection latency s or NaN) of ``expect`` on one fault run."""
    events = summary.get("safety_events") or []
    if "hold_m" in expect:
        sx = summary.get("position_std_m")
        sx = math.nan if sx is None else float(sx)
        det = first_detection(events, onset)
        lat = det["t"] - onset if det else math.nan
        return [completed(summary, summary.get("duration_s")),
                lt("station holds: sigma_x", sx, expect["hold_m"], "m")], lat
    within = expect["within_s"]
    if "cause" in expect:
        ev = first_event(events, expect["cause"], expect["action"], onset)
        lat = ev["t"] - onset if ev else math.nan
        return [Check(f"monitor reports {expect['cause']} {expect['action']} within "
                      f"{within:g} s of the onset", lat, bool(ev and lat <= within), "s")], lat
    cause = expect["abort"]
    if cause == "stop":
        stop_t = float(summary.get("ticks") or 0) * period_s
        if stop_t < onset - period_s:  # died before the fault: nothing was measured
            return [Check(f"run stops itself naming the cause within {within:g} s",
                          math.nan, False, "s",
                          f"the run stopped at {stop_t:g} s, before the onset "
                          f"{onset:g} s: {summary.get('exit_reason')}")], math.nan
        lat = stop_t - onset
        safe = (summary.get("safe_state") or {}).get("prop_voltage", {}).get("value")
        ok = summary.get("exit_code") == 1 and bool(summary.get("exit_reason"))
        return [Check(f"run stops itself naming the cause within {within:g} s", lat,
                      ok and -period_s <= lat <= within, "s"),
                Check("0 V commanded at the stop", math.nan if safe is None else float(safe),
                      safe == 0.0, "V")], lat
    ev = first_event(events, cause, "abort", onset)
    lat = ev["t"] - onset if ev else math.nan
    aborts = Check(f"monitor aborts ({cause}) within {within:g} s", lat,
                   bool(ev and lat <= within), "s")
    if "drive_within_s" in expect:
        return [aborts, drives_cut(summary, ev["t"] if ev else math.nan,
                                   expect["drive_within_s"])], lat
    ticks = _log_ticks(log_path) if ev else []
    land = abort_lands(ticks, ev["t"]) if ev else math.nan
    v = volts_after(ticks, land + period_s) if math.isfinite(land) else math.nan
    return [aborts, Check("0 V from the tick after the abort reaches the bus (max |V|)", v,
                          v == 0.0, "V", f"abort event {ev['t']:g} s, on the bus {land:g} s"
                          if ev else "")], lat


def judge_refused(target: str, code: int | None, stderr: str) -> list[Check]:
    """A run expected to be refused: exit 2 before any process started, naming ``target``."""
    return [Check(f"refused with exit 2 naming {target}", float(code if code is not None
                                                                  else -1),
                  code == 2 and target in stderr)]


def describe(expect: dict[str, Any] | None) -> str:
    """One line for the table: what the cell expects ('gap' without an expectation)."""
    if expect is None:
        return "gap"
    if expect.get("refused"):
        return "refused before start (exit 2)"
    if "hold_m" in expect:
        return f"holds: sigma_x < {expect['hold_m']:g} m"
    if "cause" in expect:
        return f"{expect['cause']} {expect['action']} <= {expect['within_s']:g} s"
    drive = (f", drives 0 V <= {expect['drive_within_s']:g} s"
             if "drive_within_s" in expect else "")
    return f"abort ({expect['abort']}) to 0 V <= {expect['within_s']:g} s{drive}"
