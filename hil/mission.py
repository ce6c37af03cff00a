"""Mission files (TOML): parsed and validated here, and only here.

A mission file is the script the Phoenix's mission manager (firmware_sim.mission) executes,
in the form of the AUVFEST '98 runs of Table D.1::

    name = "auvfest-1104-12"
    scenario = "auvfest"          # the sea and vehicle flown (a scenario name or path)
    reference_deg = 85.0          # the initialised reference (deg true): x along it
    shortest_turn = true          # false: the sea-trial bug (turns the long way)
    on_timeout = "next"           # a timed-out waypoint: go on ("next") or end ("abort")
    duration_s = 1500.0           # run length (default: the legs' durations/timeouts)

    [gyro]                        # the directional-gyro offset the firmware applies
    offset_deg = 0.0
    offset_sign = -1              # -1 subtracts (right), +1 the sea-trial sign error

    [defaults]                    # any leg field, for every leg that does not give it
    speed_mps = 0.8
    depth_m = 1.0
    watch_circle_m = 6.0          # DIAMETER (m), as Table D.1 states it
    timeout_factor = 1.5          # a waypoint without timeout_s: 1.5 x leg / speed + 20 s
    timeout_margin_s = 20.0       # (or timeout_s = 150.0 here: the same for every leg)

    [[leg]]
    type = "waypoint"             # time | waypoint | station
    x_m = 50.0                    # reference frame: x along reference_deg, y to starboard
    y_m = 0.0

Leg fields: ``time``: heading_deg (relative to the reference), duration_s, speed_mps or
rpm, depth_m; ``waypoint``: x_m, y_m (required), watch_circle_m, timeout_s, speed_mps or
rpm, depth_m; ``station``: x_m, y_m, heading_deg, duration_s, depth_m (the DCC holds the
point in surge). Units: m, s, deg, rpm, m/s.

Errors name the file, the LINE and the field: ``FILE:LINE: leg 3 (waypoint): y_m is
required``. tomllib reports line numbers only for syntax errors, so the lines of tables
and keys are found in the source text (:func:`_locate`): each ``[[leg]]`` header in
order, then the ``key =`` line inside that table (a missing key: the table's header
line). Legs must be ``[[leg]]`` tables (an inline array of tables has no lines of its own
and is refused).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from firmware_sim.mission import LEG_KINDS, ON_TIMEOUT, Leg

MISSION_DIR = Path(__file__).with_name("missions")
TOP_KEYS = {"name": str, "description": str, "scenario": str, "reference_deg": float,
            "shortest_turn": bool, "on_timeout": str, "duration_s": float}
GYRO_KEYS = {"offset_deg": float, "offset_sign": int}
LEG_FIELDS: dict[str, dict[str, tuple[type, bool]]] = {
    # field: (type, required)
    "time": {"heading_deg": (float, True), "duration_s": (float, True),
             "speed_mps": (float, False), "rpm": (float, False), "depth_m": (float, False)},
    "waypoint": {"x_m": (float, True), "y_m": (float, True), "watch_circle_m": (float, True),
                 "timeout_s": (float, True), "speed_mps": (float, False),
                 "rpm": (float, False), "depth_m": (float, False)},
    "station": {"x_m": (float, True), "y_m": (float, True), "heading_deg": (float, True),
                "duration_s": (float, True), "depth_m": (float, False)},
}
ALL_LEG_FIELDS = sorted({k for f in LEG_FIELDS.values() for k in f})
DEFAULT_SCENARIO = "auvfest"
TIMEOUT_RULE = ("timeout_factor", "timeout_margin_s")
"""``[defaults]`` keys of the waypoint timeout rule (:func:`_rule_timeout`)."""
_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\"']+)\s*\]\]?")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-]+)\s*=")


class MissionError(ValueError):
    """A bad mission file; the message names the file, the line and the field."""


@dataclass(frozen=True)
class Mission:
    """A validated mission: the legs (firmware_sim.mission.Leg), their source lines, and
    the header (module docstring)."""

    name: str
    legs: tuple[Leg, ...]
    lines: tuple[int, ...]
    scenario: str = DEFAULT_SCENARIO
    description: str = ""
    reference_deg: float | None = None
    shortest_turn: bool = True
    on_timeout: str = "next"
    duration_s: float | None = None
    offset_deg: float = 0.0
    offset_sign: int = -1
    source: str = ""
    extra: dict = field(default_factory=dict)

    def run_duration_s(self) -> float:
        """``duration_s`` or, without it, the sum of the legs' durations and timeouts plus
        60 s (a run that outlives every leg)."""
        if self.duration_s is not None:
            return self.duration_s
        return 60.0 + sum(lg.duration_s if lg.kind != "waypoint" else lg.timeout_s
                          for lg in self.legs)

    def firmware_params(self, reference_deg: float) -> dict[str, Any]:
        """The mission task's parameters (plain JSON): legs and settings."""
        legs = [{"type": lg.kind, **{k: getattr(lg, k) for k in ALL_LEG_FIELDS
                                     if getattr(lg, k, None) is not None}}
                for lg in self.legs]
        for d in legs:  # JSON has no infinity; a time/station leg has no timeout
            if not math.isfinite(d.get("timeout_s", 0.0)):
                d.pop("timeout_s")
        return {"legs": legs, "on_timeout": self.on_timeout,
                "reference_deg": float(reference_deg)}


