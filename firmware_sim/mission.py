"""The mission manager of the Phoenix (Appendix D, AUVFEST '98): a mission script of legs
executed in order, pure logic (the task wrapper is firmware_sim.tasks.mission).

Frames and units. Positions are in the mission's REFERENCE frame, the one initialised at
launch ("initialize dg to ship's head"): x m along the reference heading ``reference_deg``
(deg true), y m to starboard of it; headings in a leg are relative to the reference (deg,
positive clockwise), as the sea-trial scripts gave them ("(0,40,30), (-40,80,3) ...
relative to initialized heading"); the heading command written for the autopilot is true
(reference + relative). Depth m positive down; speed m/s through the water or shaft rpm.

Legs (plain dicts, keys as in the mission file, hil.mission):

* ``time``: hold ``heading_deg`` at ``speed_mps`` / ``rpm`` and ``depth_m`` for
  ``duration_s``;
* ``waypoint``: steer the line-of-sight bearing atan2(y_w - y, x_w - x) to (``x_m``,
  ``y_m``) until the vehicle is inside the watch circle (``watch_circle_m`` is its
  DIAMETER, as Table D.1 states it: "6-meter diameter watch circle") - arrived - or
  ``timeout_s`` has passed since the leg began - timed out: the manager goes on with the
  next leg (``on_timeout = "next"``, what the 1104_12/13 runs did: they timed out at
  (100, -85) and still returned to (0, 0)) or ends the mission (``"abort"``);
* ``station``: station keeping at (``x_m``, ``y_m``) with ``heading_deg`` held for
  ``duration_s``: the DCC in surge along the held heading (firmware_sim.tasks.mission).

After the last leg (or an abort) the mission is over: zero shaft speed, heading held.
Every leg change is an :class:`Event` (time, leg, what, position, distance to target).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

LEG_KINDS = ("time", "waypoint", "station")
MODE_CODES = {"idle": 0, "time": 1, "waypoint": 2, "station": 3, "done": 4, "aborted": 5}
"""``mission_mode`` on the bus."""
ON_TIMEOUT = ("next", "abort")


@dataclass(frozen=True)
class Leg:
    """One validated leg (module docstring). Unused fields keep their defaults."""

    kind: str
    x_m: float = 0.0
    y_m: float = 0.0
    heading_deg: float = 0.0
    duration_s: float = 0.0
    timeout_s: float = math.inf
    watch_circle_m: float = 0.0
    depth_m: float = 0.0
    speed_mps: float | None = None
    rpm: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in LEG_KINDS:
            raise ValueError(f"leg type {self.kind!r}: not one of {', '.join(LEG_KINDS)}")
        for name in ("x_m", "y_m", "heading_deg", "depth_m"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{self.kind} leg: {name} must be finite")
        if self.kind in ("time", "station") and not (math.isfinite(self.duration_s)
                                                     and self.duration_s > 0):
            raise ValueError(f"{self.kind} leg: duration_s must be > 0, got {self.duration_s}")
        if self.kind == "waypoint":
            if not self.timeout_s > 0:
                raise ValueError(f"waypoint leg: timeout_s must be > 0, got {self.timeout_s}")
            if not (math.isfinite(self.watch_circle_m) and self.watch_circle_m > 0):
                raise ValueError(f"waypoint leg: watch_circle_m must be > 0, got "
                                 f"{self.watch_circle_m}")
        if self.kind != "station" and (self.speed_mps is None) == (self.rpm is None):
            raise ValueError(f"{self.kind} leg: give exactly one of speed_mps and rpm")
        if self.depth_m < 0:
            raise ValueError(f"{self.kind} leg: depth_m must be >= 0, got {self.depth_m}")

    @classmethod
    def from_dict(cls, d: Mapping) -> Leg:
        """A leg from its mission-file keys (``type`` names the kind)."""
        kw = {k: v for k, v in d.items() if k not in ("type", "line")}
        return cls(kind=str(d["type"]), **kw)


@dataclass(frozen=True)
class Event:
    """A leg change: ``t_s`` (s), ``leg`` (index), ``what`` (started, arrived, timeout,
    elapsed, done, aborted), position x, y (m, reference frame), ``distance_m`` to the
    leg's target (NaN for a time leg)."""

    t_s: float
    leg: int
    what: str
    x_m: float
    y_m: float
    distance_m: float

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class Guidance:
    """What the manager commands this tick: ``mode`` (MODE_CODES key), ``leg`` index (-1
    before the start, len(legs) after the end), ``heading_rel_deg`` (relative to the
    reference), ``speed_mps`` or ``rpm`` (one of them; both None: zero thrust / the DCC),
    ``depth_m``, ``target`` (x, y) m of a waypoint or station (NaN otherwise),
    ``distance_m`` to it."""

    mode: str
    leg: int
    heading_rel_deg: float
    speed_mps: float | None
    rpm: float | None
    depth_m: float
    target: tuple[float, float]
    distance_m: float


