"""The open-loop identification input of chapter IV.D.1 and its in-process flight.

Input design: "by selecting a square wave of various periods the control input was designed
that contained the desired frequency components" - content 0.02-0.35 Hz, dominant
0.05-0.08 Hz (12.5-20 s periods), so that the estimates are weighted in the band of the
surge disturbance (4-40 s). Here: segments of ``cycles[i]`` square-wave cycles of period
``periods_s[i]`` (rev/s, ahead then astern), cycle amplitudes ``amplitude_rps`` times
``levels`` in turn (several operating points: the steady (voltage, speed) pairs of several
levels are what the per-shaft cubic voltage map is fitted to, and they separate beta from
gamma). Heading and depth are held (the surge model has neither; the HIL plant keeps
``vehicle.heading_deg`` and ``vehicle.depth_m``). The schedule repeats if the run is longer.

:func:`band_fractions` states the design's spectrum: the fraction of the input's power
(periodogram of n, mean removed) in 0.02-0.35 Hz and in 0.05-0.08 Hz, and the peak.

:func:`fly` flies it in-process (:func:`hil.study.simulate` with the ``open-loop``
controller) and returns what the vehicle's own sensors saw - the study's simulated ADV
(u_r, 6 Hz) and DVL (u_g, 2 Hz) replayed over the recorded truth with the run's sensor
generator (:class:`hil.study.sensors.SimulatedSensors`), the commanded n, the shaft speeds
and (``propulsion = "motor"``) the shaft voltages of the firmware's cubic maps - as the
columns :mod:`hil.ident_data` reads (:data:`CSV_COLUMNS`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

CSV_COLUMNS = ("time", "n_cmd", "shaft_port", "shaft_stbd", "volt_port", "volt_stbd",
               "adv_u_r", "adv_t", "dvl_u_g", "dvl_t", "true_u_r")
"""Columns of an in-process flight (units: s, rev/s, rev/s, rev/s, V, V, m/s, s, m/s, s,
m/s). ``adv_u_r`` / ``dvl_u_g`` are empty where the sensor delivered no new sample in the
tick; ``*_t`` is the sample's instant; ``true_u_r`` the plant truth (not used by identify).
The shaft and voltage columns are empty for ``propulsion = "ideal"`` (shafts = command)."""

BAND = (0.02, 0.35)
DOMINANT = (0.05, 0.08)


@dataclass(frozen=True)
class InputDesign:
    """Square-wave segments (module doc); amplitudes rev/s, periods s."""

    amplitude_rps: float
    periods_s: tuple[float, ...]
    cycles: tuple[int, ...]
    levels: tuple[float, ...]

    @property
    def duration_s(self) -> float:
        return float(sum(p * c for p, c in zip(self.periods_s, self.cycles, strict=True)))

    def schedule(self, dt: float, n_ticks: int | None = None) -> np.ndarray:
        """n (rev/s) held over each tick of ``dt`` s; one design, or ``n_ticks`` (cyclic)."""
        out, j = [], 0
        for period, cycles in zip(self.periods_s, self.cycles, strict=True):
            ticks = int(round(period / dt))
            half = ticks // 2
            for _ in range(cycles):
                a = self.amplitude_rps * self.levels[j % len(self.levels)]
                out += [a] * half + [-a] * (ticks - half)
                j += 1
        one = np.asarray(out, float)
        if n_ticks is None:
            return one
        return np.resize(one, n_ticks)


def design_from_spec(spec, control_rate_hz: float) -> InputDesign:
    """The :class:`InputDesign` of a scenario's ``controller.excite``; ValueError naming
    the field when it is not a usable design."""
    w = "controller.excite"
    if not (spec.amplitude_rps > 0 and math.isfinite(spec.amplitude_rps)):
        raise ValueError(f"{w}.amplitude_rps: must be > 0, got {spec.amplitude_rps!r}")
    if not spec.periods_s or len(spec.periods_s) != len(spec.cycles):
        raise ValueError(f"{w}.periods_s and {w}.cycles: need equal, non-empty lists "
                         f"(got {len(spec.periods_s)} and {len(spec.cycles)})")
    dt = 1.0 / control_rate_hz
    for i, p in enumerate(spec.periods_s):
        if not p >= 2 * dt:
            raise ValueError(f"{w}.periods_s[{i}]: {p!r} s is shorter than two ticks")
    for i, c in enumerate(spec.cycles):
        if c < 1 or c != int(c):
            raise ValueError(f"{w}.cycles[{i}]: must be a positive integer, got {c!r}")
    if not spec.levels or any(not (0 < lv <= 1) for lv in spec.levels):
        raise ValueError(f"{w}.levels: each level must lie in (0, 1], got {spec.levels!r}")
    return InputDesign(float(spec.amplitude_rps), tuple(map(float, spec.periods_s)),
                       tuple(int(c) for c in spec.cycles), tuple(map(float, spec.levels)))


def spectrum(n: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(f Hz, one-sided periodogram of n - mean (rev^2/s^2/Hz))."""
    from scipy.signal import periodogram

    return periodogram(np.asarray(n, float), fs=1.0 / dt, detrend="constant")