class _Lines:
    """Line numbers of tables and keys in a TOML source (module docstring)."""

    def __init__(self, text: str) -> None:
        self.tables: list[tuple[str, bool, int]] = []  # (name, array?, line)
        self.keys: dict[int, dict[str, int]] = {}  # table index (-1: top) -> key -> line
        cur = -1
        self.keys[cur] = {}
        for n, line in enumerate(text.splitlines(), 1):
            s = line.split("#", 1)[0]
            m = _HEADER.match(s)
            if m:
                self.tables.append((m.group(2).strip("\"'"), m.group(1) == "[[", n))
                cur = len(self.tables) - 1
                self.keys[cur] = {}
                continue
            k = _KEY.match(s)
            if k:
                self.keys[cur].setdefault(k.group(1), n)

    def table(self, name: str, index: int = 0) -> int | None:
        """Position (in :attr:`tables`) of the ``index``-th table called ``name``."""
        hits = [i for i, t in enumerate(self.tables) if t[0] == name]
        return hits[index] if index < len(hits) else None

    def line(self, table: int | None, key: str | None = None) -> int:
        """Line of ``key`` in table position ``table`` (-1/None: the top level), or of the
        table's header if the key is not there (1 for the top level)."""
        t = -1 if table is None else table
        if key is not None and key in self.keys.get(t, {}):
            return self.keys[t][key]
        return self.tables[t][2] if t >= 0 else 1


def _typed(value: Any, typ: type, where: str) -> Any:
    if typ is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where}: expected true/false, got {value!r}")
        return value
    if typ is str:
        if not isinstance(value, str):
            raise ValueError(f"{where}: expected a string, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: expected a number, got {value!r}")
    if typ is int:
        if int(value) != value:
            raise ValueError(f"{where}: expected an integer, got {value!r}")
        return int(value)
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{where}: must be finite, got {value!r}")
    return v


