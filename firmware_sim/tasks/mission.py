"""Mission tasks of the QNX side: the dead-reckoning navigation filter, the mission manager
and the surge controller slot that flies both transit (shaft speed from the mission) and
station keeping (the DCC).

:class:`MissionNavigationTask` (slot ``navigation``; Appendix D: "Navigation of Phoenix was
accomplished using the RDI DVL together with a directional gyro heading reference in a
deadreckoning filter"): each tick the newest heading word, corrected for the directional
gyro's offset (:func:`firmware_sim.control.heading.corrected_heading_deg`, ``offset_deg``,
``offset_sign``: -1 right, +1 the sea-trial sign error that "ended up with twice the ship's
heading ... error"), rotates the DVL bottom-track velocity (body u forward, v starboard,
zero-order held between the 2 Hz pings for at most ``hold_s``, as
firmware_sim.tasks.navigation) into the mission's reference frame
(:func:`firmware_sim.mission.body_to_reference`) and integrates it:
``nav_xy`` [x, y] m (x along ``reference_deg``, y to starboard), ``nav_heading_deg`` (deg
true, the corrected heading), and the station-axis fields ``nav_x`` (= x), ``nav_u_g``,
``nav_dvl_ok`` of the surge-only navigation.

:class:`MissionTask` (slot ``heading_mission``): the mission manager
(:class:`firmware_sim.mission.MissionManager`) on ``nav_xy``; writes ``heading_cmd_deg``
(true = reference + the leg's relative heading or the line-of-sight bearing),
``mission_mode`` (firmware_sim.mission.MODE_CODES), ``mission_leg``, ``mission_n_cmd``
(rev/s: the leg's rpm, or its speed through the water turned into the steady shaft speed
of the firmware's surge model, alpha u|u| + beta n|n| + gamma |n| u = 0; NaN while the DCC
has the shafts), ``depth_cmd_m``, ``mission_target`` [x, y] m and ``mission_dist_m``;
every leg change is one JSON line in ``events_path``.

:class:`MissionDccTask` (slot ``dcc``): in a station leg the DCC (EKF + SMC of
firmware_sim.tasks.dcc) holds the point along the held heading: its position measurement
is the projection of ``nav_xy`` - target on that heading (the EKF restarts from there when
the leg begins, setpoint 0); otherwise ``n_cmd`` = ``mission_n_cmd`` (0 when the mission is
over). Units: m, m/s, deg, rev/s.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from firmware_sim.bus import Sample
from firmware_sim.control.heading import corrected_heading_deg
from firmware_sim.mission import MODE_CODES, MissionManager, body_to_reference, reference_to_true
from firmware_sim.task import Task, Tick
from firmware_sim.tasks.dcc import DccTask
from firmware_sim.tasks.sensors import fresh, fresh_finite


class MissionNavigationTask(Task):
    """Dead reckoning in the mission's reference frame (module docstring)."""

    consumes = ("dvl_vel_body", "dvl_valid", "compass_heading_deg")
    produces = ("nav_x", "nav_u_g", "nav_dvl_ok", "nav_xy", "nav_heading_deg")

    def __init__(self, reference_deg: float = 0.0, offset_deg: float = 0.0,
                 offset_sign: int = -1, hold_s: float = 1.0, x0_m: float = 0.0,
                 y0_m: float = 0.0) -> None:
        for name, v in (("reference_deg", reference_deg), ("offset_deg", offset_deg),
                        ("x0_m", x0_m), ("y0_m", y0_m)):
            if not math.isfinite(v):
                raise ValueError(f"{name}: must be finite, got {v!r}")
        if offset_sign not in (-1, 1):
            raise ValueError(f"offset_sign: -1 or +1, got {offset_sign!r}")
        if not (math.isfinite(hold_s) and hold_s > 0):
            raise ValueError(f"hold_s: must be a finite number > 0 (s), got {hold_s!r}")
        self.ref, self.offset, self.sign = float(reference_deg), float(offset_deg), offset_sign
        self.hold_s = float(hold_s)
        self.xy = [float(x0_m), float(y0_m)]
        self.uv: tuple[float, float] | None = None  # held body velocity (m/s)
        self.heading: float | None = None  # corrected, deg true
        self.t_valid: float | None = None
        self.ok = False

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        hd = inputs["compass_heading_deg"]
        if fresh(hd, tick) and math.isfinite(hd.value):
            self.heading = float(corrected_heading_deg(hd.value, self.offset, self.sign))
        dv, valid = inputs["dvl_vel_body"], inputs["dvl_valid"]
        if fresh(dv, tick):
            self.ok = bool(fresh(valid, tick) and valid.value and fresh_finite(dv, tick, (0, 1)))
            if self.ok:
                v = np.asarray(dv.value, float)
                self.uv, self.t_valid = (float(v[0]), float(v[1])), tick.time
        if self.t_valid is not None and tick.time - self.t_valid > self.hold_s + 1e-9:
            self.uv, self.ok = None, False  # held sample too old: hold the position
        vx = vy = 0.0
        if self.uv is not None and self.heading is not None:
            vx, vy = body_to_reference(*self.uv, self.heading, self.ref)
            self.xy[0] += tick.period * vx
            self.xy[1] += tick.period * vy
        return {"nav_x": self.xy[0], "nav_u_g": vx, "nav_dvl_ok": self.ok,
                "nav_xy": list(self.xy),
                "nav_heading_deg": math.nan if self.heading is None else self.heading}


