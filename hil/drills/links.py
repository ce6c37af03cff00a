"""Link drills on the full stack: the CAN motor link and the plant link fail in the running
HIL stack (lockstep: deterministic per seed).

* can-loss - ``off:target=can`` for a window: the motor task's FaultyBus drops every
  command and status frame (firmware_sim.tasks.motor). The safety monitor declares "motor
  link lost" once ``can_status_rx`` stops growing for ``motor_timeout_s`` -> abort, 0 V
  commanded - which cannot reach the plant. The plant's motor controllers cut their drive
  when commands stop for their watchdog (plant.motor_node.COMMAND_WATCHDOG_S), so the
  shafts spin down inside the loss; when the link returns the latched abort's 0 V arrives.
* plant-link-off - ``off:target=plant_link`` for a window: the device bridge's truth feed
  is cut (hil.device_bridge.TruthLink): every serial line goes silent, the safety monitor
  declares "plant link lost" after ``plant_link_s`` -> abort, 0 V; the run goes on to its
  end.
* plant-link-delayed - ``delayed:target=plant_link``: the instruments measure the world of
  t - latency_s; position std and DRR vs the same seed's clean run (both measured).

Each drill has a check that fails if the fault had no effect (frames the plant never got,
bytes that never reached a line, truths that were held back).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from firmware_sim.safety import SafetyPolicy
from firmware_sim.tasks.serial_sensor import LINK_NAMES
from hil.faults import plan
from plant.motor_node import COMMAND_WATCHDOG_S

from .core import Check, Drill, DrillResult, completed, first_event, gt, hil_run, log_series, lt

T = 0.125
"""s: the control period of station-keep (8 Hz)."""
LINES = LINK_NAMES
"""Serial lines whose ``*_bytes`` counters the plant-link drill reads from the log."""


def record_truth(store: dict[int, tuple[float, ...]]):
    """An ``inject`` for :func:`hil.drills.core.hil_run` (call it at tick 0): every plant
    truth the runner receives is also kept as step -> (t s, n_port, n_stbd rev/s, applied
    voltage port, stbd V) in ``store``."""

    def inject(run: Any) -> None:
        add = run.series.add_truth

        def add_and_keep(msg: dict[str, Any]) -> None:
            st, v = msg["state"], msg["voltage_v"]
            store[msg["step"]] = (float(msg["t"]), float(st[3]), float(st[4]),
                                  float(v[0]), float(v[1]))
            add(msg)

        run.series.add_truth = add_and_keep

    return inject


def _truth_array(store: dict[int, tuple[float, ...]]) -> np.ndarray:
    return np.array([store[k] for k in sorted(store)], float).reshape(-1, 5)


def _zero_volts_after(run: Any, t0: float) -> tuple[float, bool]:
    """(max |commanded V| at ticks >= t0, any tick there) from the log's prop_voltage."""
    t, v = log_series(run, "prop_voltage")
    m = t >= t0 - 1e-9
    return (float(np.max(np.abs(v[m]))) if m.any() else math.nan), bool(m.any())


def _abort_checks(summary: dict[str, Any], run: Any, cause: str, start_s: float,
                  limit_s: float, what: str) -> tuple[list[Check], dict[str, float]]:
    """The abort of ``cause`` came at or after ``start_s`` and within ``limit_s`` of it (and
    none before), and 0 V was commanded on every tick from then on."""
    events = summary.get("safety_events", [])
    early = [e for e in events if e["cause"] == cause and e["action"] == "abort"
             and e["t"] < start_s]
    ev = first_event(events, cause, "abort", start_s)
    delay = ev["t"] - start_s if ev else math.nan
    vmax, any_tick = _zero_volts_after(run, ev["t"]) if ev else (math.nan, False)
    m = {"abort_after_s": delay, "max_volts_after_abort": vmax}
    return [
        Check(f"no {cause} abort before the fault", float(len(early)), not early),
        Check(f"{what}: abort ({cause}) within {limit_s:g} s of the fault", delay,
              0.0 <= delay <= limit_s + 1e-9, "s"),
        Check("0 V commanded on every tick after the abort (max |V|)", vmax,
              any_tick and vmax == 0.0, "V"),
    ], m