def band_fractions(n: np.ndarray, dt: float) -> dict[str, float]:
    """Fractions of the input's power in :data:`BAND` and :data:`DOMINANT`, the peak
    frequency (Hz), of n and of n|n| (the text: "makes no difference")."""
    out: dict[str, float] = {}
    for key, x in (("n", n), ("n_abs_n", n * np.abs(n))):
        f, p = spectrum(x, dt)
        total = float(np.sum(p[1:]))
        for name, (lo, hi) in (("band", BAND), ("dominant", DOMINANT)):
            sel = (f >= lo) & (f <= hi)
            out[f"{key}_{name}_fraction"] = float(np.sum(p[sel]) / total)
        out[f"{key}_peak_hz"] = float(f[1:][np.argmax(p[1:])])
    return out


class OpenLoopStudy:
    """Study controller adapter (:func:`hil.study.make_controller`): the design's n at
    each tick, the same for every run of the batch; measurements ignored. Nothing clips
    the schedule, so ``demand`` (the command before any clip) is ``out`` itself."""

    estimates = None

    def __init__(self, s, batch: int) -> None:
        dt = 1.0 / s.run.control_rate_hz
        n_ticks = int(round(s.run.duration_s / dt))
        self.n = design_from_spec(s.controller.excite, s.run.control_rate_hz).schedule(
            dt, n_ticks)
        self.out = np.zeros(batch)
        self.demand = self.out
        self.k = 0

    def step(self, truth, meas) -> np.ndarray:
        self.out[:] = self.n[min(self.k, self.n.size - 1)]
        self.k += 1
        return self.out


def firmware_params(s) -> dict:
    """OpenLoopTask parameters (firmware_sim.tasks.open_loop): the schedule, one value per
    tick (the dissertation's "input file")."""
    dt = 1.0 / s.run.control_rate_hz
    n_ticks = int(round(s.run.duration_s / dt))
    sched = design_from_spec(s.controller.excite, s.run.control_rate_hz).schedule(dt, n_ticks)
    return {"schedule_rps": [float(x) for x in sched]}


def fly(s) -> dict[str, np.ndarray]:
    """Fly ``s`` (controller ``open-loop``) in-process; the :data:`CSV_COLUMNS` arrays."""
    from hil.study import sensor_rngs, simulate
    from hil.study.plant import MotorPlant, make_plant
    from hil.study.sensors import SimulatedSensors

    if s.controller.name != "open-loop":
        raise ValueError(f"controller.name: excite flies the open-loop input; scenario "
                         f"{s.name!r} has {s.controller.name!r}")
    res = simulate(s)
    dt = 1.0 / s.run.control_rate_hz
    n_ticks = res.t.size
    sensors = SimulatedSensors(s.sensors, dt, n_ticks, sensor_rngs([s.run.seed]))
    cols = {c: np.full(n_ticks, np.nan) for c in CSV_COLUMNS}
    cols["time"] = res.t
    cols["n_cmd"] = res.n_cmd[0]
    cols["true_u_r"] = res.u_r[0]
    plant = make_plant(s)
    if isinstance(plant, MotorPlant):  # shaft states at the ticks (ideal: the command itself)
        cols["shaft_port"], cols["shaft_stbd"] = res.shafts[0, :, 0], res.shafts[0, :, 1]
        v = plant.voltages(res.n_cmd[0])
        cols["volt_port"], cols["volt_stbd"] = v[:, 0], v[:, 1]
    prev = None
    for k in range(n_ticks):
        now = {"x": res.x[:, k], "u_r": res.u_r[:, k], "u_g": res.u_g[:, k]}
        meas = sensors.measure(k, prev or now, now)
        for ch, col in (("u_r", "adv"), ("u_g", "dvl")):
            if ch in meas:
                cols[f"{col}_{'u_r' if ch == 'u_r' else 'u_g'}"][k] = float(meas[ch][0])
                frac = sensors.sched.frac[ch][k]
                cols[f"{col}_t"][k] = (k - 1 + frac) * dt if k > 0 else 0.0
        prev = now
    return cols


def write_csv(cols: dict[str, np.ndarray], path: Path) -> None:
    """The flight as CSV (header :data:`CSV_COLUMNS`, empty cells for no sample)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        for row in zip(*(cols[c] for c in CSV_COLUMNS), strict=True):
            w.writerow(["" if not math.isfinite(x) else repr(float(x)) for x in row])


def plot_spectrum(n: np.ndarray, dt: float, path: Path) -> None:
    """PNG: the input time series (first 400 s) and its spectrum with the design bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f, p = spectrum(n, dt)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6))
    t = np.arange(n.size) * dt
    sel = t <= 400
    a1.step(t[sel], n[sel], where="post")
    a1.set_xlabel("time (s)")
    a1.set_ylabel("propeller speed n (rev/s)")
    a1.set_title("open-loop identification input (cf. Fig. 4.1)")
    a2.semilogy(f[1:], p[1:])
    for (lo, hi), c in ((BAND, "0.9"), (DOMINANT, "0.75")):
        a2.axvspan(lo, hi, color=c, zorder=0)
    a2.set_xlim(0, 1.0)
    a2.set_xlabel("frequency (Hz)")
    a2.set_ylabel("PSD of n (rev^2/s^2/Hz)")
    a2.set_title("frequency content (cf. Fig. 4.2): bands 0.02-0.35 Hz, 0.05-0.08 Hz")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