def steady_shaft_speed(speed_mps: float, model: Mapping[str, float] | None = None) -> float:
    """Shaft speed (rev/s) holding ``speed_mps`` through the water in the firmware's surge
    model (eq. 2.94 at rest: alpha u|u| + beta n|n| + gamma |n| u = 0)."""
    from firmware_sim.model import SurgeModelParams, solve_thrust_equation

    p = SurgeModelParams(**dict(model or {}))
    u = float(speed_mps)
    return float(solve_thrust_equation(-p.alpha * u * abs(u), u, p.beta, p.gamma))


class MissionTask(Task):
    """The mission manager on the navigated position (module docstring)."""

    consumes = ("nav_xy",)
    produces = ("heading_cmd_deg", "mission_mode", "mission_leg", "mission_n_cmd",
                "depth_cmd_m", "mission_target", "mission_dist_m")

    def __init__(self, legs: Sequence[Mapping[str, Any]], reference_deg: float = 0.0,
                 on_timeout: str = "next", model: Mapping[str, float] | None = None,
                 events_path: str | None = None) -> None:
        if not math.isfinite(reference_deg):
            raise ValueError(f"reference_deg: must be finite, got {reference_deg!r}")
        self.manager = MissionManager(legs, on_timeout=on_timeout)
        self.ref = float(reference_deg)
        self.model = dict(model or {})
        self.events_path = events_path
        self._file = None
        self._written = 0
        self._n_of_speed: dict[float, float] = {}

    def setup(self) -> None:
        if self.events_path:
            self._file = open(self.events_path, "a", buffering=1)

    def _flush_events(self) -> None:
        ev = self.manager.events
        if self._file is not None:
            for e in ev[self._written:]:
                self._file.write(json.dumps(e.as_dict()) + "\n")
        self._written = len(ev)

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        xy = inputs["nav_xy"]
        x, y = (float(v) for v in xy.value) if xy.valid else (0.0, 0.0)
        g = self.manager.step(tick.time, x, y)
        self._flush_events()
        if g.rpm is not None:
            n = g.rpm / 60.0
        elif g.speed_mps is not None:
            if g.speed_mps not in self._n_of_speed:
                self._n_of_speed[g.speed_mps] = steady_shaft_speed(g.speed_mps, self.model)
            n = self._n_of_speed[g.speed_mps]
        else:
            n = 0.0 if g.mode in ("done", "aborted", "idle") else math.nan  # station: DCC
        return {"heading_cmd_deg": reference_to_true(g.heading_rel_deg, self.ref),
                "mission_mode": MODE_CODES[g.mode], "mission_leg": g.leg,
                "mission_n_cmd": n, "depth_cmd_m": g.depth_m,
                "mission_target": list(g.target), "mission_dist_m": g.distance_m}

    def teardown(self) -> None:
        if self._file is not None:
            self._file.close()


class MissionDccTask(DccTask):
    """Transit: the mission's shaft speed; station legs: the DCC (module docstring)."""

    consumes = DccTask.consumes + ("nav_xy", "mission_mode", "mission_n_cmd",
                                   "mission_target", "heading_cmd_deg")

    def __init__(self, reference_deg: float = 0.0, **dcc: Any) -> None:
        super().__init__(**dcc)
        self._dcc = dcc
        self.ref = float(reference_deg)
        self.station: tuple[int, float] | None = None  # (leg, axis heading deg) being held

    def _axis_x(self, inputs: Mapping[str, Sample]) -> float:
        """Along-axis position (m) of nav_xy relative to the station point."""
        xy = np.asarray(inputs["nav_xy"].value, float)
        tgt = np.asarray(inputs["mission_target"].value, float)
        a = math.radians(self.station[1] - self.ref)
        d = xy - tgt
        return float(d[0] * math.cos(a) + d[1] * math.sin(a))

    def measurements(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, float]:
        z = super().measurements(tick, inputs)
        z.pop("x", None)
        if fresh_finite(inputs["nav_xy"], tick):
            z["x"] = self._axis_x(inputs)
        return z

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        mode, leg = inputs["mission_mode"], inputs.get("mission_n_cmd")
        if mode.valid and int(mode.value) == MODE_CODES["station"]:
            if self.station is None:  # the leg begins: the EKF starts from the point's X
                self.station = (int(inputs["mission_mode"].tick),
                                float(inputs["heading_cmd_deg"].value))
                from firmware_sim.control.ekf import SurgeEKF

                self.ekf = SurgeEKF(self.ekf.design, X0=self._axis_x(inputs))
                self.n_prev = 0.0
            return super().iterate(tick, inputs)
        self.station = None
        n = float(leg.value) if leg is not None and leg.valid else 0.0
        n = 0.0 if not math.isfinite(n) else n
        self.n_prev = n
        return {"n_cmd": n, "est_x": math.nan, "est_u_r": math.nan, "est_F": math.nan,
                "est_u_f": math.nan, "dcc_fused": 0}
