"""The in-process fallbacks: fault drills on the study loop and at device level.

* ``in-process (fallback)`` - :func:`simulate_faulted`: the study's closed loop
  (:mod:`hil.study`: seaway, simulated asynchronous sensors, the DCC's EKF + SMC, the
  plant adapters of :mod:`hil.study.plant`) with the physical faults applied through
  :mod:`plant.faults`, the sensor-channel faults on the simulated measurements and the
  safety monitor (:class:`firmware_sim.safety.SafetyMonitor`) in the loop: it drops
  degraded channels from the EKF, and its thrust verdict gates the law's command through
  the firmware's own gate (:func:`firmware_sim.safety.gate_thrust`, the one the motor task
  applies), so the recorded command during an abort is what the firmware sent, not a
  zero the harness wrote. It has no bytes, no
  compass and no processes, so it serves the plant + controller drills only; ``extra``
  faults (CLI ``--fault``) run here.
* ``device`` - adv-garbage and compass-stuck without the closed loop: real emulator bytes
  through :class:`drivers.fault_injection.FaultyDevice`, the real decoder and the safety
  monitor.

The full-stack versions of the same drills are in :mod:`hil.drills.stack`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hil.faults import FaultPlan, plan
from hil.scenario import Scenario
from hil.seeds import noise_rng
from hil.study import LoopHooks

from .core import FAILED_SHAFT_AT_S, FALLBACK, Check, DrillResult, gt, lt

CHANNEL_OF_TARGET = {"dvl": "u_g", "adv": "u_r"}
"""Simulated-sensor channel of each instrument target (hil.study.sensors)."""
INPROCESS_SENSOR_KINDS = ("off", "intermittent", "slow", "stuck", "wrong", "adv_noise",
                          "dvl_bottom_lock_lost")
INPROCESS_PLANT_KINDS = ("shaft_stopped", "shaft_freewheel", "thrust_loss", "current_step",
                         "buoyancy_change", "leak", "low_battery")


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
        """:func:`hil.study.metrics.summary` over t0 <= t < t1 (default: after run.settle_s)."""
        from hil.study import metrics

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
    study simulates (DVL, ADV, battery); no compass, depth cell, motor status or command
    field there (the loop's controller is called every tick)."""
    from firmware_sim.safety import PHOENIX_CHANNELS, SafetyPolicy

    keep = ("dvl", "adv", "battery_sensor")
    return SafetyPolicy(channels=tuple(c for c in PHOENIX_CHANNELS if c.name in keep),
                        motor_counter=None, command_field=None)


class _FaultHooks(LoopHooks):
    """The drills' changes to :func:`hil.study.simulate`'s loop (a
    :class:`hil.study.LoopHooks`): the faulted disturbance, the sensor faults, one safety
    monitor per run withholding degraded channels from the EKF, the law's command gated by
    the monitor's thrust verdict through :func:`firmware_sim.safety.gate_thrust` and the
    plant stepped with the physical faults in force. Records per tick the
    channels fused and the safety mode."""

    def __init__(self, s: Scenario, faults: FaultPlan, override_at: float | None) -> None:
        self.s, self.faults, self.override_at = s, faults, override_at

    def begin(self, seeds: np.ndarray, n_ticks: int, plant: Any, ctrl: Any, sensors: Any
              ) -> None:
        from firmware_sim.safety import SafetyMonitor

        batch = len(seeds)
        self.ctrl = ctrl
        self.sf = _SensorFaults(self.faults, seeds, sensors)
        self.monitors = [SafetyMonitor(_policy(self.s)) for _ in range(batch)]
        self.seq = {"dvl_vel_body": np.zeros(batch, int), "adv_vel_body": np.zeros(batch, int)}
        self.last: list[dict[str, Any]] = [{} for _ in range(batch)]
        self.fused = {c: np.zeros((batch, n_ticks), bool) for c in ("u_g", "u_r")}
        self.mode = np.zeros((batch, n_ticks), int)
        self.thrust_ok = np.ones(batch, bool)

    def disturbance(self, grid: Any) -> Callable[[float], tuple]:
        from plant import faults as pf

        return pf.disturbance(grid, self.faults)

    def measurements(self, k: int, t: float, meas: dict[str, np.ndarray]
                     ) -> dict[str, np.ndarray]:
        """Sensor faults -> safety monitors (degraded channels withheld)."""
        from firmware_sim.bus import Sample
        from plant import faults as pf

        meas, valid = self.sf.apply(t, meas)
        self.mods = mods = pf.at(t, self.faults)
        batch = len(self.monitors)
        use = np.ones((batch, 2), bool)
        thrust_ok = np.ones(batch, bool)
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
            thrust_ok[b] = out.thrust_ok
            self.mode[b, k] = out.mode
        self.thrust_ok = thrust_ok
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
        """The firmware's output: the law's command through the safety gate with the
        monitor's verdict of this tick; the EKF is told the command actually applied."""
        from firmware_sim.safety import gate_thrust

        out = gate_thrust(n, self.thrust_ok)
        self.ctrl.out[:] = out  # the EKF predicts with the command actually applied
        return out

    def plant_step(self, plant: Any, state: np.ndarray, n: np.ndarray, t: float, dt: float,
                   dist: Callable[[float], tuple]) -> np.ndarray:
        """One tick with the physical faults of this tick (:func:`plant.faults.at`)."""
        return plant.faulted_step(state, n, t, dt, dist, self.mods)


