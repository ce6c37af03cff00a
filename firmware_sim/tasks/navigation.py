"""The navigation task: the 8 Hz position X along the station-keeping axis.

What the Phoenix's navigation filter measured. The dissertation says only that the DCC's
position "is a product of a navigation filter, ... at 8 Hz" (VI.O, Fig. 6.2) and, for the
flown implementation (VIII, Fig. 8.2), that "the ground velocity is from the RDI, the
relative velocity from the ADV and psi, r from the directional gyro"; the vehicle carried
no position fix usable in the harbour (no LBL/USBL in the sensor list, phoenix-facts sec.
6). So the filter here is the one that sensor suite allows: **dead reckoning** of the DVL's
bottom-track velocity, projected with the compass heading onto the station-keeping axis
(heading ``axis_heading_deg`` true, the surge direction the mission holds):

    u_axis = u cos(psi - psi_axis) - v sin(psi - psi_axis)      (body u forward, v starboard)
    X[k]   = X[k-1] + T * u_axis_held                            (every tick, 8 Hz)

with ``u_axis_held`` the newest valid DVL sample (2 Hz), zero-order held between pings and
through loss of bottom lock (flagged ``nav_dvl_ok = False``) for at most ``hold_s`` (default
1 s = two pings; ASSUMPTION, the text gives none); after that (DVL silent or unlocked for
longer) the held velocity is dropped and X is held (u_axis = 0: on station the mean
velocity is zero, whereas a held wave-orbital sample integrates to metres within a 30 s
dropout - what the dvl-dropout drill showed). Without a compass word yet the heading is
taken as the axis. X starts at ``x0_m``.

Consequence (documented in hil/runner.py): the navigation error is a random walk of the
DVL noise (0.3 cm/s per 0.5 s ping: ~1.5 mm per ping, ~5 cm after 10 min), where the
in-process study (hil.study.sensors) models the filter's output as truth plus white noise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from firmware_sim.bus import Sample
from firmware_sim.task import Task, Tick
from firmware_sim.tasks.sensors import fresh, fresh_finite


class NavigationTask(Task):
    """Dead-reckoning navigation filter (module docstring). Units: m, m/s, deg."""

    consumes = ("dvl_vel_body", "dvl_valid", "compass_heading_deg")
    produces = ("nav_x", "nav_u_g", "nav_dvl_ok")

    def __init__(self, x0_m: float = 0.0, axis_heading_deg: float = 0.0,
                 hold_s: float = 1.0) -> None:
        for name, v in (("x0_m", x0_m), ("axis_heading_deg", axis_heading_deg)):
            if not math.isfinite(v):
                raise ValueError(f"{name}: must be finite, got {v!r}")
        if not (math.isfinite(hold_s) and hold_s > 0):
            raise ValueError(f"hold_s: must be a finite number > 0 (s), got {hold_s!r}")
        self.hold_s = float(hold_s)
        self.t_valid: float | None = None
        self.x = float(x0_m)
        self.axis = math.radians(axis_heading_deg)
        self.u_axis = 0.0
        self.heading: float | None = None
        self.ok = False

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        hd = inputs["compass_heading_deg"]
        if fresh(hd, tick) and math.isfinite(hd.value):
            self.heading = math.radians(hd.value)
        dv, valid = inputs["dvl_vel_body"], inputs["dvl_valid"]
        if fresh(dv, tick):
            self.ok = bool(fresh(valid, tick) and valid.value and fresh_finite(dv, tick, (0, 1)))
            if self.ok:
                u, v = float(np.asarray(dv.value)[0]), float(np.asarray(dv.value)[1])
                d = (self.heading if self.heading is not None else self.axis) - self.axis
                self.u_axis = u * math.cos(d) - v * math.sin(d)
                self.t_valid = tick.time
        if self.t_valid is not None and tick.time - self.t_valid > self.hold_s + 1e-9:
            self.u_axis, self.ok = 0.0, False  # held sample too old: hold X
        self.x += tick.period * self.u_axis
        return {"nav_x": self.x, "nav_u_g": self.u_axis, "nav_dvl_ok": self.ok}
