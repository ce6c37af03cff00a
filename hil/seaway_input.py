"""Inputs of ``phoenix-hil seaway``: a run's MCAP log, a CSV with named columns, a buoy
record, or a scenario's sea synthesised at the vehicle - all reduced to three uniformly
sampled Earth-frame channels for :func:`firmware_sim.seaway.directional.estimate`.

Channels and frames: ``vertical`` is UP, ``east``, ``north``; for ``kind="velocity"`` they
are the water velocity over the ground [m/s] at the sensor (wave orbital velocity plus the
current), for ``kind="displacement"`` a buoy's displacements [m]. ``velocity_ne`` is the
sensor's mean velocity over the ground (north, east) [m/s] for the Doppler correction.

* MCAP log (firmware_sim.logger): each fresh ADV sample (a new ``adv_vel_body`` seq) is
  water relative to the probe in body axes; adding the DVL bottom-track vehicle velocity
  (interpolated to the ADV stamps; zero without bottom lock) gives the water over the ground,
  rotated to NED by the compass heading, pitch and roll (eq. 2.8), then interpolated onto a
  uniform grid at the mean ADV rate. Depth = mean ``depth_m``, water depth = depth + mean
  DVL altitude, unless given.
* CSV with a header: ``t`` (or ``time``/``time_s``) [s] and one of the column sets of
  :data:`CSV_LAYOUTS` (checked in that order); ``phoenix-hil log export`` output is read
  as a log. A headerless 10-column file is a Sofar Spotter displacement CSV.
* scenario: the plant's own synthesis (``hil.world.build_seaway``, the run's seed) sampled
  along a straight track at ``speed`` along the scenario heading, at the ADV rate.
"""

from __future__ import annotations

import csv
import gzip
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from firmware_sim.seaway.frames import earth_channels

CSV_LAYOUTS: dict[str, tuple[str, ...]] = {
    "log-export": ("adv_vel_body[0]", "adv_vel_body[1]", "adv_vel_body[2]",
                   "compass_heading_deg"),
    "ned-velocity": ("u_north", "u_east", "u_down"),
    "body-velocity": ("u_fwd", "u_stbd", "u_down", "heading_deg"),
    "displacement": ("x_east", "y_north", "z_up"),
}
TIME_COLUMNS = ("t", "time", "time_s")


class InputError(ValueError):
    """A bad or incomplete input (the message names the file and the culprit)."""


@dataclass
class SeawayInput:
    """Three uniformly sampled Earth-frame channels and what the estimator needs with them."""

    source: str
    kind: str
    fs: float
    vertical: np.ndarray
    east: np.ndarray
    north: np.ndarray
    velocity_ne: tuple[float, float] = (0.0, 0.0)
    depth_m: float = 0.0
    water_depth_m: float = math.inf
    heading_deg: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return self.vertical.size / self.fs


def _uniform(t: np.ndarray, *series: np.ndarray) -> tuple[float, list[np.ndarray]]:
    """Resample irregular samples (increasing ``t``) onto a uniform grid at their mean rate."""
    if t.size < 8:
        raise InputError(f"only {t.size} samples: too short a record")
    fs = (t.size - 1) / (t[-1] - t[0])
    grid = t[0] + np.arange(t.size) / fs
    return fs, [np.interp(grid, t, s) for s in series]


def _mean_heading(h_deg: np.ndarray) -> float:
    r = np.deg2rad(h_deg)
    return float(np.mod(np.rad2deg(np.arctan2(np.sin(r).mean(), np.cos(r).mean())), 360.0))


def _from_body(source: str, t, adv_body, heading, pitch, roll, dvl_body, depth, water_depth,
               depth_series=None, altitude=None) -> SeawayInput:
    """Water relative to the probe (body) + vehicle over ground (body) -> NED channels."""
    try:
        fs, up, e, n, vne = earth_channels(t, adv_body, heading, pitch, roll, dvl_body)
    except ValueError as exc:
        raise InputError(f"{source}: {exc}") from None
    if depth is None:
        if depth_series is None or not np.any(np.isfinite(depth_series)):
            raise InputError(f"{source}: no depth_m channel; give --depth")
        depth = float(np.nanmean(depth_series))
    if water_depth is None:
        if altitude is None or not np.any(np.isfinite(altitude)):
            raise InputError(f"{source}: no DVL altitude to find the water depth; give "
                             "--water-depth")
        water_depth = depth + float(np.nanmean(altitude))
    return SeawayInput(source, "velocity", fs, up, e, n, vne, float(depth), float(water_depth),
                       _mean_heading(heading), {"samples": int(np.size(t))})