def simulate_faulted(s: Scenario, faults: FaultPlan, seeds: Sequence[int] | None = None,
                     gains: dict[str, Sequence[float]] | None = None,
                     override_at: float | None = None, ekf: str = "batch") -> FaultRun:
    """:func:`hil.study.simulate` (same sea, sensors, controller and plant adapters per
    seed) with ``faults`` and the safety monitor in its loop (:class:`_FaultHooks`).

    Per tick: truth -> simulated measurements -> sensor faults -> safety monitor (one per
    run; degraded channels are withheld from the EKF) -> DCC -> the firmware's safety gate
    (zero thrust while the monitor says abort; the EKF is told the applied command) ->
    plant step with the physical faults of :func:`plant.faults.at` and the faulted disturbance.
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


def _events(run: FaultRun, b: int = 0) -> list[dict[str, Any]]:
    return [e.as_dict() for e in run.events[b]]


def _scenario(seed: int, name: str = "station-keep", **overrides: Any) -> Scenario:
    from hil.scenario import load

    s = load(name)
    s = replace(s, run=replace(s.run, seed=int(seed)))
    return s.with_overrides(overrides) if overrides else s


def failed_shaft(seed: int = 1, duration_s: float = 600.0,
                 extra: Sequence[str] = (), scenario: str = "harbor") -> DrillResult:
    """22 Apr 1999 run 3: the starboard shaft stops 50 s into a 10 min station keep (of
    ``scenario``; default ``harbor``, the harbour sea fitted to this run, hil.harbour)."""
    s = _scenario(seed, scenario, **{"run.duration_s": duration_s})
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
        lt("position std (after settle)", 100 * m["position_std_m"], 15.0, "cm"),
        lt("max |X| after the failure", m["excursion_m"], 1.0, "m"),
        lt("DRR", m["drr"], 0.8),
        Check("stable (no divergence, finite statistics)", float(one.diverged[0]),
              bool(not one.diverged[0] and np.isfinite(m["drr"]))),
        lt("fault took effect: max |n_stbd| from 52 s / healthy run's", stbd / stbd0, 0.01),
        gt("controller compensates: mean n (trim vs current) one shaft / both", work, 1.3),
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
        lt("sigma_n/n_max R_ADV=100 / R_ADV=10", rpm100 / rpm10, 1.0),
        lt("tick-to-tick std(dn) R_ADV=100 / R_ADV=10", dn100 / dn10, 1.0),
        lt("|pos std R10 - R100| / pos std R100", 100 * rel, 30.0, "%"),
        gt("fault took effect: std(dn) at R_ADV=10, 10x noise / vendor noise",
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
        lt("position std during the dropout", 100 * m["position_std_m_window"], 15.0, "cm"),
        lt("max |X| during and after", m["excursion_m"], 1.0, "m"),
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
        lt("max |X| after the step", m["excursion_m"], 1.0, "m"),
        Check("stable (no divergence)", float(run.diverged[0]), not bool(run.diverged[0])),
        gt("fault took effect: mean n change (more thrust ahead)", trim, 0.2, "rev/s"),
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
        lt("firmware command during the abort (safety gate out): max |n|",
           m["max_abs_n_during_abort"], 1e-9, "rev/s"),
        gt("fault took effect: drift while aborted", m["drift_during_abort_m"], 0.5, "m"),
        Check("override -> drive home", m["drive_home_at_s"],
              bool(home) and home[0].t == override_s, "s"),
        lt("drive home works: mean |X| over the last 30 s", 100 * m["final_error_m"],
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
        lt("firmware command after the abort (safety gate out): max |n|",
           m["max_abs_n_after_abort"], 1e-9, "rev/s"),
        gt("fault took effect: drift after the abort", m["drift_after_abort_m"], 0.5, "m"),
    ]
    return DrillResult("low-battery", FALLBACK, checks, fp.as_list(), _events(run), "", m)


# ---------------------------------------------------------------- device level


def adv_garbage(seed: int = 1, start_s: float = 20.0, duration_s: float = 60.0,
                rate: float = 0.01) -> DrillResult:
    """1 % of the ADV's bytes corrupted: the checksum rejects the bad frames, no corrupt
    value reaches the bus, and the channel stays fresh for the safety monitor."""
    from drivers import adv
    from drivers.adv_device import AdvEmulator
    from drivers.device import poll_stream
    from drivers.fault_injection import FaultyDevice
    from drivers.truth import InstrumentTruth
    from firmware_sim.bus import Sample
    from firmware_sim.safety import PHOENIX_CHANNELS, SafetyMonitor, SafetyPolicy

    fp = plan(cli=[f"garbage:target=adv,start_s={start_s:g},duration_s={duration_s:g},"
                   f"rate={rate:g}"])
    emu = AdvEmulator({}, noise_rng(seed))
    dev = FaultyDevice(emu, fp, fp.rng_for("adv", seed))

    def water(t: float) -> tuple[float, float, float]:
        return (0.2 + 0.15 * math.sin(2 * math.pi * t / 8.0), 0.0, 0.0)

    stream = poll_stream(dev, lambda t: InstrumentTruth(t, water_velocity_body=water(t)),
                         start_s + duration_s + 10.0)
    dec = adv.AdvDecoder(emu.velocity_scale)
    mon = SafetyMonitor(SafetyPolicy(channels=tuple(c for c in PHOENIX_CHANNELS
                                                    if c.name == "adv"), motor_counter=None,
                                     command_field=None))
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
        gt("fault took effect: frames rejected by the checksum", m["frames_bad"], 0),
        lt("accepted frames: max |decoded - truth| in noise sigmas", m["max_error_sigma"],
            8.0),
        gt("good frames inside the fault window", m["good_frames_in_window_pct"], 50.0, "%"),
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
    from drivers.device import poll_stream
    from drivers.fault_injection import FaultyDevice
    from drivers.tcm2_device import Tcm2Emulator
    from drivers.truth import InstrumentTruth
    from firmware_sim.bus import Sample
    from firmware_sim.safety import PHOENIX_CHANNELS, SafetyMonitor, SafetyPolicy

    fp = plan(cli=[f"stuck:target=compass,start_s={start_s:g},duration_s={duration_s:g}"])
    emu = Tcm2Emulator({}, noise_rng(seed))
    dev = FaultyDevice(emu, fp, fp.rng_for("compass", seed))
    stream = poll_stream(dev, lambda t: InstrumentTruth(t, heading_deg=0.5), start_s +
                         duration_s + 20.0)
    ch = next(c for c in PHOENIX_CHANNELS if c.name == "compass")
    mon = SafetyMonitor(SafetyPolicy(channels=(ch,), motor_counter=None, command_field=None))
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

