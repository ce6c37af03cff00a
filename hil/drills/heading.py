"""heading-shortest-turn: a heading command across north or south turns the short way, and
the sea trials' gyro-offset sign error doubles the heading error (phoenix-facts sec. 8).

Full stack (default, :func:`heading_shortest_turn_stack`; lockstep or realtime): the
``heading-hold`` scenario with a schedule crossing north both ways - plant yaw on the
lateral tunnel thrusters -> truth heading -> TCM2 bytes on a pty (the bridge's
FaultyDevice applies the compass fault) -> compass task -> heading autopilot task (gyro
offset correction, PD on the wrapped error) -> THRUSTER_CMD on CAN -> plant. Measured on
the plant's true heading (recorded from every truth message) and the run's MCAP log.

In-process (``mode="inprocess"``, :func:`heading_shortest_turn`) on its own loop
(:func:`_heading_run`: plant.yaw's rudder model at forward speed, TCM2 emulator bytes through
FaultyDevice and the heading autopilot of firmware_sim.control.heading).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hil.faults import FaultPlan, plan
from hil.seeds import noise_rng

from .core import (
    FALLBACK,
    STACK_MODES,
    Check,
    Drill,
    DrillResult,
    completed,
    either,
    gt,
    hil_run,
    lt,
)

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
    emu = Tcm2Emulator({}, noise_rng(seed))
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


def _gyro_checks(steady: dict[str, float], bias_deg: float, m: dict[str, float]
                 ) -> list[Check]:
    """The gyro-offset checks on the steady true heading errors (deg) of the three cases
    (uncorrected, corrected, sign_error) for a compass bias of ``bias_deg``; the ratio goes
    into ``m``."""
    ratio = steady["sign_error"] / steady["uncorrected"]
    m["sign_error_over_uncorrected"] = ratio
    return [
        gt("fault took effect: |true heading error| uncorrected / bias",
           abs(steady["uncorrected"]) / bias_deg, 0.8),
        lt("correct-sign offset correction: |true heading error|",
           abs(steady["corrected"]), 0.5, "deg"),
        Check("sign error doubles the heading error: ratio to uncorrected in [1.8, 2.2]",
              ratio, bool(1.8 <= ratio <= 2.2)),
    ]


def _turn_checks(t: np.ndarray, psi: np.ndarray, start: float, cmd: float, r_max: float,
                 actuator: str, m: dict[str, float]) -> list[Check]:
    """The two checks of one turn from ``start`` to ``cmd`` (deg) on the true heading
    ``psi`` (deg, unwrapped) at times ``t`` (s from the command): the excursion into the
    long arc (backwards past the start, or on past the command) and the time to within
    :data:`HEADING_TOL_DEG` of the command against the long way at the steady rate
    ``r_max`` (deg/s, full ``actuator``). Adds its numbers to ``m``."""
    d = -float(_true_error_deg(start, cmd))  # the short arc, signed
    prog = math.copysign(1.0, d) * (psi - psi[0]) if psi.size else np.full(1, math.nan)
    long_arc = float(max(0.0, -prog.min(), prog.max() - abs(d)))  # NaN: no truth
    inside = np.abs(_true_error_deg(psi, cmd)) <= HEADING_TOL_DEG
    t_reach = float(t[np.argmax(inside)]) if inside.any() else math.nan
    t_long = (360.0 - abs(d)) / r_max
    tag = f"{start:g}->{cmd:g}"
    m[f"long_arc_excursion_deg_{tag}"] = long_arc
    m[f"t_reach_s_{tag}"] = t_reach
    m[f"t_reach_over_short_slew_{tag}"] = t_reach / (abs(d) / r_max)
    return [lt(f"{tag}: excursion into the long arc", long_arc, HEADING_TOL_DEG, "deg"),
            Check(f"{tag}: within {HEADING_TOL_DEG:g} deg sooner than the long way at full "
                  f"{actuator} ({t_long:.0f} s)", t_reach,
                  bool(math.isfinite(t_reach) and t_reach < t_long), "s")]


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
        checks += _turn_checks(t, psi, start, cmd, r_max, "rudder", m)
    fp = plan(cli=[f"wrong:target=compass,bias={bias_deg:g}"])
    steady = {}
    for case, offset, sign in (("uncorrected", 0.0, -1), ("corrected", bias_deg, -1),
                               ("sign_error", bias_deg, 1)):
        t, psi, _ = _heading_run(seed, 80.0, 90.0, run_s, fp, offset, sign)
        steady[case] = float(np.mean(_true_error_deg(psi[t >= run_s - 10.0], 90.0)))
        m[f"steady_error_deg_{case}"] = steady[case]
    checks += _gyro_checks(steady, bias_deg, m)
    return DrillResult("heading-shortest-turn", FALLBACK, checks, fp.as_list(), [],
                       f"plant.yaw (Nomoto K={k:.2f} 1/s, T={tc:.2f} s at "
                       f"{yaw.SPEED_MPS:.2f} m/s) -> TCM2 bytes -> FaultyDevice -> "
                       f"Tcm2Decoder -> firmware_sim.control.heading; yaw rate from the "
                       f"plant truth (ideal rate gyro)", m)



# ---------------------------------------------------------------- full stack

STACK_TURNS = ((0.0, 350.0), (5.0, 10.0), (25.0, 350.0))
"""(t_s, heading deg) schedule of the full-stack turn run: hold 350, across north to
starboard at 5 s, back across north to port at 25 s (the vehicle starts at 350)."""
STACK_TURN_S = 45.0
GYRO_RUN_S, GYRO_WINDOW_S = 25.0, 10.0
"""Gyro-offset runs: hold 350 for 25 s; steady error = mean true error over the last 10 s
(the biased start settles within ~10 s)."""
SCENARIO = "heading-hold"


def schedule_overrides(schedule: tuple[tuple[float, float], ...]) -> dict[str, Any]:
    """Scenario overrides flying ``schedule`` ((t s, heading deg), ...) on heading-hold,
    the vehicle starting at its first heading (lists travel to the plant as TOML)."""
    return {"heading.schedule_t_s": [float(t) for t, _ in schedule],
            "heading.schedule_deg": [float(h) for _, h in schedule],
            "vehicle.heading_deg": float(schedule[0][1])}


def _stack_run(seed: int, schedule: tuple[tuple[float, float], ...], duration_s: float,
               mode: str, faults: tuple[str, ...] = (),
               overrides: dict[str, Any] | None = None):
    """One full-stack run of heading-hold flying ``schedule``; returns (summary, t s, true
    heading deg unwrapped, log) - the log read while the run's folder exists."""
    from firmware_sim.logger import read_log

    ov = {**schedule_overrides(schedule), **(overrides or {})}
    with hil_run(seed, duration_s, mode=mode, overrides=ov, faults=faults,
                 settle_s=min(5.0, 0.5 * duration_s), scenario=SCENARIO) as (summary, run, _):
        log_path = run.stack.log_path
        log = read_log(log_path) if log_path and log_path.exists() else None
    steps = sorted(run.series.heading)
    th = np.array([run.series.heading[k] for k in steps], float).reshape(-1, 2)
    t = th[:, 0] - (th[0, 0] if mode == "realtime" and len(th) else 0.0)
    psi = np.degrees(np.unwrap(np.radians(th[:, 1])))
    return summary, t, psi, log