def can_loss(seed: int = 1, start_s: float = 20.0, duration_s: float = 10.0,
             run_s: float = 40.0, mode: str = "lockstep", out_dir=None) -> DrillResult:
    """The CAN motor link off for ``duration_s`` from ``start_s`` (both directions): motor
    link lost -> abort within motor_timeout_s, 0 V; the plant gets no command in the
    window; after it the 0 V arrives and the shafts spin down."""
    spec = f"off:target=can,start_s={start_s:g},duration_s={duration_s:g}"
    fp = plan(cli=[spec])
    end = start_s + duration_s
    window_ticks = int(round(duration_s / T))
    truth: dict[int, tuple[float, ...]] = {}
    with hil_run(seed, run_s, 0, record_truth(truth), out_dir, mode, faults=[spec],
                 settle_s=min(10.0, 0.5 * start_s)) as (summary, run, _):
        checks, m = _abort_checks(summary, run, "motor_link", start_s,
                                  SafetyPolicy().motor_timeout_s, "motor link lost")
    tr = _truth_array(truth)
    t = tr[:, 0]
    # truth step k (t = k T) integrated the command that reached the plant before step k:
    # in the window (steps with start_s < t <= end) no new command can have arrived
    win = (t > start_s + 1e-9) & (t <= end + 1e-9)
    held = win & (t <= start_s + COMMAND_WATCHDOG_S - 1e-9)  # the last command still on
    dv = float(np.max(np.abs(tr[held, 3:5] - tr[held][0, 3:5]))) if held.any() else math.nan
    off = win & (t > start_s + COMMAND_WATCHDOG_S + T + 1e-9)
    v_off = float(np.max(np.abs(tr[off, 3:5]))) if off.any() else math.nan
    first_rps = float(np.mean(np.abs(tr[win, 1:3][:4]))) if win.any() else math.nan
    cut = win & (t >= start_s + COMMAND_WATCHDOG_S + 1.0)  # watchdog + 5 motor lags
    cut_rps = float(np.max(np.abs(tr[cut, 1:3]))) if cut.any() else math.nan
    tail = t >= run_s - 2.0
    tail_rps = float(np.max(np.abs(tr[tail, 1:3]))) if tail.any() else math.nan
    can = summary.get("can") or {}
    plant_can = can.get("plant") or {}
    plant_cmds = plant_can.get("commands", {})
    gaps = [int(plant_cmds.get(s, {}).get("lost", -1)) for s in ("port", "stbd")]
    trips = int(plant_can.get("watchdog_trips", -1))
    motor_faults = can.get("faults") or {}
    m.update({"plant_command_gaps_port": gaps[0], "plant_command_gaps_stbd": gaps[1],
              "applied_volts_change_before_watchdog": dv,
              "applied_volts_after_watchdog": v_off, "shaft_rps_loss_start": first_rps,
              "shaft_rps_after_watchdog": cut_rps, "plant_watchdog_trips": float(trips),
              "shaft_rps_last_2s": tail_rps, "status_lost": float(can.get("status_lost")
                                                                   or 0)})
    checks += [
        Check(f"fault took effect: the plant missed exactly the {window_ticks} command pairs "
              f"of the window (counter gaps per shaft, min)", float(min(gaps)),
              gaps == [window_ticks, window_ticks]),
        Check("no new command reached the plant: applied voltage unchanged until the "
              "watchdog (max |dV|)", dv, dv == 0.0, "V"),
        Check("the plant's motor watchdog cut both drives once (trips), 0 V applied after",
              float(trips), trips == 2 and v_off == 0.0),
        lt(f"shafts spun down inside the loss ({COMMAND_WATCHDOG_S:g} s watchdog + 1 s): "
           f"max |n| (from {first_rps:.2f} rev/s)", cut_rps, 0.05, "rev/s"),
        lt("after the link returns the abort's 0 V holds them: max |n| in the last 2 s",
           tail_rps, 0.01, "rev/s"),
    ]
    dropped = int(motor_faults.get("frames_dropped", -1))  # the motor task's FaultyBus
    m["frames_dropped"] = float(dropped)
    checks.append(Check("FaultyBus frames_dropped = commands + status of the window",
                        float(dropped), dropped == 4 * window_ticks))
    checks.append(completed(summary, run_s))
    return DrillResult("can-loss", mode, checks, fp.as_list(), summary.get("safety_events", []),
                       f"the motor controllers' {COMMAND_WATCHDOG_S:g} s command watchdog stops "
                       f"the shafts inside the loss", m)


def _line_bytes(ticks: list[dict[str, Any]], t0: float, t1: float) -> float:
    """Bytes read on every serial line at the ticks t0 <= t < t1 (s), from the cumulative
    ``*_bytes`` counters of the log's tick rows (firmware_sim.logger.read_log)."""
    total = 0.0
    for n in LINES:
        rows = [(r[f"{n}_bytes"]["stamp"], r[f"{n}_bytes"]["value"]) for r in ticks
                if f"{n}_bytes" in r]
        t, b = np.array(rows, float).reshape(-1, 2).T
        before, upto = b[t < t0 - 1e-9], b[t < t1 - 1e-9]
        total += (upto[-1] if upto.size else 0.0) - (before[-1] if before.size else 0.0)
    return float(total)


