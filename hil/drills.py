"""Fault drills: rehearse at the desk what went wrong at sea (phoenix-facts secs. 4, 8).

Each :class:`Drill` runs a scenario with scheduled faults (:mod:`hil.faults`) and turns
the run into :class:`Check` s - expectation, measured number, pass - one of which always
shows that the fault took effect (a fault with no effect fails its drill). ``phoenix-hil
drills`` prints them; the tests assert them.

Where the drills run (``mode`` in every result):

* ``in-process (fallback)`` - :func:`simulate_faulted`: the study's closed loop
  (:mod:`hil.study`: seaway, simulated asynchronous sensors, the DCC's EKF + SMC, the
  plant adapters of :mod:`hil.study_plant`) with the physical faults applied through
  :mod:`plant.faults`, the sensor-channel faults on the simulated measurements and the
  safety monitor (:class:`firmware_sim.safety.SafetyMonitor`) in the loop: it drops
  degraded channels from the EKF and zeroes the thrust on an abort. It has no bytes, no
  compass and no processes, so it serves the plant + controller drills only.
  heading-shortest-turn is in-process too, but on its own loop (:func:`_heading_run`:
  plant.yaw, TCM2 emulator bytes through FaultyDevice and the heading autopilot of
  firmware_sim.control.heading), because the surge study loop has no yaw.
* ``lockstep`` (full stack, :mod:`hil.runner`; the default of every drill but
  heading-shortest-turn): the process drills (plant-link-loss, task-crash, task-hang)
  drive a :class:`hil.runner.HilRun` and inject the fault through :meth:`HilRun._status`,
  called once per tick; failed-shaft and current-step hand their physical fault to the
  plant process; leak and low-battery too (the plant's truth -> the aux board's leak /
  battery lines -> aux task -> safety task; leak's drive-home override written by the
  runner, ``RunConfig.override_at_s``); dvl-dropout, adv-garbage and compass-stuck hand
  their device fault to the device bridge (``RunConfig.faults``: FaultyDevice around the
  emulator, polled at t = k * period). They measure the safety task's events, the serial
  counters and the bus fields in the run's log.
* ``device`` - the fallback (``mode="inprocess"``) of adv-garbage and compass-stuck: real
  emulator bytes through :class:`drivers.fault_injection.FaultyDevice`, the real decoder
  and the safety monitor, without the closed loop.

The in-process fallbacks (``mode="inprocess"``, CLI ``--inprocess``) stay for the
drills that have one; ``extra`` faults run there only.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from hil.faults import FaultPlan, plan
from hil.scenario import Scenario
from hil.study import LoopHooks

FALLBACK = "in-process (fallback)"
CHANNEL_OF_TARGET = {"dvl": "u_g", "adv": "u_r"}
"""Simulated-sensor channel of each instrument target (hil.sensors_sim)."""
INPROCESS_SENSOR_KINDS = ("off", "intermittent", "slow", "stuck", "wrong", "adv_noise",
                          "dvl_bottom_lock_lost")
INPROCESS_PLANT_KINDS = ("shaft_stopped", "shaft_freewheel", "thrust_loss", "current_step",
                         "buoyancy_change", "leak", "low_battery")


# ================================================================ in-process loop


@dataclass
class FaultRun:
    """Series of an in-process faulted batch: t (N,) s; x, u_g, u_f (B, N) m, m/s truth;
    n (B, N) rev/s applied; shafts (B, N, 2) rev/s; fused[c] (B, N): channel c reached
    the EKF at tick k; mode (B, N) safety mode; events per run (SafetyEvent lists)."""

    scenario: Scenario
    faults: FaultPlan
    seeds: np.ndarray
    t: np.ndarray
    x: np.ndarray
    u_g: np.ndarray
    u_f: np.ndarray
    n: np.ndarray
    shafts: np.ndarray
    fused: dict[str, np.ndarray]
    mode: np.ndarray
    events: list[list[Any]] = field(default_factory=list)
    diverged: np.ndarray | None = None

    def stats(self, t0: float | None = None, t1: float = math.inf) -> dict[str, np.ndarray]:
        """:func:`hil.metrics.summary` over t0 <= t < t1 (default: after run.settle_s)."""
        from hil import metrics

        s = self.scenario
        t0 = s.run.settle_s if t0 is None else t0
        m = (self.t >= t0) & (self.t < t1)
        with np.errstate(invalid="ignore"):
            out = metrics.summary(self.t[m] - self.t[m][0], self.x[:, m], self.u_g[:, m],
                                  self.u_f[:, m], self.n[:, m], 0.0, s.run.setpoint_m,
                                  s.controller.smc.n_max_rpm)
        return {k: np.atleast_1d(v).astype(float) for k, v in out.items()}

    def excursion(self, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
        """max |X - setpoint| (m) over t0 <= t < t1, per run."""
        m = (self.t >= t0) & (self.t < t1)
        return np.max(np.abs(self.x[:, m] - self.scenario.run.setpoint_m), axis=1)


class _SensorFaults:
    """The sensor-channel faults of one batch applied to SimulatedSensors output."""

    def __init__(self, faults: FaultPlan, seeds: Sequence[int], sensors) -> None:
        self.by_channel = {c: [f for f in faults.for_target(tgt)
                               if f.kind in INPROCESS_SENSOR_KINDS]
                           for tgt, c in CHANNEL_OF_TARGET.items()}
        self.rng = {tgt: [faults.rng_for(tgt, sd) for sd in seeds] for tgt in CHANNEL_OF_TARGET}
        self.count = {c: 0 for c in self.by_channel}
        self.frozen: dict[int, np.ndarray] = {}
        rates = {"u_r": sensors.spec.adv_rate_hz, "u_g": sensors.spec.dvl_rate_hz}
        for c, fs in self.by_channel.items():  # excess noise: scale the drawn samples
            tj = np.arange(sensors.noise[c].shape[1]) / rates[c]
            for f in fs:
                if f.kind == "adv_noise":
                    on = (tj >= f.start_s) & (tj < f.end_s)
                    sensors.noise[c][:, on] *= float(f["factor"])

    def apply(self, t: float, meas: dict[str, np.ndarray]) -> tuple[dict, dict[str, np.ndarray]]:
        """(measurements after the faults, per-channel validity flags (B,))."""
        out = dict(meas)
        valid = {}
        for c, fs in self.by_channel.items():
            if c not in out:
                continue
            v = out[c].copy()
            keep = np.ones(v.shape, bool)
            ok = np.ones(v.shape, bool)
            self.count[c] += 1
            tgt = next(k for k, cc in CHANNEL_OF_TARGET.items() if cc == c)
            for f in fs:
                if not f.active(t):
                    self.frozen.pop(id(f), None)
                    continue
                if f.kind == "off":
                    keep[:] = False
                elif f.kind == "intermittent":
                    keep &= np.array([g.random() >= f["p"] for g in self.rng[tgt]])
                elif f.kind == "slow":
                    keep &= self.count[c] % int(f["factor"]) == 0
                elif f.kind == "stuck":
                    v = self.frozen.setdefault(id(f), v.copy()).copy()
                elif f.kind == "wrong":
                    v = (-1.0 if f["sign"] else 1.0) * f["scale"] * v + f["bias"]
                elif f.kind == "dvl_bottom_lock_lost":
                    ok[:] = False
            if not keep.any():
                out.pop(c)
                continue
            v[~keep] = np.nan  # per-run drop inside a batch: NaN, removed below per run
            out[c] = v
            valid[c] = ok & keep
        return out, valid


def check_inprocess(faults: FaultPlan, where: str = "faults") -> None:
    """ValueError naming every fault the in-process loop cannot represent."""
    unsupported = [f.label() for f in faults if not (
        f.kind in INPROCESS_PLANT_KINDS or (f.kind in INPROCESS_SENSOR_KINDS
                                            and f.target in CHANNEL_OF_TARGET))]
    if unsupported:
        raise ValueError(f"{where}: {', '.join(unsupported)} cannot run in the in-process "
                         f"loop (it has no bytes, links, compass, depth cell or tasks)")


def _policy(s: Scenario):
    """The safety policy of the in-process loop: the Phoenix thresholds on the channels the
    study simulates (DVL, ADV, battery); no compass, depth cell or motor status there."""
    from firmware_sim.safety import PHOENIX_CHANNELS, SafetyPolicy

    keep = ("dvl", "adv", "battery_sensor")
    return SafetyPolicy(channels=tuple(c for c in PHOENIX_CHANNELS if c.name in keep),
                        motor_counter=None)


class _FaultHooks(LoopHooks):
    """The drills' changes to :func:`hil.study.simulate`'s loop (a
    :class:`hil.study.LoopHooks`): the faulted disturbance, the sensor faults, one safety
    monitor per run withholding degraded channels from the EKF, the thrust zeroed on an
    abort and the plant stepped with the physical faults in force. Records per tick the
    channels fused and the safety mode."""

    def __init__(self, s: Scenario, faults: FaultPlan, override_at: float | None) -> None:
        self.s, self.faults, self.override_at = s, faults, override_at

    def begin(self, seeds: np.ndarray, n_ticks: int, plant: Any, ctrl: Any, sensors: Any
              ) -> None:
        from firmware_sim.safety import SafetyMonitor
        from hil.study_plant import MotorPlant

        batch = len(seeds)
        self.ctrl = ctrl
        self.sf = _SensorFaults(self.faults, seeds, sensors)
        self.monitors = [SafetyMonitor(_policy(self.s)) for _ in range(batch)]
        self.seq = {"dvl_vel_body": np.zeros(batch, int), "adv_vel_body": np.zeros(batch, int)}
        self.last: list[dict[str, Any]] = [{} for _ in range(batch)]
        self.fused = {c: np.zeros((batch, n_ticks), bool) for c in ("u_g", "u_r")}
        self.mode = np.zeros((batch, n_ticks), int)
        self.abort = np.zeros(batch, bool)
        self.base_vp = plant.vp if isinstance(plant, MotorPlant) else None

    def disturbance(self, grid: Any) -> Callable[[float], tuple]:
        from plant import faults as pf

        return pf.disturbance(grid, self.faults)

    def measurements(self, k: int, t: float, meas: dict[str, np.ndarray]
                     ) -> dict[str, np.ndarray]:
        """Sensor faults -> safety monitors (degraded channels withheld)."""
        from firmware_sim.bus import Sample
        from firmware_sim.safety import ABORT
        from plant import faults as pf

        meas, valid = self.sf.apply(t, meas)
        self.mods = mods = pf.at(t, self.faults)
        batch = len(self.monitors)
        use = np.ones((batch, 2), bool)
        abort = np.zeros(batch, bool)
        seq = self.seq
        for b, mon in enumerate(self.monitors):
            smp = self.last[b]
            for c, name in (("u_g", "dvl_vel_body"), ("u_r", "adv_vel_body")):
                if c in meas and np.isfinite(meas[c][b]):
                    seq[name][b] += 1
                    smp[name] = Sample(np.array([meas[c][b], 0.0, 0.0]), int(seq[name][b]),
                                       k, t, True)
                    if c == "u_g":
                        smp["dvl_valid"] = Sample(bool(valid[c][b]), int(seq[name][b]), k, t,
                                                  True)
            smp["battery_v"] = Sample(24.0 if mods.battery_v is None else mods.battery_v,
                                      k + 1, k, t, True)
            smp["leak"] = Sample(mods.leak, k + 1, k, t, True)
            if self.override_at is not None and t >= self.override_at:
                mon.set_override(t, True)
            out = mon.update(t, smp, k)
            use[b] = (out.use["dvl"], out.use["adv"])
            abort[b] = out.mode == ABORT
            self.mode[b, k] = out.mode
        self.abort = abort
        for i, c in enumerate(("u_g", "u_r")):
            if c in meas:
                v = meas[c].copy()
                v[~use[:, i]] = np.nan
                if np.all(np.isnan(v)):
                    meas.pop(c)
                elif np.any(np.isnan(v)):
                    raise ValueError("a channel withheld for some runs of a batch only: "
                                     "run such drills one seed at a time")
                else:
                    meas[c] = v
        for c, f in self.fused.items():
            f[:, k] = c in meas
        return meas

    def command(self, k: int, t: float, n: np.ndarray) -> np.ndarray:
        """Thrust zeroed while the monitor says abort; the EKF is told the applied command."""
        n = np.array(n, float)
        if self.abort.any():
            n[self.abort] = 0.0
            self.ctrl.out[self.abort] = 0.0  # the EKF predicts with the command actually applied
        return n

    def plant_step(self, plant: Any, state: np.ndarray, n: np.ndarray, t: float, dt: float,
                   dist: Callable[[float], tuple]) -> np.ndarray:
        """One tick with the physical faults of :func:`plant.faults.at` (a low battery
        bounds the ideal plant's shaft speeds)."""
        from plant import surge, vehicle

        mods = self.mods
        if self.base_vp is not None:
            return vehicle.step(state, plant.voltages(n), t, dt, dist,
                                substeps=plant.substeps, **mods.step_kwargs(self.base_vp))
        sh = np.repeat(n[:, None], 2, axis=1)
        limit = mods.max_shaft_speeds()
        if mods.battery_v is not None:
            sh = np.clip(sh, -limit, limit)
        return surge.step(state, sh, t, dt, dist, mods.surge_params(plant.p),
                          substeps=plant.substeps, thrust_factor=mods.thrust_factors())


def simulate_faulted(s: Scenario, faults: FaultPlan, seeds: Sequence[int] | None = None,
                     gains: dict[str, Sequence[float]] | None = None,
                     override_at: float | None = None, ekf: str = "batch") -> FaultRun:
    """:func:`hil.study.simulate` (same sea, sensors, controller and plant adapters per
    seed) with ``faults`` and the safety monitor in its loop (:class:`_FaultHooks`).

    Per tick: truth -> simulated measurements -> sensor faults -> safety monitor (one per
    run; degraded channels are withheld from the EKF) -> DCC -> thrust zeroed while the
    monitor says abort (the EKF is told the applied command) -> plant step with the
    physical faults of :func:`plant.faults.at` and the faulted disturbance.
    ``override_at``: time (s) of the operator's drive-home override. Fault kinds this loop
    cannot represent (bytes, links, tasks) raise ValueError naming them. A run that
    diverges has NaN series from then on (as in the study).
    """
    from hil import study

    if s.controller.name != "dcc":
        raise ValueError(f"controller.name: drills fly the DCC, got {s.controller.name!r}")
    check_inprocess(faults)
    hooks = _FaultHooks(s, faults, override_at)
    r = study.simulate(s, seeds, gains, ekf=ekf, hooks=hooks)
    return FaultRun(s, faults, r.seeds, r.t, r.x, r.u_g, r.u_f, r.n_cmd, r.shafts,
                    hooks.fused, hooks.mode, [m.events for m in hooks.monitors], r.diverged)


# ================================================================ drills


@dataclass(frozen=True)
class Check:
    """One expectation of a drill: text, measured value (unit), pass."""

    expectation: str
    measured: float
    passed: bool
    unit: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {"expectation": self.expectation, "measured": self.measured,
                "passed": self.passed, "unit": self.unit}


@dataclass
class DrillResult:
    """A drill's outcome: where it ran (``mode``), its checks, faults and safety events."""

    drill: str
    mode: str
    checks: list[Check]
    faults: list[dict[str, Any]] = field(default_factory=list)
    safety_events: list[dict[str, Any]] = field(default_factory=list)
    note: str = ""
    measured: dict[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return bool(self.checks) and all(c.passed for c in self.checks)

    def as_dict(self) -> dict[str, Any]:
        return {"drill": self.drill, "mode": self.mode, "passed": self.passed,
                "checks": [c.as_dict() for c in self.checks], "faults": self.faults,
                "safety_events": self.safety_events, "note": self.note,
                "measured": self.measured}


def _lt(text: str, value: float, limit: float, unit: str = "") -> Check:
    return Check(f"{text} < {limit:g}{(' ' + unit) if unit else ''}", float(value),
                 bool(value < limit), unit)


def _gt(text: str, value: float, limit: float, unit: str = "") -> Check:
    return Check(f"{text} > {limit:g}{(' ' + unit) if unit else ''}", float(value),
                 bool(value > limit), unit)


def _events(run: FaultRun, b: int = 0) -> list[dict[str, Any]]:
    return [e.as_dict() for e in run.events[b]]


def _scenario(seed: int, **overrides: Any) -> Scenario:
    from hil.scenario import load

    s = load("station-keep")
    s = replace(s, run=replace(s.run, seed=int(seed)))
    return s.with_overrides(overrides) if overrides else s


FAILED_SHAFT_AT_S = 50.0


def failed_shaft(seed: int = 1, duration_s: float = 600.0,
                 extra: Sequence[str] = ()) -> DrillResult:
    """22 Apr 1999 run 3: the starboard shaft stops 50 s into a 10 min station keep."""
    s = _scenario(seed, **{"run.duration_s": duration_s})
    fp = plan(cli=[f"shaft_stopped:target=shaft_stbd,start_s={FAILED_SHAFT_AT_S:g}", *extra])
    both = simulate_faulted(s, plan(cli=extra), [seed])
    one = simulate_faulted(s, fp, [seed])
    st, st0 = one.stats(), both.stats()
    after = one.t >= FAILED_SHAFT_AT_S + 2.0  # 10 motor time constants
    stbd = float(np.max(np.abs(one.shafts[0, after, 1])))
    stbd0 = float(np.max(np.abs(both.shafts[0, after, 1])))
    work = float(np.mean(one.n[0, after]) / np.mean(both.n[0, after]))
    m = {"position_std_m": float(st["position_std_m"][0]),
         "ground_velocity_std_mps": float(st["ground_velocity_std_mps"][0]),
         "drr": float(st["drr"][0]), "rpm_std_norm": float(st["rpm_std_norm"][0]),
         "excursion_m": float(one.excursion(FAILED_SHAFT_AT_S)[0]),
         "healthy_position_std_m": float(st0["position_std_m"][0]),
         "healthy_drr": float(st0["drr"][0]), "stbd_rps_after": stbd,
         "healthy_stbd_rps": stbd0, "command_ratio": work}
    checks = [
        _lt("position std (after settle)", 100 * m["position_std_m"], 15.0, "cm"),
        _lt("max |X| after the failure", m["excursion_m"], 1.0, "m"),
        _lt("DRR", m["drr"], 0.8),
        Check("stable (no divergence, finite statistics)", float(one.diverged[0]),
              bool(not one.diverged[0] and np.isfinite(m["drr"]))),
        _lt("fault took effect: max |n_stbd| from 52 s / healthy run's", stbd / stbd0, 0.01),
        _gt("controller compensates: mean n (trim vs current) one shaft / both", work, 1.3),
    ]
    return DrillResult("failed-shaft", FALLBACK, checks, fp.as_list(), _events(one),
                       "sea-trial 22 Apr 1999 run 3: position std 9.6 cm, DRR 0.5508", m)


def _dn_std(run: FaultRun) -> np.ndarray:
    """std of the tick-to-tick propeller command change (rev/s) after settling, per run:
    the high-frequency activity white sensor noise puts on the shafts (waves move n
    slowly)."""
    m = run.t >= run.scenario.run.settle_s
    return np.std(np.diff(run.n[:, m], axis=1), axis=1)


def adv_noise(seed: int = 1, duration_s: float = 600.0,
              extra: Sequence[str] = ()) -> DrillResult:
    """ADV noise 10x its specification, EKF R_ADV = 10 (first flown) vs 100 (final)."""
    s = _scenario(seed, **{"run.duration_s": duration_s})
    fp = plan(cli=["adv_noise:factor=10", *extra])
    gains = {"r_adv": [10.0, 100.0]}
    noisy = simulate_faulted(s, fp, [seed, seed], gains=gains)
    clean = simulate_faulted(s, plan(cli=extra), [seed, seed], gains=gains)
    st = noisy.stats()
    rpm10, rpm100 = st["rpm_std_norm"]
    p10, p100 = st["position_std_m"]
    dn10, dn100 = _dn_std(noisy)
    dn_clean = _dn_std(clean)
    m = {"rpm_std_norm_r10": float(rpm10), "rpm_std_norm_r100": float(rpm100),
         "position_std_m_r10": float(p10), "position_std_m_r100": float(p100),
         "dn_std_rps_r10": float(dn10), "dn_std_rps_r100": float(dn100),
         "dn_std_rps_r10_vendor_noise": float(dn_clean[0]),
         "rpm_std_norm_r10_vendor_noise": float(clean.stats()["rpm_std_norm"][0])}
    rel = abs(p10 - p100) / p100
    checks = [
        _lt("sigma_n/n_max R_ADV=100 / R_ADV=10", rpm100 / rpm10, 1.0),
        _lt("tick-to-tick std(dn) R_ADV=100 / R_ADV=10", dn100 / dn10, 1.0),
        _lt("|pos std R10 - R100| / pos std R100", 100 * rel, 30.0, "%"),
        _gt("fault took effect: std(dn) at R_ADV=10, 10x noise / vendor noise",
            dn10 / dn_clean[0], 1.2),
    ]
    return DrillResult("adv-noise", FALLBACK, checks, fp.as_list(), _events(noisy),
                       "sigma_n is dominated by the wave-following command; the noise shows "
                       "in the tick-to-tick activity std(dn)", m)


def dvl_dropout(seed: int = 1, start_s: float = 200.0, duration_s: float = 30.0,
                run_s: float = 400.0, extra: Sequence[str] = ()) -> DrillResult:
    """The DVL goes silent for 30 s: the monitor degrades (EKF without the DVL) and
    recovers; station is held."""
    s = _scenario(seed, **{"run.duration_s": run_s})
    fp = plan(cli=[f"off:target=dvl,start_s={start_s:g},duration_s={duration_s:g}", *extra])
    run = simulate_faulted(s, fp, [seed])
    ref = simulate_faulted(s, plan(cli=extra), [seed])
    end = start_s + duration_s
    win = (run.t >= start_s) & (run.t < end)
    ev = run.events[0]
    deg = [e for e in ev if e.cause == "dvl" and e.action == "degrade"]
    rec = [e for e in ev if e.cause == "dvl" and e.action == "recovered"]
    m = {"dvl_fused_in_window": int(run.fused["u_g"][0, win].sum()),
         "dvl_fused_in_window_ref": int(ref.fused["u_g"][0, win].sum()),
         "position_std_m_window": float(run.stats(start_s, end)["position_std_m"][0]),
         "position_std_m_window_ref": float(ref.stats(start_s, end)["position_std_m"][0]),
         "excursion_m": float(run.excursion(start_s, end + 30.0)[0]),
         "degrade_after_s": (deg[0].t - start_s) if deg else math.nan,
         "recovered_after_s": (rec[0].t - end) if rec else math.nan}
    checks = [
        Check("monitor degrades within 2.5 s (stale DVL)", m["degrade_after_s"],
              bool(deg) and 0 <= m["degrade_after_s"] <= 2.5, "s"),
        Check("monitor recovers within 1 s of the DVL's return", m["recovered_after_s"],
              bool(rec) and 0 <= m["recovered_after_s"] <= 1.0, "s"),
        _lt("position std during the dropout", 100 * m["position_std_m_window"], 15.0, "cm"),
        _lt("max |X| during and after", m["excursion_m"], 1.0, "m"),
        Check("fault took effect: DVL samples fused in the window (60 without the fault)",
              m["dvl_fused_in_window"], m["dvl_fused_in_window"] == 0
              and m["dvl_fused_in_window_ref"] >= 55),
    ]
    return DrillResult("dvl-dropout", FALLBACK, checks, fp.as_list(), _events(run), "", m)


def current_step(seed: int = 1, at_s: float = 200.0, delta: float = -0.1,
                 run_s: float = 500.0, extra: Sequence[str] = ()) -> DrillResult:
    """A 0.1 m/s current step from ahead: the DCC re-trims and holds station."""
    s = _scenario(seed, **{"run.duration_s": run_s})
    fp = plan(cli=[f"current_step:start_s={at_s:g},delta_mps={delta:g}", *extra])
    run = simulate_faulted(s, fp, [seed])
    ref = simulate_faulted(s, plan(cli=extra), [seed])
    late = run.t >= at_s + 100.0
    trim = float(np.mean(run.n[0, late]) - np.mean(ref.n[0, late]))
    m = {"excursion_m": float(run.excursion(at_s)[0]),
         "mean_offset_m_late": float(np.mean(run.x[0, late]) - s.run.setpoint_m),
         "position_std_m_late": float(run.stats(at_s + 100.0)["position_std_m"][0]),
         "trim_change_rps": trim}
    checks = [
        _lt("max |X| after the step", m["excursion_m"], 1.0, "m"),
        Check("stable (no divergence)", float(run.diverged[0]), not bool(run.diverged[0])),
        _gt("fault took effect: mean n change (more thrust ahead)", trim, 0.2, "rev/s"),
    ]
    return DrillResult("current-step", FALLBACK, checks, fp.as_list(), _events(run),
                       f"no integral action in the DCC (AR mean fixed at design): steady "
                       f"offset {100 * m['mean_offset_m_late']:+.1f} cm after the step", m)


def leak(seed: int = 1, at_s: float = 150.0, override_s: float = 210.0,
         run_s: float = 450.0, extra: Sequence[str] = ()) -> DrillResult:
    """Leak alarm: abort (zero thrust); the operator's override drives the vehicle home."""
    s = _scenario(seed, **{"run.duration_s": run_s})
    fp = plan(cli=[f"leak:start_s={at_s:g}", *extra])
    run = simulate_faulted(s, fp, [seed], override_at=override_s)
    ev = run.events[0]
    ab = [e for e in ev if e.cause == "leak" and e.action == "abort"]
    home = [e for e in ev if e.action == "drive_home"]
    during = (run.t >= at_s + 0.2) & (run.t < override_s)
    m = {"abort_after_s": (ab[0].t - at_s) if ab else math.nan,
         "max_abs_n_during_abort": float(np.max(np.abs(run.n[0, during]))),
         "drift_during_abort_m": float(run.excursion(at_s, override_s)[0]),
         "final_error_m": float(np.mean(np.abs(run.x[0, run.t >= run_s - 30.0]
                                               - s.run.setpoint_m))),
         "drive_home_at_s": home[0].t if home else math.nan}
    checks = [
        Check("abort within one tick of the leak", m["abort_after_s"],
              bool(ab) and m["abort_after_s"] <= 0.125 + 1e-9, "s"),
        _lt("thrust during the abort: max |n|", m["max_abs_n_during_abort"], 1e-9, "rev/s"),
        _gt("fault took effect: drift while aborted", m["drift_during_abort_m"], 0.5, "m"),
        Check("override -> drive home", m["drive_home_at_s"],
              bool(home) and home[0].t == override_s, "s"),
        _lt("drive home works: mean |X| over the last 30 s", 100 * m["final_error_m"],
            20.0, "cm"),
    ]
    return DrillResult("leak", FALLBACK, checks, fp.as_list(), _events(run), "", m)


def low_battery(seed: int = 1, at_s: float = 150.0, volts: float = 20.5,
                run_s: float = 250.0, extra: Sequence[str] = ()) -> DrillResult:
    """A battery not recharged: below the abort threshold the monitor aborts."""
    from firmware_sim.safety import SafetyPolicy

    s = _scenario(seed, **{"run.duration_s": run_s})
    fp = plan(cli=[f"low_battery:start_s={at_s:g},voltage_v={volts:g}", *extra])
    run = simulate_faulted(s, fp, [seed])
    ev = run.events[0]
    ab = [e for e in ev if e.cause == "low_battery" and e.action == "abort"]
    warn = [e for e in ev if e.cause == "low_battery" and e.action == "warn"]
    deb = SafetyPolicy().battery_debounce_s
    after = run.t >= at_s + deb + 0.2
    m = {"abort_after_s": (ab[0].t - at_s) if ab else math.nan,
         "warned": float(bool(warn)),
         "max_abs_n_after_abort": float(np.max(np.abs(run.n[0, after]))),
         "drift_after_abort_m": float(run.excursion(at_s)[0])}
    checks = [
        Check(f"abort {deb:g} s (debounce) after the drop", m["abort_after_s"],
              bool(ab) and abs(m["abort_after_s"] - deb) <= 0.125 + 1e-9, "s"),
        Check("warning logged first", m["warned"], bool(warn) and (not ab or
                                                                 warn[0].t <= ab[0].t)),
        _lt("thrust after the abort: max |n|", m["max_abs_n_after_abort"], 1e-9, "rev/s"),
        _gt("fault took effect: drift after the abort", m["drift_after_abort_m"], 0.5, "m"),
    ]
    return DrillResult("low-battery", FALLBACK, checks, fp.as_list(), _events(run), "", m)


# ---------------------------------------------------------------- device level


def _device_stream(dev, truth_at, t1: float, dt: float = 0.01):
    """(t, bytes) of the non-empty polls of ``dev`` from 0 to t1 s with truth_at(t)."""
    out = []
    for k in range(int(round(t1 / dt)) + 1):
        t = k * dt
        dev.set_truth(truth_at(t))
        b = dev.poll(t)
        if b:
            out.append((t, b))
    return out


def adv_garbage(seed: int = 1, start_s: float = 20.0, duration_s: float = 60.0,
                rate: float = 0.01) -> DrillResult:
    """1 % of the ADV's bytes corrupted: the checksum rejects the bad frames, no corrupt
    value reaches the bus, and the channel stays fresh for the safety monitor."""
    from drivers import adv
    from drivers.adv_device import AdvEmulator
    from drivers.fault_injection import FaultyDevice
    from drivers.truth import InstrumentTruth
    from firmware_sim.bus import Sample
    from firmware_sim.safety import PHOENIX_CHANNELS, SafetyMonitor, SafetyPolicy

    fp = plan(cli=[f"garbage:target=adv,start_s={start_s:g},duration_s={duration_s:g},"
                   f"rate={rate:g}"])
    emu = AdvEmulator({}, np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1]))
    dev = FaultyDevice(emu, fp, fp.rng_for("adv", seed))

    def water(t: float) -> tuple[float, float, float]:
        return (0.2 + 0.15 * math.sin(2 * math.pi * t / 8.0), 0.0, 0.0)

    stream = _device_stream(dev, lambda t: InstrumentTruth(t, water_velocity_body=water(t)),
                            start_s + duration_s + 10.0)
    dec = adv.AdvDecoder(emu.velocity_scale)
    mon = SafetyMonitor(SafetyPolicy(channels=tuple(c for c in PHOENIX_CHANNELS
                                                    if c.name == "adv"), motor_counter=None))
    errs, seq, last = [], 0, {}
    frames_in_window = 0
    tick = 0.0
    for t, b in stream:
        for rec in dec.feed(b):
            seq += 1
            last["adv_vel_body"] = Sample(np.array(rec.velocity_m_s), seq, 0, t, True)
            errs.append(abs(rec.velocity_m_s[0] - water(t)[0]))
            frames_in_window += start_s <= t < start_s + duration_s
        while tick <= t:
            mon.update(tick, last)
            tick += 0.125
    sigma = emu.noise_std_m_s()
    expected = 6.0 * duration_s
    m = {"frames_bad": dec.stats.frames_bad, "frames_ok": dec.stats.frames_ok,
         "bits_flipped": dev.counters["bits_flipped"],
         "good_frames_in_window_pct": 100.0 * frames_in_window / expected,
         "max_error_sigma": float(max(errs) / sigma) if errs else math.nan}
    checks = [
        _gt("fault took effect: frames rejected by the checksum", m["frames_bad"], 0),
        _lt("accepted frames: max |decoded - truth| in noise sigmas", m["max_error_sigma"],
            8.0),
        _gt("good frames inside the fault window", m["good_frames_in_window_pct"], 50.0, "%"),
        Check("safety monitor: ADV never stale", float(len(mon.events)),
              not any(e.cause == "adv" for e in mon.events)),
    ]
    return DrillResult("adv-garbage", "device", checks, fp.as_list(),
                       [e.as_dict() for e in mon.events],
                       "ADV emulator bytes -> FaultyDevice -> AdvDecoder -> SafetyMonitor", m)