def _log_values(log: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    rows = [r[name] for r in (log.ticks if log is not None else []) if name in r]
    return (np.array([r["time"] for r in rows], float),
            np.array([r["value"] for r in rows], float))


def heading_shortest_turn_stack(seed: int = 1, mode: str = "lockstep", bias_deg: float = 5.0,
                                parts: tuple[str, ...] = ("turn", "gyro"),
                                overrides: dict[str, Any] | None = None,
                                turn_s: float = STACK_TURN_S, gyro_s: float = GYRO_RUN_S
                                ) -> DrillResult:
    """heading-shortest-turn through the full stack (module docstring).

    ``turn``: the schedule :data:`STACK_TURNS` (350 -> 10 at 5 s, 10 -> 350 at 25 s); per
    turn the true heading's excursion into the long arc stays below 2 deg and it comes
    within 2 deg of the command sooner than the 340 deg long way could be flown at the
    thrusters' full-moment steady rate (plant.yaw: 23.4 deg/s); the firmware's wrapped
    error at the command is the short arc (+/-20 deg) and the thrusters worked (|V| > 1).
    ``gyro``: hold 350 with the compass fault ``wrong:target=compass,bias=<bias_deg>``
    (the gyro reads true + bias), three runs: no correction (true error -bias), the correct
    correction (~0) and the sign error (-2 bias). ``overrides``: scenario keys for every
    run (e.g. ``heading.autopilot``). ``turn_s``, ``gyro_s``: the runs' lengths (s; a turn
    run cut short leaves its later turns without truth: those checks fail)."""
    from plant import yaw

    p = yaw.thrusters()
    r_max = math.degrees(yaw.thruster_steady_rate(p, p.max_moment_n_m()))
    m: dict[str, float] = {"max_rate_deg_s": r_max}
    checks: list[Check] = []
    faults: list[dict[str, Any]] = []
    events: list[dict[str, Any]] = []
    if "turn" in parts:
        summary, t, psi, log = _stack_run(seed, STACK_TURNS, turn_s, mode,
                                          overrides=overrides)
        events += summary.get("safety_events", [])
        checks.append(completed(summary, turn_s))
        te, err = _log_values(log, "heading_error_deg")
        tv, volts = _log_values(log, "thruster_voltage")
        bounds = [tc for tc, _ in STACK_TURNS[1:]] + [max(turn_s, STACK_TURN_S)]
        for (tc, cmd), t_end, (_, start) in zip(STACK_TURNS[1:], bounds[1:],
                                                STACK_TURNS[:-1], strict=True):
            seg = (t >= tc - 1e-9) & (t < t_end - 1e-9)
            checks += _turn_checks(t[seg] - tc, psi[seg], start, cmd, r_max,
                                   "thrust", m)
            tag = f"{start:g}->{cmd:g}"
            e0 = err[np.argmin(np.abs(te - tc))] if te.size else math.nan
            short = -float(_true_error_deg(start, cmd))
            m[f"firmware_error_at_command_deg_{tag}"] = float(e0)
            checks.append(Check(f"{tag}: firmware's error at the command is the short "
                                f"arc {short:+g} deg (+/-2)", float(e0),
                                bool(abs(e0 - short) <= 2.0), "deg"))
        in_turn = (tv >= STACK_TURNS[1][0]) & (tv < STACK_TURNS[1][0] + 5.0)
        peak = float(np.max(np.abs(volts[in_turn]))) if in_turn.any() else 0.0
        m["thruster_peak_v_first_turn"] = peak
        checks.append(gt("fault took effect: the thrusters turned the vehicle, peak |V| "
                         "in the first 5 s of the turn", peak, 1.0, "V"))
    if "gyro" in parts:
        spec = f"wrong:target=compass,bias={bias_deg:g}"
        faults = plan(cli=[spec]).as_list()
        steady = {}
        for case, offset, sign in (("uncorrected", 0.0, -1), ("corrected", bias_deg, -1),
                                   ("sign_error", bias_deg, 1)):
            ov = {**(overrides or {}), "heading.offset_deg": offset,
                  "heading.offset_sign": sign}
            summary, t, psi, _ = _stack_run(seed, ((0.0, 350.0),), gyro_s, mode,
                                            (spec,), ov)
            events += summary.get("safety_events", [])
            checks.append(completed(summary, gyro_s))
            win = t >= gyro_s - GYRO_WINDOW_S - 1e-9
            steady[case] = float(np.mean(_true_error_deg(psi[win], 350.0)))
            m[f"steady_error_deg_{case}"] = steady[case]
        checks += _gyro_checks(steady, bias_deg, m)
    return DrillResult("heading-shortest-turn", mode, checks, faults, events,
                       f"plant yaw on the lateral tunnel thrusters (hover, {r_max:.1f} deg/s "
                       f"at full moment) -> TCM2 bytes -> compass task -> heading task (PD "
                       f"on the wrapped error) -> THRUSTER_CMD -> plant", m)


ORDER = 20
"""Position of these drills in the registry (hil.drills)."""
DRILLS = {
    "heading-shortest-turn": Drill(
        "heading commands across north/south turn the short way; gyro-offset sign error "
        "doubles the error", either(heading_shortest_turn_stack, heading_shortest_turn),
        (*STACK_MODES, "inprocess")),
}