def bearing_deg(x: float, y: float, x_w: float, y_w: float) -> float:
    """Line-of-sight bearing (deg, relative to the reference, (-180, 180]) from (x, y) to
    (x_w, y_w): atan2(dy, dx), the range the sea-trial guidance produced."""
    return math.degrees(math.atan2(y_w - y, x_w - x))


@dataclass
class MissionManager:
    """Executes ``legs`` from ``start_s`` on (class docstring of the module)."""

    legs: Sequence[Leg]
    on_timeout: str = "next"
    start_s: float = 0.0
    events: list[Event] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.legs = tuple(lg if isinstance(lg, Leg) else Leg.from_dict(lg) for lg in self.legs)
        if not self.legs:
            raise ValueError("mission: no legs")
        if self.on_timeout not in ON_TIMEOUT:
            raise ValueError(f"on_timeout: {self.on_timeout!r} is not one of {ON_TIMEOUT}")
        self.index = -1
        self.t_leg = math.nan
        self.state = "idle"
        self.last_heading = 0.0

    def _event(self, t: float, what: str, x: float, y: float, dist: float) -> None:
        self.events.append(Event(float(t), self.index, what, float(x), float(y), float(dist)))

    def _distance(self, leg: Leg, x: float, y: float) -> float:
        return math.hypot(leg.x_m - x, leg.y_m - y) if leg.kind != "time" else math.nan

    def _begin(self, i: int, t: float, x: float, y: float) -> None:
        self.index, self.t_leg = i, t
        if i >= len(self.legs):
            self.state = "done"
            self._event(t, "done", x, y, math.nan)
            return
        leg = self.legs[i]
        self.state = leg.kind
        self._event(t, "started", x, y, self._distance(leg, x, y))

    def _finished(self, leg: Leg, t: float, x: float, y: float) -> str | None:
        """What ends ``leg`` at t (None: it goes on)."""
        el = t - self.t_leg
        if leg.kind in ("time", "station"):
            return "elapsed" if el >= leg.duration_s - 1e-9 else None
        if self._distance(leg, x, y) <= 0.5 * leg.watch_circle_m:
            return "arrived"
        return "timeout" if el >= leg.timeout_s - 1e-9 else None

    def step(self, t: float, x: float, y: float) -> Guidance:
        """Advance to time ``t`` (s) at the navigated position (x, y) m and command."""
        if self.state == "idle" and t >= self.start_s - 1e-9:
            self._begin(0, t, x, y)
        while self.state in LEG_KINDS:
            leg = self.legs[self.index]
            end = self._finished(leg, t, x, y)
            if end is None:
                break
            self._event(t, end, x, y, self._distance(leg, x, y))
            if end == "timeout" and self.on_timeout == "abort":
                self.state = "aborted"
                self._event(t, "aborted", x, y, math.nan)
                break
            self._begin(self.index + 1, t, x, y)
        nan2 = (math.nan, math.nan)
        if self.state not in LEG_KINDS:
            return Guidance(self.state, self.index, self.last_heading, None, None,
                            self.legs[-1].depth_m if self.state != "idle" else 0.0, nan2,
                            math.nan)
        leg = self.legs[self.index]
        if leg.kind == "waypoint":
            hdg = bearing_deg(x, y, leg.x_m, leg.y_m)
        else:
            hdg = leg.heading_deg
        self.last_heading = hdg
        target = nan2 if leg.kind == "time" else (leg.x_m, leg.y_m)
        return Guidance(leg.kind, self.index, hdg, leg.speed_mps, leg.rpm, leg.depth_m,
                        target, self._distance(leg, x, y))


def reference_to_true(heading_rel_deg: float, reference_deg: float) -> float:
    """A heading relative to the reference -> deg true in [0, 360)."""
    return (heading_rel_deg + reference_deg) % 360.0


def body_to_reference(u: float, v: float, heading_deg: float, reference_deg: float
                      ) -> tuple[float, float]:
    """Velocity (m/s) body (forward u, starboard v) -> reference frame (x along the
    reference heading, y to starboard of it), the heading in deg true."""
    a = math.radians(heading_deg - reference_deg)
    c, s = math.cos(a), math.sin(a)
    return u * c - v * s, u * s + v * c