def compass_stuck(seed: int = 1, start_s: float = 30.0, duration_s: float = 30.0
                  ) -> DrillResult:
    """The TCM2 keeps sending but its heading froze: the monitor's stuck detector degrades
    the compass channel and clears it when the heading moves again."""
    from drivers import tcm2
    from drivers.fault_injection import FaultyDevice
    from drivers.tcm2_device import Tcm2Emulator
    from drivers.truth import InstrumentTruth
    from firmware_sim.bus import Sample
    from firmware_sim.safety import PHOENIX_CHANNELS, SafetyMonitor, SafetyPolicy

    fp = plan(cli=[f"stuck:target=compass,start_s={start_s:g},duration_s={duration_s:g}"])
    emu = Tcm2Emulator({}, np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1]))
    dev = FaultyDevice(emu, fp, fp.rng_for("compass", seed))
    stream = _device_stream(dev, lambda t: InstrumentTruth(t, heading_deg=0.5), start_s +
                            duration_s + 20.0)
    ch = next(c for c in PHOENIX_CHANNELS if c.name == "compass")
    mon = SafetyMonitor(SafetyPolicy(channels=(ch,), motor_counter=None))
    dec = tcm2.Tcm2Decoder()
    seq, last, tick = 0, {}, 0.0
    for t, b in stream:
        for w in dec.feed(b):
            seq += 1
            last["compass_heading_deg"] = Sample(float(w.heading_deg), seq, 0, t, True)
        while tick <= t:
            mon.update(tick, last)
            tick += 0.125
    ev = [e for e in mon.events if e.cause == "compass"]
    deg = [e for e in ev if e.action == "degrade"]
    rec = [e for e in ev if e.action == "recovered"]
    m = {"detect_after_s": (deg[0].t - start_s) if deg else math.nan,
         "recover_after_s": (rec[0].t - start_s - duration_s) if rec else math.nan,
         "false_alarms_before": float(sum(e.t < start_s for e in deg))}
    checks = [
        Check(f"stuck detected within {ch.stuck_s + 0.5:g} s of freezing", m["detect_after_s"],
              bool(deg) and 0 < m["detect_after_s"] <= ch.stuck_s + 0.5, "s"),
        Check("recovered within 1 s after", m["recover_after_s"],
              bool(rec) and 0 <= m["recover_after_s"] <= 1.0, "s"),
        Check("no false alarm on the live compass (constant true heading)",
              m["false_alarms_before"], m["false_alarms_before"] == 0),
    ]
    return DrillResult("compass-stuck", "device", checks, fp.as_list(),
                       [e.as_dict() for e in mon.events],
                       "TCM2 emulator bytes -> FaultyDevice -> Tcm2Decoder -> SafetyMonitor",
                       m)