def from_log(path: Path, depth: float | None = None,
             water_depth: float | None = None) -> SeawayInput:
    """A run's MCAP log (module docstring)."""
    from firmware_sim.logger import read_log

    try:
        log = read_log(path)
    except Exception as exc:  # not an MCAP file at all
        raise InputError(f"LOG: {path}: not a readable MCAP log ({exc})") from None
    names = {f.name for f in log.fields}
    need = ("adv_vel_body", "compass_heading_deg")
    missing = [n for n in need if n not in names]
    if missing:
        raise InputError(f"LOG: {path}: missing channel(s) {', '.join(missing)} "
                         f"(the estimator needs the ADV velocity and the compass heading)")
    rows, last = [], None
    for row in log.ticks:
        m = row["adv_vel_body"]
        if m["valid"] and m["stamp"] is not None and m["seq"] != last:
            last = m["seq"]
            rows.append(row)
    if len(rows) < 8:
        raise InputError(f"LOG: {path}: only {len(rows)} ADV samples: too short a record")

    shapes = {f.name: tuple(f.shape) for f in log.fields}

    def col(name, default=np.nan):
        """The field at the ADV rows; never-written or null values -> ``default``."""
        if name not in names:
            return None
        out = np.full((len(rows),) + shapes[name], default, dtype=float)
        for i, r in enumerate(rows):
            m = r[name]
            if m["valid"] and m["value"] is not None:
                out[i] = np.asarray(m["value"], dtype=float)  # null elements -> NaN
        return out

    t = np.array([r["adv_vel_body"]["stamp"] for r in rows], float)
    adv = col("adv_vel_body")
    heading = col("compass_heading_deg")
    pitch = col("compass_pitch_deg", 0.0)
    roll = col("compass_roll_deg", 0.0)
    dvl = col("dvl_vel_body", 0.0)
    dvl = np.zeros_like(adv) if dvl is None else np.nan_to_num(dvl.reshape(-1, 3))
    for name, x in (("adv_vel_body", adv), ("compass_heading_deg", heading)):
        if not np.all(np.isfinite(x)):
            raise InputError(f"LOG: {path}: {name} has invalid samples")
    return _from_body(f"LOG {path}", t, adv.reshape(-1, 3), heading,
                      np.nan_to_num(pitch) if pitch is not None else 0.0,
                      np.nan_to_num(roll) if roll is not None else 0.0, dvl, depth,
                      water_depth, col("depth_m"), col("dvl_altitude_m"))


def _open_text(path: Path):
    return gzip.open(path, "rt") if path.suffix == ".gz" else open(path, newline="")


def from_csv(path: Path, depth: float | None = None, water_depth: float | None = None,
             velocity_ne: tuple[float, float] | None = None) -> SeawayInput:
    """A CSV with named columns, or a headerless Spotter displacement file ('#' comment
    lines, then 10 numeric columns)."""
    with _open_text(path) as fh:
        first = next((line for line in fh if not line.startswith("#")), "")
    cells = [c.strip() for c in first.split(",")]
    if len(cells) == 10 and all(_is_number(c) for c in cells):
        from plant.seaway.record import load_spotter_csv, sample_rate

        try:
            t, x, y, z = load_spotter_csv(path)
            fs = sample_rate(t)
        except ValueError as exc:
            raise InputError(f"LOG: {exc}") from None
        return SeawayInput(f"Spotter CSV {path}", "displacement", fs, z, x, y,
                           info={"samples": int(t.size)})
    with _open_text(path) as fh:
        reader = csv.DictReader(fh)
        header = [h.strip() for h in (reader.fieldnames or [])]
        rows = list(reader)
    tcol = next((c for c in TIME_COLUMNS if c in header), None)
    layout = next((k for k, cols in CSV_LAYOUTS.items() if all(c in header for c in cols)),
                  None)
    if tcol is None or layout is None:
        wanted = "; ".join(f"{k}: {', '.join(v)}" for k, v in CSV_LAYOUTS.items())
        raise InputError(f"LOG: {path}: missing channels: need a time column "
                         f"({'/'.join(TIME_COLUMNS)}) and one column set ({wanted}); "
                         f"found {', '.join(header) or 'no header'}")

    def col(name, default=None):
        if name not in header:
            if default is None:
                raise InputError(f"LOG: {path}: missing column {name!r}")
            return np.full(len(rows), float(default))
        try:
            return np.array([float(r[name]) if r[name] != "" else np.nan for r in rows])
        except ValueError:
            raise InputError(f"LOG: {path}: column {name!r} is not numeric") from None

    t = col(tcol)
    if t.size < 8 or np.any(np.diff(t) <= 0):
        raise InputError(f"LOG: {path}: need >= 8 rows with increasing {tcol!r}")
    src = f"CSV {path}"
    if layout == "log-export":
        adv = np.stack([col(f"adv_vel_body[{i}]") for i in range(3)], axis=1)
        dvl = (np.nan_to_num(np.stack([col(f"dvl_vel_body[{i}]") for i in range(3)], axis=1))
               if "dvl_vel_body[0]" in header else np.zeros_like(adv))
        return _from_body(src, t, adv, col("compass_heading_deg"),
                          np.nan_to_num(col("compass_pitch_deg", 0.0)),
                          np.nan_to_num(col("compass_roll_deg", 0.0)), dvl, depth,
                          water_depth, col("depth_m", np.nan), col("dvl_altitude_m", np.nan))
    if layout == "body-velocity":
        body = np.stack([col("u_fwd"), col("u_stbd"), col("u_down")], axis=1)
        vel_body = np.zeros_like(body)
        if "v_fwd" in header:
            vel_body = np.stack([col("v_fwd"), col("v_stbd"), col("v_down", 0.0)], axis=1)
        return _from_body(src, t, body, col("heading_deg"), col("pitch_deg", 0.0),
                          col("roll_deg", 0.0), vel_body,
                          depth if depth is not None else _const(col("depth_m", np.nan)),
                          water_depth if water_depth is not None
                          else _const(col("water_depth_m", np.nan)))
    if layout == "displacement":
        fs, (z, x, y) = _uniform(t, col("z_up"), col("x_east"), col("y_north"))
        return SeawayInput(src, "displacement", fs, z, x, y, info={"samples": int(t.size)})
    fs, (n, e, d) = _uniform(t, col("u_north"), col("u_east"), col("u_down"))
    dep = depth if depth is not None else _const(col("depth_m", np.nan))
    wd = water_depth if water_depth is not None else _const(col("water_depth_m", np.nan))
    if dep is None or wd is None:
        raise InputError(f"LOG: {path}: NED velocities need the sensor and water depth "
                         "(--depth, --water-depth or columns depth_m, water_depth_m)")
    if velocity_ne is None:
        velocity_ne = ((float(np.mean(col("v_north"))), float(np.mean(col("v_east"))))
                       if "v_north" in header and "v_east" in header else (0.0, 0.0))
    heading = (_mean_heading(col("heading_deg")) if "heading_deg" in header
               else 0.0)
    return SeawayInput(src, "velocity", fs, -d, e, n, velocity_ne, dep, wd, heading,
                       {"samples": int(t.size)})


