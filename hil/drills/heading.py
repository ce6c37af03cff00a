"""heading-shortest-turn: a heading command across north or south turns the short way, and
the sea trials' gyro-offset sign error doubles the heading error (phoenix-facts sec. 8).

In-process on its own loop (:func:`_heading_run`: plant.yaw, TCM2 emulator bytes through
FaultyDevice and the heading autopilot of firmware_sim.control.heading).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hil.faults import FaultPlan, plan

from .core import FALLBACK, Check, Drill, DrillResult, gt, lt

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
        checks.append(lt(f"{tag}: excursion into the long arc", long_arc, HEADING_TOL_DEG,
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
        gt("fault took effect: |true heading error| uncorrected / bias",
            abs(steady["uncorrected"]) / bias_deg, 0.8),
        lt("correct-sign offset correction: |true heading error|",
            abs(steady["corrected"]), 0.5, "deg"),
        Check("sign error doubles the heading error: ratio to uncorrected in [1.8, 2.2]",
              ratio, bool(1.8 <= ratio <= 2.2)),
    ]
    return DrillResult("heading-shortest-turn", FALLBACK, checks, fp.as_list(), [],
                       f"plant.yaw (Nomoto K={k:.2f} 1/s, T={tc:.2f} s at "
                       f"{yaw.SPEED_MPS:.2f} m/s) -> TCM2 bytes -> FaultyDevice -> "
                       f"Tcm2Decoder -> firmware_sim.control.heading; yaw rate from the "
                       f"plant truth (ideal rate gyro)", m)



ORDER = 20
"""Position of these drills in the registry (hil.drills)."""
DRILLS = {
    "heading-shortest-turn": Drill(
        "heading commands across north/south turn the short way; gyro-offset sign error "
        "doubles the error", heading_shortest_turn, ("inprocess",)),
}