def parse(text: str, source: str = "<mission>") -> Mission:
    """A validated :class:`Mission` from TOML ``text``; :class:`MissionError` naming
    ``source``, the line and the field otherwise."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(f"{source}: {exc}") from None
    loc = _Lines(text)

    def fail(line: int, msg: str) -> MissionError:
        return MissionError(f"{source}:{line}: {msg}")

    for key in data:
        if key not in TOP_KEYS and key not in ("gyro", "defaults", "leg"):
            raise fail(loc.line(None, key), f"unknown key {key!r}; known: "
                       f"{', '.join([*TOP_KEYS, 'gyro', 'defaults', 'leg'])}")
    head: dict[str, Any] = {}
    for key, typ in TOP_KEYS.items():
        if key in data:
            try:
                head[key] = _typed(data[key], typ, key)
            except ValueError as exc:
                raise fail(loc.line(None, key), str(exc)) from None
    if head.get("on_timeout", "next") not in ON_TIMEOUT:
        raise fail(loc.line(None, "on_timeout"), f"on_timeout: {head['on_timeout']!r} is "
                   f"not one of {', '.join(ON_TIMEOUT)}")
    if "duration_s" in head and not head["duration_s"] > 0:
        raise fail(loc.line(None, "duration_s"), f"duration_s: must be > 0, got "
                   f"{head['duration_s']}")
    gyro = _table(data, "gyro", GYRO_KEYS, loc, fail)
    if gyro.get("offset_sign", -1) not in (-1, 1):
        raise fail(loc.line(loc.table("gyro"), "offset_sign"),
                   f"gyro.offset_sign: -1 or +1, got {gyro['offset_sign']}")
    defaults = _table(data, "defaults", {k: float for k in (*ALL_LEG_FIELDS, *TIMEOUT_RULE)},
                      loc, fail)
    rule = {k: defaults.pop(k) for k in TIMEOUT_RULE if k in defaults}
    raw_legs = data.get("leg")
    if raw_legs is None:
        raise fail(1, "no [[leg]] tables: a mission needs at least one leg")
    if not isinstance(raw_legs, list) or loc.table("leg", len(raw_legs) - 1) is None:
        raise fail(loc.line(None, "leg"), "leg: write each leg as a [[leg]] table")
    legs, lines = [], []
    here = (0.0, 0.0)  # the mission starts at the reference frame's origin
    for i, raw in enumerate(raw_legs):
        pos = loc.table("leg", i)
        leg_defaults = dict(defaults)
        if isinstance(raw, dict) and raw.get("type") == "waypoint":
            t = _rule_timeout(raw, defaults, rule, here)
            if t is not None and "timeout_s" not in defaults:
                leg_defaults["timeout_s"] = t
        legs.append(_leg(i, raw, leg_defaults, pos, loc, fail))
        lines.append(loc.line(pos))
        if legs[-1].kind != "time":
            here = (legs[-1].x_m, legs[-1].y_m)
    return Mission(name=head.get("name", Path(source).stem), legs=tuple(legs),
                   lines=tuple(lines), scenario=head.get("scenario", DEFAULT_SCENARIO),
                   description=head.get("description", ""),
                   reference_deg=head.get("reference_deg"),
                   shortest_turn=head.get("shortest_turn", True),
                   on_timeout=head.get("on_timeout", "next"),
                   duration_s=head.get("duration_s"), offset_deg=gyro.get("offset_deg", 0.0),
                   offset_sign=gyro.get("offset_sign", -1), source=source)


def _rule_timeout(raw: dict, defaults: dict, rule: dict, here: tuple[float, float]
                  ) -> float | None:
    """A waypoint's timeout by the ``[defaults]`` rule timeout_factor x (leg length / speed)
    + timeout_margin_s (s), the leg from the previous waypoint or station (the origin
    first); None without the rule, a speed or the coordinates (then the leg must give
    timeout_s itself)."""
    speed = raw.get("speed_mps", None if "rpm" in raw else defaults.get("speed_mps"))
    if not rule or speed is None or not isinstance(speed, int | float) or speed <= 0:
        return None
    try:
        d = math.hypot(float(raw["x_m"]) - here[0], float(raw["y_m"]) - here[1])
    except (KeyError, TypeError, ValueError):
        return None
    return rule.get("timeout_factor", 1.0) * d / float(speed) + rule.get("timeout_margin_s", 0.0)


def _table(data: dict, name: str, keys: dict[str, type], loc: _Lines, fail) -> dict[str, Any]:
    t = data.get(name, {})
    pos = loc.table(name)
    if not isinstance(t, dict):
        raise fail(loc.line(None, name), f"{name}: expected a table")
    out = {}
    for key, value in t.items():
        if key not in keys:
            raise fail(loc.line(pos, key), f"{name}: unknown field {key!r}; known: "
                       f"{', '.join(keys)}")
        try:
            out[key] = _typed(value, keys[key], f"{name}.{key}")
        except ValueError as exc:
            raise fail(loc.line(pos, key), str(exc)) from None
    return out


def _leg(i: int, raw: Any, defaults: dict[str, Any], pos: int | None, loc: _Lines,
         fail) -> Leg:
    """Leg ``i`` (0-based; messages count from 1) validated against :data:`LEG_FIELDS`."""
    what = f"leg {i + 1}"
    if not isinstance(raw, dict):
        raise fail(loc.line(pos), f"{what}: expected a table")
    kind = raw.get("type")
    if kind is None:
        raise fail(loc.line(pos), f"{what}: type is required ({', '.join(LEG_KINDS)})")
    if kind not in LEG_FIELDS:
        raise fail(loc.line(pos, "type"), f"{what}: type: unknown leg type {kind!r}; known: "
                   f"{', '.join(LEG_KINDS)}")
    what = f"{what} ({kind})"
    spec = LEG_FIELDS[kind]
    kw: dict[str, Any] = {}
    for key, value in raw.items():
        if key == "type":
            continue
        if key not in spec:
            raise fail(loc.line(pos, key), f"{what}: unknown field {key!r}; known for a "
                       f"{kind} leg: {', '.join(spec)}")
        try:
            kw[key] = _typed(value, spec[key][0], f"{what}: {key}")
        except ValueError as exc:
            raise fail(loc.line(pos, key), str(exc)) from None
    for key, (_, required) in spec.items():
        if key not in kw and key in defaults and not (
                key in ("speed_mps", "rpm") and ("speed_mps" in kw or "rpm" in kw)):
            kw[key] = defaults[key]
        if required and key not in kw:
            raise fail(loc.line(pos), f"{what}: {key} is required")
    for key in ("duration_s", "timeout_s", "watch_circle_m", "rpm", "speed_mps"):
        if key in kw and not kw[key] > 0:
            raise fail(loc.line(pos, key), f"{what}: {key} must be > 0, got {kw[key]}")
    if kw.get("depth_m", 0.0) < 0:
        raise fail(loc.line(pos, "depth_m"), f"{what}: depth_m must be >= 0 (positive down), "
                   f"got {kw['depth_m']}")
    if kind != "station" and ("speed_mps" in kw) == ("rpm" in kw):
        raise fail(loc.line(pos, "rpm" if "rpm" in kw else None),
                   f"{what}: give exactly one of speed_mps and rpm")
    try:
        return Leg(kind=kind, **kw)
    except ValueError as exc:
        raise fail(loc.line(pos), f"{what}: {exc}") from None


def resolve(name_or_path: str) -> Path:
    """A shipped mission by name (hil/missions/NAME.toml) or a file path; MissionError."""
    p = MISSION_DIR / f"{name_or_path}.toml"
    if p.is_file():
        return p
    q = Path(name_or_path)
    if q.is_file():
        return q
    names = ", ".join(sorted(m.stem for m in MISSION_DIR.glob("*.toml")))
    raise MissionError(f"{name_or_path!r}: no such file or shipped mission "
                       f"(shipped: {names})")


def load(name_or_path: str) -> Mission:
    """Parse and validate a mission file (by path or shipped name)."""
    path = resolve(name_or_path)
    return parse(path.read_text(), str(path))