def _const(x: np.ndarray) -> float | None:
    return float(np.nanmean(x)) if np.any(np.isfinite(x)) else None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def from_scenario(s, speed_mps: float = 0.0, duration_s: float | None = None,
                  fs: float | None = None) -> SeawayInput:
    """The scenario's sea at the vehicle (plant synthesis, the scenario's seed), sampled at
    the ADV rate along a straight track at ``speed_mps`` on the scenario heading."""
    from hil import world
    from hil.seeds import sea_rng

    fs = float(fs or s.sensors.adv_rate_hz)
    dur = float(duration_s or s.run.duration_s)
    n = int(round(dur * fs))
    v = s.vehicle
    info = {"scenario": s.name, "seed": s.run.seed, "sea_kind": s.sea.kind,
            "speed_mps": speed_mps, "vehicle_heading_deg": v.heading_deg}
    if s.sea.kind == "record":
        if speed_mps:
            raise InputError("--speed: a recorded sea (sea.kind = record) is known at one "
                             "point only; use --speed 0")
        tr, vel, _ = world.record_kinematics(s)
        if tr[-1] < dur:
            raise InputError(f"--duration: {dur:.0f} s is longer than the record ({tr[-1]:.0f} s)")
        t0 = world.record_offset(tr[-1], dur, sea_rng(s.run.seed))
        tt = t0 + np.arange(n) / fs
        un, ue, ud = (np.interp(tt, tr, vel[:, i]) for i in range(3))
        vne = (0.0, 0.0)
    elif s.sea.kind in ("regular", "spectrum"):
        sea = world.build_seaway(s, sea_rng(s.run.seed))
        h = math.radians(v.heading_deg)
        vne = (speed_mps * math.cos(h), speed_mps * math.sin(h))
        kin = sea.straight_track(0.0, 1.0 / fs, n, v.north_m, v.east_m, vne[0], vne[1],
                                 v.depth_m)
        un, ue, ud = kin.velocity.T
        info["sea_direction_from_deg"] = s.sea.direction_from_deg
        if s.sea.n_dir > 1:
            info["sea_spread_deg"] = math.degrees(math.sqrt(2.0 / (s.sea.spreading_s + 1.0)))
        info["sea_hs_m"] = sea.hs
    else:
        raise InputError(f"--scenario: {s.name}: sea.kind {s.sea.kind!r} has no waves")
    return SeawayInput(f"scenario {s.name}", "velocity", fs, -np.asarray(ud), np.asarray(ue),
                       np.asarray(un), vne, v.depth_m, s.sea.water_depth_m, v.heading_deg,
                       info)
