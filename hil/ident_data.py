"""Identification data from a run's MCAP log or a CSV: input, velocity samples, voltages.

Everything ends on the control tick grid t_k = t_0 + k T (T from the tick times):

* input over tick k (rev/s): from the shaft speeds when the source has them - each shaft's
  speed is the motor status at the tick instant (HIL: ``shaft_speed_rps``, the MOTOR_STATUS
  echo; in-process motor plant: the shaft state), so the speed over (t_k, t_{k+1}] runs
  between the readings at t_k and t_{k+1}: along the motors' first-order lag when the
  shaft voltages are known (the lag estimated from the record, :func:`shaft_lag`), else
  taken as their mean - else the commanded ``n_cmd`` (held over the tick). n2 = mean over
  shafts of n_i|n_i|, n1 = mean of |n_i| (:mod:`firmware_sim.control.ident`).
* velocity channels (m/s) with their sample instants in ticks: ``adv`` = u_r from the ADV
  (log: minus ``adv_vel_body[0]``, one sample per new write; CSV ``adv_u_r``/``adv_t``),
  ``dvl`` = u_g from the DVL bottom track (log: ``dvl_vel_body[0]`` with ``dvl_valid``;
  CSV ``dvl_u_g``/``dvl_t``). In still water without current u_g = u_r.
* per-shaft (voltage, speed) pairs at ticks where the voltage has been constant for
  :data:`STEADY_TICKS` ticks (the shaft has settled on its motor lag).

Bad input raises :class:`DataError` naming the file and the missing or bad channel.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from firmware_sim.control.ident import Channel

STEADY_TICKS = 8
"""Ticks (1 s at 8 Hz, five motor time constants) a voltage must have held for its
(voltage, speed) pair to count as steady."""


class DataError(ValueError):
    """Unusable identification data; the message names what is missing."""


@dataclass
class IdentData:
    source: str
    T: float
    t: np.ndarray
    n2: np.ndarray
    n1: np.ndarray
    input_source: str
    channels: dict[str, Channel]
    volts: np.ndarray | None = None
    shafts: np.ndarray | None = None
    truth_u_r: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    def steady_pairs(self) -> dict[str, tuple[np.ndarray, np.ndarray]] | None:
        """{"port": (V, n), "stbd": (V, n)} at steady ticks, or None without voltages."""
        if self.volts is None or self.shafts is None:
            return None
        v = self.volts
        same = np.ones(v.shape[0], bool)
        for j in range(1, STEADY_TICKS + 1):
            same[j:] &= np.all(v[j:] == v[:-j], axis=1)
        same[:STEADY_TICKS] = False
        return {name: (v[same, i], self.shafts[same, i])
                for i, name in enumerate(("port", "stbd"))}


def shaft_lag(shafts: np.ndarray, volts: np.ndarray) -> float | None:
    """Per-tick decay ratio rho = exp(-T/tau_m) of the shafts' first-order lag, from the
    readings after each voltage change: d_j = s[a+j] - s[end of the constant-voltage
    segment], rho = sum d_j d_{j+1} / sum d_j^2 over j < 6, pooled over both shafts.
    None without usable steps (fewer than 4 segments or rho outside (0, 0.95))."""
    num = den = 0.0
    segs = 0
    for i in range(shafts.shape[1]):
        v = volts[:, i]
        change = np.flatnonzero(v[1:] != v[:-1]) + 1
        bounds = list(change) + [v.size]
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            if b - a < 2 * STEADY_TICKS:
                continue
            d = shafts[a:a + 7, i] - shafts[b - 1, i]
            num += float(d[:-1] @ d[1:])
            den += float(d[:-1] @ d[:-1])
            segs += 1
    if segs < 4 or den == 0:
        return None
    rho = num / den
    return rho if 0.0 < rho < 0.95 else None


_GL_X, _GL_W = np.polynomial.legendre.leggauss(5)


def _inputs(n_cmd: np.ndarray, shafts: np.ndarray | None, volts: np.ndarray | None = None,
            ) -> tuple[np.ndarray, np.ndarray, str]:
    """(n2, n1, description) over each tick (module doc). With voltages the shaft path
    inside a tick is the first-order lag between the readings at its ends
    (:func:`shaft_lag`), averaged by 5-point Gauss-Legendre; else the mean of the two
    readings."""
    if shafts is None:
        return n_cmd * np.abs(n_cmd), np.abs(n_cmd), "commanded n (n_cmd, held over each tick)"
    rho = shaft_lag(shafts, volts) if volts is not None else None
    if rho is None:
        mid = shafts.copy()
        mid[:-1] = 0.5 * (shafts[:-1] + shafts[1:])
        return (np.mean(mid * np.abs(mid), axis=1), np.mean(np.abs(mid), axis=1),
                "measured shaft speeds (mean of the readings at both ends of each tick)")
    s0, s1 = shafts[:-1], shafts[1:]
    s_inf = (s1 - rho * s0) / (1.0 - rho)
    frac = 0.5 * (_GL_X + 1.0)  # quadrature instants as fractions of the tick
    path = s_inf[..., None] + (s0 - s_inf)[..., None] * rho ** frac  # (N-1, 2, 5)
    w = 0.5 * _GL_W
    n2 = np.mean(np.sum(w * path * np.abs(path), axis=-1), axis=1)
    n1 = np.mean(np.sum(w * np.abs(path), axis=-1), axis=1)
    last = shafts[-1]
    n2 = np.append(n2, np.mean(last * np.abs(last)))
    n1 = np.append(n1, np.mean(np.abs(last)))
    tau_m = -1.0 / np.log(rho)
    return n2, n1, (f"measured shaft speeds, first-order lag between the readings at both "
                    f"ends of each tick (lag {tau_m:.2f} ticks, estimated from the shaft "
                    f"record)")


def _period(t: np.ndarray, where: str) -> float:
    if t.size < 3:
        raise DataError(f"{where}: {t.size} ticks; identification needs a run, not a few ticks")
    dt = np.diff(t)
    T = float(np.median(dt))
    if not (T > 0) or np.max(np.abs(dt - T)) > 0.01 * T:
        raise DataError(f"{where}: tick times are not uniform (median step {T:g} s); a "
                        f"realtime log with missed ticks must be resampled first")
    return T


def _check_finite(name: str, x: np.ndarray, where: str) -> None:
    bad = ~np.isfinite(x)
    if bad.any():
        first = int(np.flatnonzero(bad.reshape(x.shape[0], -1).any(axis=1))[0])
        raise DataError(f"{where}: channel {name!r} has {int(bad.sum())} NaN/inf value(s) "
                        f"(first at tick/row {first})")


def from_csv(path: Path) -> IdentData:
    """A CSV with a header of named columns (:data:`hil.excite.CSV_COLUMNS`; required:
    ``time``, ``n_cmd`` or both ``shaft_port``/``shaft_stbd``, and ``adv_u_r`` and/or
    ``dvl_u_g``). An empty velocity cell means "no sample this tick"; a NaN is an error."""
    where = str(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{where}: cannot read ({exc})") from None
    if len(rows) < 2:
        raise DataError(f"{where}: no data rows")
    head = [h.strip() for h in rows[0]]
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(head):
        vals = []
        for i, r in enumerate(rows[1:], start=2):
            cell = r[j].strip() if j < len(r) else ""
            try:
                vals.append(float(cell) if cell else math.nan)
            except ValueError:
                raise DataError(f"{where}: column {name!r} row {i}: not a number "
                                f"({cell!r})") from None
            if cell and not math.isfinite(vals[-1]):
                raise DataError(f"{where}: column {name!r} row {i}: {cell!r} (leave a "
                                f"velocity cell empty for 'no sample')")
        cols[name] = np.asarray(vals)
    if "time" not in cols:
        raise DataError(f"{where}: no 'time' column (have: {', '.join(head)})")
    t = cols["time"]
    _check_finite("time", t, where)
    T = _period(t, where)
    shafts = None
    if "shaft_port" in cols and "shaft_stbd" in cols and np.isfinite(cols["shaft_port"]).any():
        shafts = np.column_stack([cols["shaft_port"], cols["shaft_stbd"]])
        _check_finite("shaft_port/shaft_stbd", shafts, where)
    elif "n_cmd" not in cols:
        raise DataError(f"{where}: no input channel: need 'n_cmd' or 'shaft_port' and "
                        f"'shaft_stbd' (have: {', '.join(head)})")
    n_cmd = cols.get("n_cmd")
    if shafts is None:
        _check_finite("n_cmd", n_cmd, where)
    volts = None
    if "volt_port" in cols and "volt_stbd" in cols and np.isfinite(cols["volt_port"]).all():
        volts = np.column_stack([cols["volt_port"], cols["volt_stbd"]])
    n2, n1, src = _inputs(n_cmd if n_cmd is not None else np.zeros(t.size), shafts, volts)
    channels = {}
    for name, col in (("adv", "adv_u_r"), ("dvl", "dvl_u_g")):
        if col not in cols:
            continue
        v = cols[col]
        have = np.isfinite(v)
        tc = cols.get(name + "_t")
        ts = tc[have] if tc is not None and np.isfinite(tc[have]).all() else t[have]
        channels[name] = Channel(name, (ts - t[0]) / T, v[have])
    truth = cols.get("true_u_r")
    return IdentData(where, T, t, n2, n1, src, channels, volts, shafts,
                     truth if truth is not None and np.isfinite(truth).all() else None)


NEEDED_LOG = ("n_cmd", "adv_vel_body", "dvl_vel_body", "dvl_valid")


def from_log(path: Path) -> IdentData:
    """A logger MCAP file (:func:`firmware_sim.logger.read_log`)."""
    from firmware_sim.logger import read_log

    where = str(path)
    try:
        log = read_log(path)
    except Exception as exc:  # a file that is not an MCAP log at all
        raise DataError(f"{where}: not a readable MCAP log ({type(exc).__name__}: {exc})") \
            from None
    names = {f.name for f in log.fields}
    if not log.ticks:
        raise DataError(f"{where}: no complete tick in the log (not an MCAP log of the "
                        f"logger, or cut before its first tick: {log.error})")
    missing = [n for n in ("n_cmd",) if n not in names]
    if not ({"adv_vel_body", "dvl_vel_body"} & names):
        missing.append("adv_vel_body or dvl_vel_body")
    if missing:
        raise DataError(f"{where}: the log lacks channel(s) {', '.join(missing)} "
                        f"(fields present: {', '.join(sorted(names))})")
    rows = log.ticks
    t = np.array([float(next(iter(r.values()))["time"]) for r in rows])
    T = _period(t, where)

    def series(name: str) -> np.ndarray:
        return np.array([np.nan if r[name]["value"] is None or not r[name]["valid"]
                         else r[name]["value"] for r in rows], dtype=object)

    n_cmd = np.array([float("nan") if v is None else float(v) for v in series("n_cmd")])
    _check_finite("n_cmd", n_cmd, where)
    shafts = volts = None
    if "shaft_speed_rps" in names:
        sh = [r["shaft_speed_rps"] for r in rows]
        if all(m["valid"] for m in sh[1:]):
            shafts = np.array([m["value"] if m["valid"] else [np.nan, np.nan] for m in sh],
                              float)
            shafts[0] = shafts[1]  # no status before the first command
            _check_finite("shaft_speed_rps", shafts, where)
    if "prop_voltage" in names:
        volts = np.array([r["prop_voltage"]["value"] for r in rows], float)
        _check_finite("prop_voltage", volts, where)
    n2, n1, src = _inputs(n_cmd, shafts, volts)
    channels: dict[str, Channel] = {}
    notes = []
    for name, field_, sign, valid in (("adv", "adv_vel_body", -1.0, None),
                                      ("dvl", "dvl_vel_body", 1.0, "dvl_valid")):
        if field_ not in names:
            continue
        pos, vals, last, nan = [], [], None, 0
        for k, r in enumerate(rows):
            m = r[field_]
            if not m["valid"] or m["seq"] == last:
                continue
            last = m["seq"]
            if valid is not None and not (r[valid]["valid"] and r[valid]["value"]):
                continue
            x = m["value"][0] if m["value"] is not None else None
            if x is None or not math.isfinite(float(x)):
                nan += 1
                continue
            pos.append(k)
            vals.append(sign * float(x))
        if nan:
            raise DataError(f"{where}: channel {field_!r} has {nan} NaN sample(s) while "
                            f"valid")
        channels[name] = Channel(name, np.asarray(pos, float), np.asarray(vals))
    return IdentData(where, T, t, n2, n1, src, channels, volts, shafts, None, notes)


def load(path: Path) -> IdentData:
    """CSV by extension ``.csv``, else an MCAP log; DataError naming the problem."""
    if not path.is_file():
        raise DataError(f"LOG: no such file {str(path)!r}")
    return from_csv(path) if path.suffix.lower() == ".csv" else from_log(path)
