"""What a run collects and reports: the per-tick :class:`Series` (truth by plant step,
commands by tick), the run as a :class:`hil.study.StudyResult` (:func:`study_result`, so the
``sim`` metrics apply), the commands' digest and the JSON :func:`summary`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from hil.scenario import Scenario

if TYPE_CHECKING:
    from hil.runner import HilRun

SIM_KEYS = ("position_std_m", "position_mean_m", "position_rms_error_m",
            "ground_velocity_std_mps", "fluid_velocity_std_mps", "drr", "rpm_std_norm",
            "rpm_max_abs", "pct_time_saturated")
"""The ``sim`` metrics a run's summary carries (None when it stopped too early)."""


@dataclass
class Series:
    """Per-tick records: truth (t, X, u_r, F, u_f, u_g), (t, heading deg), the true
    position (north, east m) and the drives' applied volts (t, port, stbd) by plant step;
    commands, estimates and (with a mission) the dead-reckoned position ``nav`` (x, y m,
    the mission's reference frame) by tick."""

    truth: dict[int, tuple[float, ...]] = field(default_factory=dict)
    heading: dict[int, tuple[float, float]] = field(default_factory=dict)
    cmd: dict[int, float] = field(default_factory=dict)
    volts: dict[int, tuple[float, float]] = field(default_factory=dict)
    est: dict[int, tuple[float, ...]] = field(default_factory=dict)
    position: dict[int, tuple[float, float]] = field(default_factory=dict)
    nav: dict[int, tuple[float, float]] = field(default_factory=dict)
    drive: dict[int, tuple[float, float, float]] = field(default_factory=dict)

    def add_truth(self, msg: dict[str, Any]) -> None:
        st = msg["state"]
        self.position[msg["step"]] = tuple(msg["position_ned"][:2])
        self.truth[msg["step"]] = (msg["t"], st[0], st[1], st[2], msg["u_f"],
                                   msg["ground_velocity_body"][0])
        self.heading[msg["step"]] = (msg["t"], msg["heading_deg"])
        v = msg.get("voltage_v") or (0.0, 0.0)
        self.drive[msg["step"]] = (msg["t"], float(v[0]), float(v[1]))


def drive_record(series: Series) -> dict[str, Any]:
    """What the plant's drives applied (the truth's ``voltage_v``: after the motor
    controllers' command watchdog, V [port, stbd]): ``last_nonzero_s`` - sim time (s, end of
    the plant step) of the last step with a non-zero voltage on either shaft (None if
    none), ``final_v`` - the last step's voltages, ``steps``."""
    steps = sorted(series.drive)
    nz = [series.drive[j][0] for j in steps if series.drive[j][1] or series.drive[j][2]]
    return {"last_nonzero_s": nz[-1] if nz else None,
            "final_v": list(series.drive[steps[-1]][1:]) if steps else None,
            "steps": len(steps)}


def study_result(s: Scenario, series: Series, mode: str):
    """A :class:`hil.study.StudyResult` (one run of scenario ``s`` in ``mode``) on the ticks
    with truth and command; None before any."""
    from hil.study import StudyResult

    ser = series
    period = 1.0 / s.run.control_rate_hz
    steps = sorted(ser.truth)
    if not steps or not ser.cmd:
        return None
    tr = np.array([ser.truth[j] for j in steps])
    t = tr[:, 0]
    if mode == "lockstep":
        n = np.array([ser.cmd.get(j, np.nan) for j in steps])
        est_x = np.array([ser.est.get(j, (np.nan, np.nan))[0] for j in steps])
        est_uf = np.array([ser.est.get(j, (np.nan, np.nan))[1] for j in steps])
    else:  # executive ticks on their own clock: hold the newest command at each step
        ticks = np.array(sorted(ser.cmd))
        tk = (ticks - ticks[0]) * period + t[0]
        idx = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(ticks) - 1)
        n = np.array([ser.cmd[ticks[i]] for i in idx])
        est_x = np.array([ser.est[ticks[i]][0] for i in idx])
        est_uf = np.array([ser.est[ticks[i]][1] for i in idx])
        t = t - t[0]

    def row(a):
        return np.asarray(a, float)[None, :]

    return StudyResult(s, np.array([s.run.seed]), {}, t, row(tr[:, 1]),
                       row(tr[:, 2]), row(tr[:, 3]), row(tr[:, 4]), row(tr[:, 5]),
                       row(n), {"x": row(est_x), "u_f": row(est_uf)},
                       np.zeros(1, bool), {})