# ---------------------------------------------------------------- heading (in-process yaw)

HEADING_TURNS_DEG = ((350.0, 10.0), (10.0, 350.0), (170.0, -170.0))
"""(start, command) pairs of heading-shortest-turn: across north both ways, and across
south with the command given as -170 (= 190) deg."""
HEADING_WN_RAD_S, HEADING_ZETA = 0.5, 0.9
"""Design choice of the drill's PD autopilot (closed-loop natural frequency, damping on the
Nomoto model); not tuned to the checks."""
HEADING_TOL_DEG = 2.0


def _heading_run(seed: int, start_deg: float, command_deg: float, run_s: float,
                 fp: FaultPlan, offset_deg: float = 0.0, sign: int = -1
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One closed heading loop at 8 Hz: plant.yaw (true heading, unwrapped) -> TCM2 emulator
    bytes -> FaultyDevice (``fp``'s compass faults) -> Tcm2Decoder -> gyro-offset correction
    (``offset_deg``, ``sign``) -> firmware_sim.control.heading -> rudder -> plant.yaw. Yaw
    rate fed back from the plant truth (an ideal rate gyro). Returns t (s), true heading
    (deg, unwrapped) and rudder (rad) per tick."""
    from drivers import tcm2
    from drivers.fault_injection import FaultyDevice
    from drivers.tcm2_device import Tcm2Emulator
    from drivers.truth import InstrumentTruth
    from firmware_sim.control import heading as ap
    from plant import yaw

    p = yaw.phoenix()
    k, tc = yaw.nomoto(p)
    gains = ap.pd_gains(k, tc, HEADING_WN_RAD_S, HEADING_ZETA, p.rudder_limit_rad)
    dt = ap.CONTROL_PERIOD_S
    emu = Tcm2Emulator({}, np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1]))
    dev = FaultyDevice(emu, fp, fp.rng_for("compass", seed))
    dec = tcm2.Tcm2Decoder()
    y = np.array([math.radians(start_deg), 0.0])
    n = int(round(run_s / dt)) + 1
    t, psi, rud = np.arange(n) * dt, np.empty(n), np.zeros(n)
    measured = None
    for i in range(n):
        psi[i] = math.degrees(y[0])
        dev.set_truth(InstrumentTruth(float(t[i]), heading_deg=psi[i] % 360.0))
        for w in dec.feed(dev.poll(float(t[i]))):
            measured = w.heading_deg
        if measured is not None:
            h = float(ap.corrected_heading_deg(measured, offset_deg, sign))
            rud[i] = ap.step(command_deg, h, math.degrees(y[1]), gains).rudder_rad
        y = yaw.step(y, rud[i], dt, p)
    return t, psi, rud


def _true_error_deg(heading_deg: Any, command_deg: float) -> np.ndarray:
    """heading - command (deg, in [-180, 180]) of the plant truth: the drill's own measure,
    computed on the unit circle so that it does not rely on the firmware's wrap under test."""
    z = np.exp(1j * np.radians(np.asarray(heading_deg, float) - command_deg))
    return np.degrees(np.angle(z))


def heading_shortest_turn(seed: int = 1, bias_deg: float = 5.0, run_s: float = 30.0
                          ) -> DrillResult:
    """Heading commands across north and south turn the short way (phoenix-facts sec. 8:
    a vehicle timed out "turning the long way"), and the directional-gyro offset sign error
    of the sea trials doubles the heading error.

    Turns: for each (start, command) of :data:`HEADING_TURNS_DEG`, the true heading's
    excursion into the long arc (backwards past the start, or on past the command) stays
    below 2 deg, and the heading reaches within 2 deg of the command sooner than the
    long way round could be flown at the plant's saturated-rudder steady rate.
    Gyro offset: the compass gets ``wrong:target=compass,bias=<bias_deg>`` (the gyro reads
    true + bias) and a 10 deg turn to 90 deg is flown three times: no correction (true
    error = -bias), the correct correction (about 0) and the sign error (-2 bias)."""
    from plant import yaw

    p = yaw.phoenix()
    k, tc = yaw.nomoto(p)
    r_max = math.degrees(yaw.steady_rate(p, p.rudder_limit_rad))
    clean = FaultPlan()
    checks: list[Check] = []
    m: dict[str, float] = {"nomoto_k_per_s": k, "nomoto_t_s": tc,
                           "max_rate_deg_s": r_max}
    for start, cmd in HEADING_TURNS_DEG:
        t, psi, _ = _heading_run(seed, start, cmd, run_s, clean)
        d = -float(_true_error_deg(start, cmd))  # the short arc, signed
        prog = math.copysign(1.0, d) * (psi - start)  # progress along the short arc, deg
        long_arc = float(max(0.0, -prog.min(), prog.max() - abs(d)))
        inside = np.abs(_true_error_deg(psi, cmd)) <= HEADING_TOL_DEG
        t_reach = float(t[np.argmax(inside)]) if inside.any() else math.nan
        t_long = (360.0 - abs(d)) / r_max
        tag = f"{start:g}->{cmd:g}"
        m[f"long_arc_excursion_deg_{tag}"] = long_arc
        m[f"t_reach_s_{tag}"] = t_reach
        m[f"t_reach_over_short_slew_{tag}"] = t_reach / (abs(d) / r_max)
        checks.append(_lt(f"{tag}: excursion into the long arc", long_arc, HEADING_TOL_DEG,
                          "deg"))
        checks.append(Check(f"{tag}: within {HEADING_TOL_DEG:g} deg sooner than the long way "
                            f"at full rudder ({t_long:.0f} s)", t_reach,
                            bool(math.isfinite(t_reach) and t_reach < t_long), "s"))
    fp = plan(cli=[f"wrong:target=compass,bias={bias_deg:g}"])
    steady = {}
    for case, offset, sign in (("uncorrected", 0.0, -1), ("corrected", bias_deg, -1),
                               ("sign_error", bias_deg, 1)):
        t, psi, _ = _heading_run(seed, 80.0, 90.0, run_s, fp, offset, sign)
        steady[case] = float(np.mean(_true_error_deg(psi[t >= run_s - 10.0], 90.0)))
        m[f"steady_error_deg_{case}"] = steady[case]
    ratio = steady["sign_error"] / steady["uncorrected"]
    m["sign_error_over_uncorrected"] = ratio
    checks += [
        _gt("fault took effect: |true heading error| uncorrected / bias",
            abs(steady["uncorrected"]) / bias_deg, 0.8),
        _lt("correct-sign offset correction: |true heading error|",
            abs(steady["corrected"]), 0.5, "deg"),
        Check("sign error doubles the heading error: ratio to uncorrected in [1.8, 2.2]",
              ratio, bool(1.8 <= ratio <= 2.2)),
    ]
    return DrillResult("heading-shortest-turn", FALLBACK, checks, fp.as_list(), [],
                       f"plant.yaw (Nomoto K={k:.2f} 1/s, T={tc:.2f} s at "
                       f"{yaw.SPEED_MPS:.2f} m/s) -> TCM2 bytes -> FaultyDevice -> "
                       f"Tcm2Decoder -> firmware_sim.control.heading; yaw rate from the "
                       f"plant truth (ideal rate gyro)", m)


# ---------------------------------------------------------------- full stack


def _hil(seed: int, duration_s: float, at_tick: int | None = None,
         inject: Callable[[Any], None] | None = None, out_dir=None, mode: str = "lockstep",
         plant_faults: Sequence[str] = (), overrides: dict[str, Any] | None = None,
         settle_s: float = 2.0, faults: Sequence[str] = (),
         override_at_s: float | None = None) -> tuple[dict[str, Any], Any, int]:
    """One full-stack run (hil.runner) of station-keep. ``inject(run)`` is called once, at
    tick ``at_tick``, from the runner's per-tick status hook. ``plant_faults``: ``--fault``
    strings for a plant process this function starts itself (the runner's external-plant
    mode, ``RunConfig.plant``). ``faults``: ``--fault`` strings the runner hands to the
    plant and the device bridge it starts (``RunConfig.faults``; device kinds act in the
    bridge's FaultyDevice wrappers); not together with ``plant_faults``. ``override_at_s``:
    the operator's drive-home override (``RunConfig.override_at_s``). Returns (summary,
    run, inject time ns)."""
    import signal

    from firmware_sim import rt
    from hil.runner import Child, HilRun, RunConfig, load_scenario, plant_argv
    from hil.zenoh_config import loopback_endpoint

    stamp = {"ns": 0}

    class DrillRun(HilRun):
        def _status(self, k: int) -> None:
            super()._status(k)
            if inject is not None and k == at_tick and not stamp["ns"]:
                stamp["ns"] = rt.now_ns()
                inject(self)

    ov = {"run.duration_s": duration_s, "run.settle_s": settle_s, "run.seed": seed,
          **(overrides or {})}
    if faults and plant_faults:
        raise ValueError("faults and plant_faults exclude each other (external plant)")
    cfg = RunConfig(overrides=ov, mode=mode, out_dir=out_dir, plot=False, faults=tuple(faults),
                    override_at_s=override_at_s)
    plant = None
    try:
        if plant_faults:
            endpoint = loopback_endpoint()
            argv = plant_argv(cfg, load_scenario(cfg), endpoint,
                              Path(out_dir or "/tmp") / f".drill-plant-{os.getpid()}.json")
            for f in plant_faults:
                argv += ["--fault", f]
            plant = Child("plant", argv)
            plant.expect("phoenix-hil plant: ready", 60.0)
            cfg = replace(cfg, plant=endpoint)
        run = DrillRun(cfg)
        summary = run.run()
    finally:
        if plant is not None:
            plant.stop(signal.SIGINT, grace=10.0)
    return summary, run, stamp["ns"]


def _log_series(run: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(t s, values) of bus field ``name`` per tick from the run's MCAP log."""
    from firmware_sim.logger import read_log

    log = read_log(run.log_path)
    rows = [r for r in log.ticks if name in r]
    t = np.array([r[name]["stamp"] for r in rows], float)
    return t, np.array([r[name]["value"] for r in rows], float)


def _log_seq(run: Any, name: str) -> tuple[np.ndarray, np.ndarray, list[Any]]:
    """(tick time s, bus write seq, values) of field ``name`` per tick from the run's log:
    a seq that moved from one tick to the next means a new sample reached the bus."""
    from firmware_sim.logger import read_log

    rows = [r[name] for r in read_log(run.log_path).ticks if name in r]
    return (np.array([r["time"] for r in rows], float), np.array([r["seq"] for r in rows]),
            [r["value"] for r in rows])


def _new_samples(t: np.ndarray, seq: np.ndarray, t0: float, t1: float) -> int:
    """Ticks in [t0, t1) s at which a new sample of the field reached the bus."""
    m = (t[1:] >= t0) & (t[1:] < t1)
    return int(np.sum(np.diff(seq)[m] > 0))


def _window_x(run: Any, t0: float, t1: float) -> np.ndarray:
    """True X (m) of the plant steps with t0 <= t < t1 (s)."""
    tx, x = _truth_x(run)
    return x[(tx >= t0) & (tx < t1)]


def _first_event(events: Sequence[dict[str, Any]], cause: str, action: str, t0: float
                 ) -> dict[str, Any] | None:
    return next((e for e in events if e["cause"] == cause and e["action"] == action
                 and e["t"] >= t0), None)


def _completed(summary: dict[str, Any], run_s: float) -> Check:
    return Check("run completed", float(summary.get("exit_code", 1)),
                 summary.get("exit_code") == 0
                 and summary.get("ticks") == int(round(run_s * 8)))


def dvl_dropout_stack(seed: int = 1, start_s: float = 200.0, duration_s: float = 30.0,
                      run_s: float = 400.0, mode: str = "lockstep", out_dir=None
                      ) -> DrillResult:
    """dvl-dropout through the full stack: the device bridge's FaultyDevice silences the
    DVL emulator (``off``); the safety task degrades the DVL (the DCC's EKF dead-reckons
    without it) and recovers when the pings return; station is held. The fault's effect:
    DVL samples reaching the bus in the window vs the equally long window before it."""
    import tempfile

    spec = f"off:target=dvl,start_s={start_s:g},duration_s={duration_s:g}"
    fp = plan(cli=[spec])
    end = start_s + duration_s
    with tempfile.TemporaryDirectory() as tmp:
        summary, run, _ = _hil(seed, run_s, out_dir=out_dir or tmp, mode=mode, faults=[spec],
                               settle_s=min(60.0, 0.5 * start_s))
        t, seq, _ = _log_seq(run, "dvl_vel_body")
        tu, _, use = _log_seq(run, "safety_use")
    ev = summary.get("safety_events", [])
    deg = _first_event(ev, "dvl", "degrade", start_s)
    rec = _first_event(ev, "dvl", "recovered", end)
    win = (tu >= start_s + 2.5) & (tu < end)
    x_win, x_after = _window_x(run, start_s, end), _window_x(run, start_s, end + 30.0)
    m = {"dvl_samples_in_window": _new_samples(t, seq, start_s, end),
         "dvl_samples_window_before": _new_samples(t, seq, max(0.0, start_s - duration_s),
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
        _completed(summary, run_s),
        Check("monitor degrades within 2.5 s (stale DVL)", m["degrade_after_s"],
              deg is not None and 0 <= m["degrade_after_s"] <= 2.5, "s"),
        Check("monitor recovers within 1 s of the DVL's return", m["recovered_after_s"],
              rec is not None and 0 <= m["recovered_after_s"] <= 1.0, "s"),
        Check("no DVL event before the dropout", m["false_alarms_before"],
              m["false_alarms_before"] == 0),
        _gt("DCC told to drop the DVL (safety_use) in the window", m["dcc_dvl_dropped_pct"],
            95.0, "%"),
        _lt("position std during the dropout", 100 * m["position_std_m_window"], 15.0, "cm"),
        _lt("max |X| during and 30 s after", m["excursion_m"], 1.0, "m"),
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
    ks = sorted(k for k in run.series.volts if t0 <= k * run.period < t1)
    return np.array([run.series.volts[k] for k in ks], float).reshape(-1, 2)


def leak_stack(seed: int = 1, at_s: float = 150.0, override_s: float = 210.0,
               run_s: float = 450.0, mode: str = "lockstep", out_dir=None) -> DrillResult:
    """leak through the full stack: the plant's leak fault reaches the aux board's leak
    line (device bridge) -> aux task -> safety task, which aborts (motors to 0 V); at
    ``override_s`` the runner (the operator) sets the drive-home override and the DCC
    brings the vehicle back."""
    import tempfile

    spec = f"leak:start_s={at_s:g}"
    fp = plan(cli=[spec])
    with tempfile.TemporaryDirectory() as tmp:
        summary, run, _ = _hil(seed, run_s, out_dir=out_dir or tmp, mode=mode, faults=[spec],
                               settle_s=min(60.0, 0.5 * at_s), override_at_s=override_s)
    ev = summary.get("safety_events", [])
    ab = _first_event(ev, "leak", "abort", at_s)
    home = next((e for e in ev if e["action"] == "drive_home"), None)
    t_ab = ab["t"] if ab else at_s
    v_abort = _volts(run, t_ab + run.period, override_s)
    x_abort = _window_x(run, at_s, override_s)
    x_end = _window_x(run, run_s - 30.0, run_s)
    m = {"abort_after_s": (ab["t"] - at_s) if ab else math.nan,
         "max_abs_volts_during_abort": float(np.max(np.abs(v_abort))) if v_abort.size
         else math.nan,
         "drift_during_abort_m": float(np.max(np.abs(x_abort - run.s.run.setpoint_m)))
         if x_abort.size else math.nan,
         "final_error_m": float(np.mean(np.abs(x_end - run.s.run.setpoint_m)))
         if x_end.size else math.nan,
         "drive_home_after_override_s": (home["t"] - override_s) if home else math.nan}
    checks = [
        _completed(summary, run_s),
        Check(f"abort within {AUX_REPORT_S:g} s (1 Hz leak line) + 1 tick of the leak",
              m["abort_after_s"], ab is not None
              and 0 <= m["abort_after_s"] <= AUX_REPORT_S + run.period + 1e-9, "s"),
        _lt("commanded voltage during the abort: max |V|", m["max_abs_volts_during_abort"],
            1e-9, "V"),
        _gt("fault took effect: drift while aborted", m["drift_during_abort_m"], 0.5, "m"),
        Check("override -> drive home within 1 tick", m["drive_home_after_override_s"],
              home is not None and 0 <= m["drive_home_after_override_s"] <= run.period
              + 1e-9, "s"),
        _lt("drive home works: mean |X| over the last 30 s", 100 * m["final_error_m"],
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
    import tempfile

    from firmware_sim.safety import SafetyPolicy

    spec = f"low_battery:start_s={at_s:g},voltage_v={volts:g}"
    fp = plan(cli=[spec])
    with tempfile.TemporaryDirectory() as tmp:
        summary, run, _ = _hil(seed, run_s, out_dir=out_dir or tmp, mode=mode, faults=[spec],
                               settle_s=min(60.0, 0.5 * at_s))
    ev = summary.get("safety_events", [])
    ab = _first_event(ev, "low_battery", "abort", at_s)
    warn = _first_event(ev, "low_battery", "warn", at_s)
    deb = SafetyPolicy().battery_debounce_s
    t_ab = ab["t"] if ab else run_s
    v_after = _volts(run, t_ab + run.period, run_s)
    x_after = _window_x(run, at_s, run_s)
    m = {"abort_after_s": (ab["t"] - at_s) if ab else math.nan,
         "warned": float(warn is not None),
         "max_abs_volts_after_abort": float(np.max(np.abs(v_after))) if v_after.size
         else math.nan,
         "drift_after_abort_m": float(np.max(np.abs(x_after - run.s.run.setpoint_m)))
         if x_after.size else math.nan,
         "false_alarms_before": float(sum(e["t"] < at_s for e in ev))}
    checks = [
        _completed(summary, run_s),
        Check(f"abort {deb:g} s (debounce) after the drop, + up to {AUX_REPORT_S:g} s "
              f"(1 Hz battery line) + 1 tick", m["abort_after_s"], ab is not None
              and deb - 1e-9 <= m["abort_after_s"] <= deb + AUX_REPORT_S + run.period + 1e-9,
              "s"),
        Check("warning logged first", m["warned"], warn is not None
              and (ab is None or warn["t"] <= ab["t"])),
        Check("no safety event before the drop", m["false_alarms_before"],
              m["false_alarms_before"] == 0),
        _lt("commanded voltage after the abort: max |V|", m["max_abs_volts_after_abort"],
            1e-9, "V"),
        _gt("fault took effect: drift after the abort", m["drift_after_abort_m"], 0.5, "m"),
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
    import tempfile

    run_s = start_s + duration_s + 10.0 if run_s is None else run_s
    spec = f"garbage:target=adv,start_s={start_s:g},duration_s={duration_s:g},rate={rate:g}"
    fp = plan(cli=[spec])
    end = start_s + duration_s
    with tempfile.TemporaryDirectory() as tmp:
        summary, run, _ = _hil(seed, run_s, out_dir=out_dir or tmp, mode=mode, faults=[spec],
                               settle_s=min(60.0, 0.5 * start_s))
        t, seq, val = _log_seq(run, "adv_vel_body")
    adv = summary.get("serial", {}).get("adv", {})
    u = np.array([v[0] for v in val], float)
    inside, before = (t >= start_s) & (t < end), (t >= 0.5 * start_s) & (t < start_s)
    x = _window_x(run, start_s, end + 10.0)
    ev = summary.get("safety_events", [])
    m = {"frames_bad": float(adv.get("frames_bad") or 0),
         "frames_ok": float(adv.get("frames_ok") or 0),
         "bits_flipped": float(adv.get("faults", {}).get("bits_flipped", 0)),
         "good_samples_in_window_pct": 100.0 * _new_samples(t, seq, start_s, end)
         / (6.0 * duration_s),
         "u_std_ratio_window_before": float(np.std(u[inside]) / np.std(u[before]))
         if inside.any() and before.any() else math.nan,
         "position_std_m": _sim(summary, "position_std_m"),
         "excursion_m": float(np.max(np.abs(x))) if x.size else math.nan}
    checks = [
        _completed(summary, run_s),
        _gt("fault took effect: ADV frames rejected by the checksum (serial counters)",
            m["frames_bad"], 0),
        _lt("accepted ADV values: std(u) in the window / before (no corrupt value)",
            m["u_std_ratio_window_before"], 2.0),
        _gt("ADV samples reaching the bus inside the fault window", m[
            "good_samples_in_window_pct"], 50.0, "%"),
        Check("safety monitor: ADV never stale", float(sum(e["cause"] == "adv" for e in ev)),
              not any(e["cause"] == "adv" for e in ev)),
        _lt("position std (after settle)", 100 * m["position_std_m"], 15.0, "cm"),
        _lt("max |X| during and 10 s after", m["excursion_m"], 1.0, "m"),
    ]
    return DrillResult("adv-garbage", mode, checks, fp.as_list(), ev,
                       f"{m['bits_flipped']:.0f} bits flipped by the bridge's FaultyDevice", m)


def compass_stuck_stack(seed: int = 1, start_s: float = 30.0, duration_s: float = 30.0,
                        run_s: float | None = None, mode: str = "lockstep", out_dir=None
                        ) -> DrillResult:
    """compass-stuck through the full stack: the device bridge's FaultyDevice repeats the
    TCM2's first frame of the fault window (valid bytes, frozen heading); the safety task's
    stuck detector degrades the compass and clears it when the heading moves again."""
    import tempfile

    from firmware_sim.safety import PHOENIX_CHANNELS

    run_s = start_s + duration_s + 20.0 if run_s is None else run_s
    spec = f"stuck:target=compass,start_s={start_s:g},duration_s={duration_s:g}"
    fp = plan(cli=[spec])
    end = start_s + duration_s
    ch = next(c for c in PHOENIX_CHANNELS if c.name == "compass")
    with tempfile.TemporaryDirectory() as tmp:
        summary, run, _ = _hil(seed, run_s, out_dir=out_dir or tmp, mode=mode, faults=[spec],
                               settle_s=min(60.0, 0.5 * start_s))
        t, _, val = _log_seq(run, "compass_heading_deg")
    ev = summary.get("safety_events", [])
    deg = _first_event(ev, "compass", "degrade", start_s)
    rec = _first_event(ev, "compass", "recovered", end)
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
        _completed(summary, run_s),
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


def _truth_x(run: Any) -> tuple[np.ndarray, np.ndarray]:
    """(t s, X m) of the plant's truth as the runner recorded it."""
    steps = sorted(run.series.truth)
    tr = np.array([run.series.truth[k][:2] for k in steps], float).reshape(-1, 2)
    return tr[:, 0], tr[:, 1]


def _dn_std_series(t: np.ndarray, n: np.ndarray, settle_s: float) -> float:
    m = t >= settle_s
    return float(np.std(np.diff(n[m])))


def _sim(summary: dict[str, Any], key: str) -> float:
    v = summary.get(key)
    return math.nan if v is None else float(v)


def failed_shaft_stack(seed: int = 1, duration_s: float = 600.0, mode: str = "lockstep",
                       out_dir=None) -> DrillResult:
    """failed-shaft through the full stack: the plant process stops the starboard shaft."""
    import tempfile

    spec = f"shaft_stopped:target=shaft_stbd,start_s={FAILED_SHAFT_AT_S:g}"
    fp = plan(cli=[spec])
    with tempfile.TemporaryDirectory() as tmp:
        summary, run, _ = _hil(seed, duration_s, out_dir=out_dir or tmp, mode=mode,
                               plant_faults=[spec], settle_s=60.0)
        t, n = _log_series(run, "shaft_speed_rps")
    tx, x = _truth_x(run)
    after = t >= FAILED_SHAFT_AT_S + 2.0
    before = (t >= 10.0) & (t < FAILED_SHAFT_AT_S)
    m = {"position_std_m": _sim(summary, "position_std_m"),
         "ground_velocity_std_mps": _sim(summary, "ground_velocity_std_mps"),
         "drr": _sim(summary, "drr"), "rpm_std_norm": _sim(summary, "rpm_std_norm"),
         "stbd_rps_after": float(np.max(np.abs(n[after, 1]))) if after.any() else math.nan,
         "stbd_rps_before": float(np.max(np.abs(n[before, 1]))) if before.any() else math.nan,
         "exit_code": float(summary.get("exit_code", 1)),
         "excursion_m": float(np.max(np.abs(x[tx >= FAILED_SHAFT_AT_S]))) if x.size
         else math.nan}
    checks = [
        Check("run completed", m["exit_code"], summary.get("exit_code") == 0
              and summary.get("ticks") == int(round(duration_s * 8))),
        _lt("position std (after settle)", 100 * m["position_std_m"], 15.0, "cm"),
        _lt("max |X| after the failure", m["excursion_m"], 1.0, "m"),
        _lt("DRR", m["drr"], 0.8),
        _lt("fault took effect: max |n_stbd| (motor status) from 52 s / before", m[
            "stbd_rps_after"] / m["stbd_rps_before"], 0.01),
    ]
    return DrillResult("failed-shaft", mode, checks, fp.as_list(), summary.get(
        "safety_events", []), f"exit_reason: {summary.get('exit_reason')}", m)


def adv_noise_stack(seed: int = 1, duration_s: float = 300.0, mode: str = "lockstep",
                    out_dir=None) -> DrillResult:
    """adv-noise through the full stack: the ADV emulator at 10x its vendor noise (the
    permanent ``adv_noise`` fault is the emulator's ``excess_noise`` setting), the DccTask's
    EKF at R_ADV = 10 and 100, and a vendor-noise R_ADV = 10 run for the effect."""
    import tempfile

    fp = plan(cli=["adv_noise:factor=10"])
    factor = fp.faults[0]["factor"]
    out: dict[str, tuple[dict[str, Any], float]] = {}
    for key, noise, r_adv in (("r10", factor, 10.0), ("r100", factor, 100.0),
                              ("r10_vendor", 1.0, 10.0)):
        with tempfile.TemporaryDirectory() as tmp:
            summary, run, _ = _hil(seed, duration_s, out_dir=out_dir or tmp, mode=mode,
                                   settle_s=60.0, overrides={"sensors.excess_noise": noise,
                                                             "controller.ekf.r_adv": r_adv})
            t, n = _log_series(run, "n_cmd")
        out[key] = (summary, _dn_std_series(t, n, 60.0))
    (s10, dn10), (s100, dn100), (_, dnv) = out["r10"], out["r100"], out["r10_vendor"]
    p10, p100 = _sim(s10, "position_std_m"), _sim(s100, "position_std_m")
    m = {"rpm_std_norm_r10": _sim(s10, "rpm_std_norm"),
         "rpm_std_norm_r100": _sim(s100, "rpm_std_norm"),
         "position_std_m_r10": p10, "position_std_m_r100": p100,
         "dn_std_rps_r10": dn10, "dn_std_rps_r100": dn100, "dn_std_rps_r10_vendor_noise": dnv,
         "exit_codes": float(sum(x[0].get("exit_code", 1) for x in out.values()))}
    checks = [
        Check("three runs completed", m["exit_codes"], m["exit_codes"] == 0),
        _lt("sigma_n/n_max R_ADV=100 / R_ADV=10", m["rpm_std_norm_r100"] /
            m["rpm_std_norm_r10"], 1.0),
        _lt("tick-to-tick std(dn) R_ADV=100 / R_ADV=10", dn100 / dn10, 1.0),
        _lt("|pos std R10 - R100| / pos std R100", 100 * abs(p10 - p100) / p100, 30.0, "%"),
        _gt("fault took effect: std(dn) at R_ADV=10, 10x noise / vendor noise", dn10 / dnv,
            1.2),
    ]
    return DrillResult("adv-noise", mode, checks, fp.as_list(), [],
                       f"{duration_s:g} s runs; the ADV emulator's excess_noise carries the "
                       f"fault", m)


def current_step_stack(seed: int = 1, at_s: float = 200.0, delta: float = -0.1,
                       run_s: float = 500.0, mode: str = "lockstep", out_dir=None
                       ) -> DrillResult:
    """current-step through the full stack: the plant process steps the current."""
    import tempfile

    spec = f"current_step:start_s={at_s:g},delta_mps={delta:g}"
    fp = plan(cli=[spec])
    with tempfile.TemporaryDirectory() as tmp:
        summary, run, _ = _hil(seed, run_s, out_dir=out_dir or tmp, mode=mode,
                               plant_faults=[spec], settle_s=60.0)
        t, n = _log_series(run, "n_cmd")
    tx, x = _truth_x(run)
    late, early = t >= at_s + 100.0, (t >= 60.0) & (t < at_s)
    trim = float(np.mean(n[late]) - np.mean(n[early]))
    m = {"excursion_m": float(np.max(np.abs(x[tx >= at_s]))) if x.size else math.nan,
         "mean_offset_m_late": float(np.mean(x[tx >= at_s + 100.0])) if x.size else math.nan,
         "trim_change_rps": trim, "exit_code": float(summary.get("exit_code", 1))}
    checks = [
        Check("run completed", m["exit_code"], m["exit_code"] == 0),
        _lt("max |X| after the step", m["excursion_m"], 1.0, "m"),
        _gt("fault took effect: mean n change (more thrust ahead)", trim, 0.2, "rev/s"),
    ]
    return DrillResult("current-step", mode, checks, fp.as_list(), [],
                       f"no integral action in the DCC: steady offset "
                       f"{100 * m['mean_offset_m_late']:+.1f} cm after the step", m)


def _stack_checks(summary: dict[str, Any], run: Any, t_inject_ns: int, what: str,
                  limit_s: float = 0.5) -> tuple[list[Check], dict[str, float]]:
    """Checks shared by the process drills: detected, motors to zero, clean non-zero exit,
    log intact, nothing left running."""
    import os

    from firmware_sim.logger import read_log

    exe = run.exe_summary or {}
    stop_ns = exe.get("stop_ns") or 0
    react = (stop_ns - t_inject_ns) / 1e9 if stop_ns and t_inject_ns else math.nan
    safe = exe.get("safe_state", {}).get("prop_voltage", {})
    log = read_log(run.log_path) if run.log_path and os.path.exists(run.log_path) else None
    children = [c.get("exit") for c in exe.get("children", {}).values()]
    m = {"stop_after_s": react, "exit_code": float(summary.get("exit_code", 0)),
         "log_ticks": float(len(log.ticks)) if log else 0.0,
         "ticks_before": float(summary.get("ticks", 0))}
    checks = [
        _lt(f"{what}: motors to 0 V within (s of the fault)", react, limit_s, "s"),
        Check("motor voltage commanded 0 V at shutdown", float(safe.get("value", math.nan)),
              safe.get("value") == 0.0),
        Check("clean non-zero exit naming the cause", m["exit_code"],
              summary.get("exit_code") == 1 and bool(summary.get("exit_reason"))),
        Check("log intact (MCAP complete, every tick until the fault)", m["log_ticks"],
              bool(log and log.complete and len(log.ticks) >= m["ticks_before"] - 1)),
        Check("every executive child reaped", float(sum(c is None for c in children)),
              bool(children) and all(c is not None for c in children)),
    ]
    return checks, m


def plant_link_loss(seed: int = 1, at_s: float = 10.0, duration_s: float = 30.0,
                    out_dir=None, mode: str = "lockstep") -> DrillResult:
    """The plant process dies (SIGKILL) mid-run: the stack stops with the motors at 0 V."""
    import os
    import signal
    import tempfile

    fp = plan(cli=[f"off:target=plant_link,start_s={at_s:g}"])
    with tempfile.TemporaryDirectory() as tmp:
        summary, run, ns = _hil(seed, duration_s, int(round(at_s * 8)),
                                lambda r: os.kill(r.plant.proc.pid, signal.SIGKILL),
                                out_dir or tmp, mode)
        checks, m = _stack_checks(summary, run, ns, "plant killed")
    checks.insert(0, Check("fault took effect: run ended early (ticks)", m["ticks_before"],
                           m["ticks_before"] < duration_s * 8))
    return DrillResult("plant-link-loss", mode, checks, fp.as_list(), [],
                       f"exit_reason: {summary.get('exit_reason')}", m)


def task_crash(seed: int = 1, at_s: float = 10.0, duration_s: float = 30.0, task: str = "dcc",
               out_dir=None, mode: str = "lockstep") -> DrillResult:
    """An executive task process dies (SIGKILL: a crash from outside) mid-run: the
    supervisor notices, commands the safe state and stops the run."""
    import os
    import signal
    import tempfile

    fp = plan(cli=[f"task_crash:target=task.{task},start_s={at_s:g}"])

    def crash(r) -> None:
        pid = next(c.proc.pid for c in r.exe.children if c.role == task)
        os.kill(pid, signal.SIGKILL)

    with tempfile.TemporaryDirectory() as tmp:
        summary, run, ns = _hil(seed, duration_s, int(round(at_s * 8)), crash, out_dir or tmp,
                                mode)
        checks, m = _stack_checks(summary, run, ns, f"task {task} crashed")
    checks.insert(0, Check("fault took effect: run ended early (ticks)", m["ticks_before"],
                           m["ticks_before"] < duration_s * 8))
    checks.append(Check(f"exit reason names the task {task!r}", 0.0,
                        task in str(summary.get("exit_reason", ""))))
    return DrillResult("task-crash", mode, checks, fp.as_list(), [],
                       f"exit_reason: {summary.get('exit_reason')}", m)


def task_hang(seed: int = 1, at_s: float = 10.0, duration_s: float = 40.0, task: str = "dcc",
              out_dir=None, mode: str = "lockstep") -> DrillResult:
    """An executive task stops answering (SIGSTOP: hung, alive): the supervisor's lockstep
    timeout finds the stuck task, commands the safe state and stops the run."""
    import os
    import signal
    import tempfile

    fp = plan(cli=[f"task_hang:target=task.{task},start_s={at_s:g}"])
    box: dict[str, float] = {}

    def hang(r) -> None:
        box["timeout"] = float(r.exe.config.lockstep_timeout)
        pid = next(c.proc.pid for c in r.exe.children if c.role == task)
        os.kill(pid, signal.SIGSTOP)

    with tempfile.TemporaryDirectory() as tmp:
        summary, run, ns = _hil(seed, duration_s, int(round(at_s * 8)), hang, out_dir or tmp,
                                mode)
        limit = box.get("timeout", math.nan) + 1.0
        checks, m = _stack_checks(summary, run, ns, f"task {task} hung", limit)
    checks.insert(0, Check("fault took effect: run ended early (ticks)", m["ticks_before"],
                           m["ticks_before"] < duration_s * 8))
    checks.append(Check(f"exit reason names the task {task!r}", 0.0,
                        task in str(summary.get("exit_reason", ""))))
    return DrillResult("task-hang", mode, checks, fp.as_list(), [],
                       f"exit_reason: {summary.get('exit_reason')}; limit = the executive's "
                       f"lockstep timeout + 1 s (sim time stands still meanwhile)", m)


def _either(stack: Callable[..., DrillResult], inproc: Callable[..., DrillResult]
            ) -> Callable[..., DrillResult]:
    """A drill with both a full-stack and an in-process version: ``mode`` lockstep
    (default) / realtime run the stack, ``inprocess`` the fallback (``extra`` faults: the
    fallback only)."""

    def run(seed: int = 1, mode: str = "lockstep", **kw: Any) -> DrillResult:
        if mode == "inprocess" or kw.get("extra"):
            return inproc(seed=seed, **kw)
        return stack(seed=seed, mode=mode, **kw)

    run.__doc__ = stack.__doc__
    return run


DRILLS: dict[str, tuple[str, Callable[..., DrillResult]]] = {
    "failed-shaft": ("starboard shaft stops at 50 s of a 600 s station keep",
                     _either(failed_shaft_stack, failed_shaft)),
    "adv-noise": ("ADV noise 10x spec, R_ADV = 10 vs 100",
                  _either(adv_noise_stack, adv_noise)),
    "dvl-dropout": ("DVL silent for 30 s", _either(dvl_dropout_stack, dvl_dropout)),
    "current-step": ("0.1 m/s current step", _either(current_step_stack, current_step)),
    "leak": ("leak alarm: abort, then the drive-home override", _either(leak_stack, leak)),
    "low-battery": ("battery below the abort threshold", _either(low_battery_stack,
                                                                 low_battery)),
    "adv-garbage": ("1 % of the ADV's bytes corrupted", _either(adv_garbage_stack,
                                                                  adv_garbage)),
    "compass-stuck": ("TCM2 heading frozen while it keeps sending",
                      _either(compass_stuck_stack, compass_stuck)),
    "heading-shortest-turn": ("heading commands across north/south turn the short way; "
                              "gyro-offset sign error doubles the error",
                              heading_shortest_turn),
    "plant-link-loss": ("plant process killed mid-run", plant_link_loss),
    "task-crash": ("the dcc task process dies mid-run", task_crash),
    "task-hang": ("the dcc task stops answering mid-run", task_hang),
}
"""name -> (description, function(seed=...) -> DrillResult)."""
STACK_DRILLS = ("plant-link-loss", "task-crash", "task-hang", "failed-shaft", "adv-noise",
                "current-step", "dvl-dropout", "adv-garbage", "compass-stuck", "leak",
                "low-battery")
BOTH = ("failed-shaft", "adv-noise", "current-step", "dvl-dropout", "adv-garbage",
        "compass-stuck", "leak", "low-battery")
"""Drills with a full-stack (default) and a fallback version (``mode="inprocess"``: the
in-process loop, or device level for adv-garbage and compass-stuck)."""
INPROCESS_DRILLS = ("failed-shaft", "adv-noise", "dvl-dropout", "current-step", "leak",
                    "low-battery")
"""Drills that take ``extra`` faults."""
"""Drills that run the full stack (they take ``mode``: lockstep or realtime)."""
MISSING: dict[str, str] = {}
"""Drills of the issue not implemented, with the reason (printed by the CLI)."""


def names() -> list[str]:
    return list(DRILLS)


def run_drill(name: str, seed: int = 1, **kw: Any) -> DrillResult:
    """Run one drill by name; ValueError naming it if unknown. ``extra`` (in-process drills
    only): more ``--fault`` strings, added to the drill's run and to its reference runs."""
    if name not in DRILLS:
        raise ValueError(f"unknown drill {name!r}; known: {', '.join(DRILLS)}")
    return DRILLS[name][1](seed=seed, **kw)
