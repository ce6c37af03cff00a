"""Online seaway awareness: the chapter-VII estimator as a mission-computer task that turns
the vehicle into the dominant waves (dissertation ch. VII.W).

:class:`SeawayHeadingTask` writes ``heading_cmd_deg`` (in place of the time schedule of
:class:`firmware_sim.tasks.heading.HeadingMissionTask`, as the ``heading_mission`` task) for
the heading autopilot. It works on the values the sensor tasks DECODED onto the bus, never
on the plant's truth:

* each new ADV word (``adv_vel_body``: water relative to the probe, body axes) is stored
  with the newest compass heading/pitch/roll and DVL bottom-track velocity
  (``dvl_vel_body``, zero without ``dvl_valid``) in a sliding window of ``window_s``;
* every ``update_s`` (once the window is full) the window is rotated to NED
  (:func:`firmware_sim.seaway.frames.earth_channels`) and estimated
  (:func:`firmware_sim.seaway.directional.estimate`: Welch at ``resolution_hz``, MEM,
  Doppler for the window's mean velocity over ground), sensor depth = mean ``depth_m``,
  water depth = ``water_depth_m`` or depth + mean ``dvl_altitude_m``;
* the mission rule (:func:`firmware_sim.seaway.mission.heading_command`: head into the
  bulk direction, hold the heading when the spread says there is no dominant direction)
  gives the new command; until the first estimate, or when one fails (too few samples, no
  energy in the band), the command stays at ``initial_heading_deg`` / the last one.

Units: deg true for headings, s for times, Hz for frequencies.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from firmware_sim.bus import Sample
from firmware_sim.seaway.directional import estimate
from firmware_sim.seaway.frames import earth_channels
from firmware_sim.seaway.mission import DEFAULT_MAX_SPREAD_DEG, heading_command
from firmware_sim.task import Task


def _value(s: Sample | None, default: float) -> float:
    if s is None or not s.valid:
        return default
    v = float(s.value)
    return v if math.isfinite(v) else default


class SeawayHeadingTask(Task):
    """Sliding-window seaway estimate -> ``heading_cmd_deg`` (module docstring)."""

    consumes = ("adv_vel_body", "dvl_vel_body", "dvl_valid", "compass_heading_deg",
                "compass_pitch_deg", "compass_roll_deg", "depth_m", "dvl_altitude_m")
    produces = ("heading_cmd_deg",)

    def __init__(self, initial_heading_deg: float, window_s: float = 300.0,
                 update_s: float = 30.0, resolution_hz: float = 0.02,
                 band_hz: tuple[float, float] = (0.04, 0.4), min_dof: float = 16.0,
                 water_depth_m: float | None = None, rule: str = "bulk",
                 max_spread_deg: float = DEFAULT_MAX_SPREAD_DEG) -> None:
        for name, v in (("window_s", window_s), ("update_s", update_s),
                        ("resolution_hz", resolution_hz)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be finite and > 0, got {v!r}")
        self.cmd = float(initial_heading_deg) % 360.0
        self.window_s, self.update_s = float(window_s), float(update_s)
        self.kw = {"resolution_hz": float(resolution_hz),
                   "band_hz": tuple(float(b) for b in band_hz), "min_dof": float(min_dof)}
        self.water_depth_m = water_depth_m
        self.rule, self.max_spread_deg = rule, float(max_spread_deg)
        self.window: deque = deque()
        self.last_stamp = -math.inf
        self.next_update: float | None = None
        self.last_estimate = None
        self.last_error = ""
        self.updates = 0

    def _store(self, inputs: Mapping[str, Sample]) -> None:
        adv = inputs.get("adv_vel_body")
        hd = inputs.get("compass_heading_deg")
        if adv is None or not adv.valid or adv.stamp <= self.last_stamp:
            return
        if hd is None or not hd.valid or not math.isfinite(float(hd.value)):
            return
        v = np.asarray(adv.value, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            return
        self.last_stamp = float(adv.stamp)
        dvl = inputs.get("dvl_vel_body")
        lock = inputs.get("dvl_valid")
        g = np.zeros(3)
        if dvl is not None and dvl.valid and lock is not None and lock.valid and lock.value:
            gv = np.asarray(dvl.value, dtype=float)
            g = gv if np.all(np.isfinite(gv)) else g
        self.window.append((self.last_stamp, v, float(hd.value),
                            _value(inputs.get("compass_pitch_deg"), 0.0),
                            _value(inputs.get("compass_roll_deg"), 0.0), g,
                            _value(inputs.get("depth_m"), math.nan),
                            _value(inputs.get("dvl_altitude_m"), math.nan)))
        while self.window and self.window[0][0] < self.last_stamp - self.window_s:
            self.window.popleft()

    def _update(self) -> None:
        rows = list(self.window)
        t = np.array([r[0] for r in rows])
        if t.size < 8 or t[-1] - t[0] < 0.95 * self.window_s:
            return
        try:
            depth = float(np.nanmean([r[6] for r in rows]))
            wd = self.water_depth_m
            if wd is None:
                wd = depth + float(np.nanmean([r[7] for r in rows]))
            if not (math.isfinite(depth) and math.isfinite(wd)):
                raise ValueError("no depth or DVL altitude on the bus")
            fs, up, e, n, vne = earth_channels(
                t, np.stack([r[1] for r in rows]), [r[2] for r in rows],
                [r[3] for r in rows], [r[4] for r in rows], np.stack([r[5] for r in rows]))
            est = estimate(up, e, n, fs, depth=depth, water_depth=wd, velocity_ne=vne,
                           **self.kw)
        except ValueError as exc:
            self.last_error = str(exc)
            return
        h = np.deg2rad([r[2] for r in rows[-8:]])
        here = float(np.rad2deg(np.arctan2(np.sin(h).mean(), np.cos(h).mean())))
        peaks = est.summary()["mem_peaks_from_deg"] if self.rule == "peak" else []
        cmd = heading_command(est.bulk_from_deg, est.bulk_spread_deg, here, self.rule,
                              peaks[0] if peaks else None, self.max_spread_deg)
        if not cmd.held:
            self.cmd = cmd.heading_cmd_deg
        self.last_estimate, self.last_error = est, ""
        self.updates += 1

    def iterate(self, tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        self._store(inputs)
        if self.next_update is None:
            self.next_update = tick.time + self.window_s
        if tick.time + 1e-9 >= self.next_update:
            self.next_update = tick.time + self.update_s
            self._update()
        return {"heading_cmd_deg": self.cmd}