def commands_digest(series: Series) -> str:
    """sha256 of the per-tick commanded rpm and voltages (determinism checks)."""
    import hashlib

    h = hashlib.sha256()
    for k in sorted(series.cmd):
        h.update(np.array([k, series.cmd[k], *series.volts[k]]).tobytes())
    return h.hexdigest()[:16]


def _serial(run: HilRun) -> dict[str, Any]:
    """Per serial line: the tasks' frame and byte counters, the bridge's bytes written."""
    st = run.stack
    out: dict[str, Any] = {}
    if st.exe is None or not st.exe_summary:
        return out
    last = st.last_fields
    for n in st.lines():
        d = {k: last.get(f"{n}_{k}") for k in ("frames_ok", "frames_bad", "bytes")}
        d["bytes_written"] = None if n in run.cfg.serial else \
            st.bridge_stats.get(n, {}).get("bytes_out")  # --serial: not the bridge's
        if "faults" in st.bridge_stats.get(n, {}):
            d["faults"] = st.bridge_stats[n]["faults"]
        out[n] = d
    return out


def _faults(plant_summary: dict[str, Any], fault_plan: Any) -> list[dict[str, Any]]:
    """The plant's injected faults (its summary) then the run's others (device, task,
    can: the kinds the plant does not apply), in the plan's order."""
    from plant.faults import KINDS as PLANT_KINDS

    out = list(plant_summary.get("faults", []))
    return out + [f.as_dict() for f in fault_plan if f.kind not in PLANT_KINDS]