def plant_link_off(seed: int = 1, start_s: float = 20.0, duration_s: float = 10.0,
                   run_s: float = 40.0, mode: str = "lockstep", out_dir=None) -> DrillResult:
    """The plant link off for ``duration_s`` from ``start_s``: the instruments get no world,
    every serial line goes silent; plant link lost -> abort within plant_link_s, 0 V; the
    run goes on to its end."""
    spec = f"off:target=plant_link,start_s={start_s:g},duration_s={duration_s:g}"
    fp = plan(cli=[spec])
    end = start_s + duration_s
    with hil_run(seed, run_s, out_dir=out_dir, mode=mode, faults=[spec],
                 settle_s=min(10.0, 0.5 * start_s)) as (summary, run, _):
        checks, m = _abort_checks(summary, run, "plant_link", start_s,
                                  SafetyPolicy().plant_link_s + T, "plant link lost")
        from firmware_sim.logger import read_log

        ticks = read_log(run.stack.log_path).ticks
        silent = _line_bytes(ticks, start_s, end)
        before = _line_bytes(ticks, start_s - duration_s, start_s)
        after = _line_bytes(ticks, end, min(run_s, end + duration_s))
    link = (run.stack.bridge_stats or {}).get("plant_link") or {}
    dropped = int(link.get("frames_dropped", -1))
    m.update({"bytes_in_window": silent, "bytes_window_before": before,
              "bytes_window_after": after, "truths_dropped": float(dropped)})
    checks += [
        Check("every serial line silent in the window (bytes read, all lines)", silent,
              silent == 0.0, "byte"),
        gt("fault took effect: the lines carried bytes in the window before", before, 0.0,
           "byte"),
        gt("the lines carry bytes again after the fault", after, 0.0, "byte"),
        Check("device bridge dropped the truths of the window (plant_link frames_dropped)",
              float(dropped), dropped == int(round(duration_s / T))),
        completed(summary, run_s),
    ]
    return DrillResult("plant-link-off", mode, checks, fp.as_list(),
                       summary.get("safety_events", []), "", m)


def plant_link_delayed(seed: int = 1, latency_s: float = 0.5, run_s: float = 60.0,
                       mode: str = "lockstep", out_dir=None) -> DrillResult:
    """The instruments measure the world of t - ``latency_s`` for the whole run: position
    std and DRR vs the same seed's clean run."""
    spec = f"delayed:target=plant_link,start_s=0,latency_s={latency_s:g}"
    fp = plan(cli=[spec])
    with hil_run(seed, run_s, mode=mode) as (clean, _, _):
        pass
    with hil_run(seed, run_s, out_dir=out_dir, mode=mode, faults=[spec]) as (summary, run, _):
        pass
    link = (run.stack.bridge_stats or {}).get("plant_link") or {}
    delayed = int(link.get("frames_delayed", 0))
    m = {"position_std_clean_m": float(clean.get("position_std_m") or math.nan),
         "position_std_delayed_m": float(summary.get("position_std_m") or math.nan),
         "drr_clean": float(clean.get("drr") or math.nan),
         "drr_delayed": float(summary.get("drr") or math.nan),
         "truths_delayed": float(delayed)}
    ratio = m["position_std_delayed_m"] / m["position_std_clean_m"]
    m["position_std_ratio"] = ratio
    checks = [
        Check("device bridge delayed every truth (plant_link frames_delayed = messages)",
              float(delayed), delayed > 0 and delayed == link.get("truth_messages")),
        gt(f"fault took effect: position std with {latency_s:g} s latency / clean", ratio,
           1.0),
        completed(clean, run_s),
        completed(summary, run_s),
    ]
    return DrillResult("plant-link-delayed", mode, checks, fp.as_list(),
                       summary.get("safety_events", []),
                       f"position std {m['position_std_clean_m']:.3f} m clean -> "
                       f"{m['position_std_delayed_m']:.3f} m delayed", m)


ORDER = 40
"""Position of these drills in the registry (hil.drills)."""
DRILLS = {
    "can-loss": Drill("CAN motor link off 10 s at 20 s of a 40 s station keep", can_loss,
                      ("lockstep",)),
    "plant-link-off": Drill("plant link (truth feed) off 10 s at 20 s of a 40 s station keep",
                            plant_link_off, ("lockstep",)),
    "plant-link-delayed": Drill("plant link delayed 0.5 s for a 60 s station keep, vs clean",
                                plant_link_delayed, ("lockstep",)),
}