def summary(run: HilRun) -> dict[str, Any]:
    """The JSON summary of ``run`` (a :class:`hil.runner.HilRun` that has run).

    ``sim`` keys (position_std_m, ground_velocity_std_mps, fluid_velocity_std_mps, drr,
    rpm_std_norm, rpm_max_abs, ...; hil.study.metrics via StudyResult.stats on the plant's
    truth and the commanded rpm, after ``settle_s``; None with ``stats_note`` if the run
    stopped too early); ``mode``; ``wall_s`` (ticking phase; ``startup_s`` apart),
    ``sim_s``, ``speedup`` = sim_s / wall_s; ``ticks``; ``deadline_misses`` (the
    executive clock's and the tasks' missed deadlines; ``deadline_miss_note``: the clock's
    note on the last missed tick - what was not done, how late the clock woke, how long each
    stage took - or None); ``lateness_*_ms`` of the
    executive clock (realtime: wake - deadline; lockstep: wake - step request);
    ``plant_timing`` (realtime: the plant process's own pacing over its whole life,
    start-up included); ``host_steal_ms``: CPU time the hypervisor took from this VM
    while the executive ran (firmware_sim.rt.host_steal_ns; None off Linux) - a miss
    that coincides with steal is the host's; ``serial`` per line: frames_ok, frames_bad,
    bytes (read by the tasks during the ticks) and bytes_written (by the bridge, set-up
    dialogue included), plus ``faults`` (the bridge's FaultyDevice counters:
    frames_dropped, bits_flipped, frames_delayed) on a line with device faults; ``can``:
    command frames sent, status frames received/lost, ``faults`` (the motor task's CAN
    fault layer: frames_dropped, bits_flipped, frames_delayed; None without CAN faults)
    and the plant's CAN counters (``watchdog_trips``), ``drive`` (:func:`drive_record`: the
    voltages the plant applied); ``plant_link``: the device bridge's truth-feed
    counters (truth messages used; dropped/delayed by plant-link faults); ``operator``:
    when the drive-home override was asked for and sent, ticks it waited for lost comms;
    ``commands_digest`` (sha256 of every tick's rpm and volts); ``faults``: the plant's
    injected faults (as its summary lists them), then the run's other faults (device
    kinds given to the bridge, ``task.<name>`` faults applied by the executive's tasks,
    ``can``), in the plan's order; ``safety_events``: the safety monitor's events
    (firmware_sim.tasks.safety; JSON lines in DIR/safety_events.jsonl);
    ``exit_reason``/``exit_code``; ``phases_ms_per_tick`` (lockstep); ``plant_steps``:
    lockstep steps the plant served in its queryable callback and those it handed to
    its main loop (their command frames had not arrived yet; a race with the CAN
    frames, so it varies from run to run like the timings); ``task_timing`` per
    executive role; ``safe_state``: the actuators' safe values the executive set at its
    stop ({field: {value, by}}, e.g. prop_voltage).
    """
    s, cfg, st, loop = run.s, run.cfg, run.stack, run.loop
    res = study_result(s, run.series, cfg.mode)
    sim: dict[str, Any] = dict.fromkeys(SIM_KEYS)
    stats_note = "no ticks with truth" if res is None else None
    if res is not None:
        try:
            with np.errstate(invalid="ignore"):
                sim = {k: float(v[0]) for k, v in res.stats().items()}
        except ValueError as exc:  # a run stopped before the settling time
            stats_note = str(exc)
    timing = st.exe_summary.get("timing", {}) if st.exe_summary else {}
    clock = timing.get("clock", {})
    wall = max(run.t_end - st.t_ticking, 1e-9) if st.t_ticking else 0.0
    sim_s = loop.ticks * st.period
    plant_can = st.plant_summary.get("can", {})
    motor = st.last_fields
    out: dict[str, Any] = {
        **sim,
        "stats_note": stats_note,
        "scenario": s.name, "controller": s.controller.name, "seed": s.run.seed,
        "duration_s": float(s.run.duration_s), "settle_s": float(s.run.settle_s),
        "mode": cfg.mode, "plant_endpoint": st.endpoint,
        "serial_urls": dict(cfg.serial),
        "wall_s": wall, "startup_s": (st.t_ticking - st.t_start) if st.t_ticking
        else None, "sim_s": sim_s, "speedup": sim_s / wall if wall else 0.0,
        "ticks": loop.ticks,
        "deadline_misses": int(clock.get("missed", 0) or 0) + sum(
            int(t.get("missed", 0) or 0) for r, t in timing.items() if r != "clock"),
        "deadline_misses_host": int(clock.get("missed_host", 0) or 0),
        "steal_in_missed_ms": clock.get("steal_in_missed_ms"),
        "deadline_miss_note": clock.get("msg") if str(clock.get("msg", "")).startswith(
            "overrun") else None,
        "gc_max_ms": max((float(t.get("gc_max_ms") or 0.0) for t in timing.values()),
                         default=0.0),
        "lateness_p50_ms": clock.get("late_p50_ms"),
        "lateness_p99_ms": clock.get("late_p99_ms"),
        "lateness_max_ms": clock.get("late_max_ms"),
        "plant_timing": {k: st.plant_summary.get(k) for k in (
            "deadline_misses", "lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms")}
        if cfg.mode == "realtime" else {},
        "realtime_notes": st.rt_notes,
        "cpu_latency_held": run.cpu_latency_held,
        "host_steal_ms": st.exe_summary.get("host_steal_ms"),
        "serial": _serial(run),
        "can": {"frames_sent": motor.get("can_sent"),
                "status_received": motor.get("can_status_rx"),
                "status_lost": motor.get("can_status_lost"),
                "faults": st.motor_stats.get("faults"),
                "plant": plant_can,
                "drive": drive_record(run.series)},
        "plant_link": st.bridge_stats.get("plant_link"),
        "operator": {"override_at_s": cfg.override_at_s,
                     "override_sent_s": loop.override_sent_s,
                     "blocked_ticks": loop.operator_blocked_ticks},
        "commands_digest": commands_digest(run.series),
        "faults": _faults(st.plant_summary, run.fault_plan),
        "safety_events": st.safety_events(),
        "exit_reason": run.exit_reason,
        "exit_code": 1 if run.fault else 0,
        "stderr_tail": {c.name: c.stderr_tail() for c in (st.plant, st.bridge)
                        if c is not None} if run.fault else {},
        "runner_gc": {"collections": run.gc_watch.count,
                      "max_ms": run.gc_watch.max_s * 1e3},
        "phases_ms_per_tick": {k: v / 1e6 / max(loop.ticks, 1)
                               for k, v in loop.phase_ns.items()}
        if cfg.mode == "lockstep" else {},
        "plant_steps": {k: st.plant_summary.get(k)
                        for k in ("steps_served", "steps_waited_for_frames")},
        "task_timing": {r: {k: t.get(k) for k in ("runs", "missed", "late_p99_ms",
                                                  "exec_p50_ms", "exec_p99_ms",
                                                  "gc_collections", "gc_max_ms")}
                        for r, t in timing.items()},
        "leftover_names": st.exe_summary.get("leftover_names", []),
        "safe_state": st.exe_summary.get("safe_state", {}),
        "log": str(st.log_path) if st.log_path else None,
    }
    if cfg.mission is not None:
        from hil.mission_report import run_summary

        out["mission"] = run_summary(run)
    return out
