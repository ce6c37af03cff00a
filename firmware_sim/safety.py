"""The safety monitor's logic as a pure class: bus samples in, a verdict and events out.

:class:`SafetyMonitor` is fed once per tick with the executive time ``t`` (s), the tick
number and the bus samples it watches (anything with ``value``, ``seq``, ``stamp`` (s)
and ``valid``, e.g. :class:`firmware_sim.bus.Sample`). It never touches the bus, a clock
or a file: :mod:`firmware_sim.tasks.safety` wraps it as an executive task, and the tests
drive it with synthetic histories.

Detection (per :class:`Channel`; the defaults are the Phoenix's bus fields,
:data:`PHOENIX_CHANNELS`):

* stale - a measurement field not rewritten for ``stale_s`` (its ``stamp`` is the tick time
  of the newest sample; the sensor tasks write only when a record arrived); a channel never
  written counts as stale once ``startup_s`` have passed since the first update;
* implausible - a fresh value outside [lo, hi] (every component), or non-finite, or its
  ``valid_field`` (e.g. ``dvl_valid``, bottom lock) False;
* stuck - new samples keep arriving but the value has not changed by a single bit for
  ``stuck_s`` (a live instrument's noise exceeds its resolution: the TCM2's ~0.12 deg vs
  0.1 deg, the ADV's ~5 mm/s vs 0.1 mm/s);
* motor link lost - the status-frame counter (``can_status_rx``) has not grown for
  ``motor_timeout_s`` (timed from the stamp of the sample that grew, not from the tick
  that saw it); plant link lost - no sensor channel has written anything for
  ``plant_link_s`` (all serial lines silent at once: the harness feeding them is gone);
  controller silent - the controller's command (``command_field``, the DCC's ``n_cmd``) not
  rewritten for ``command_timeout_s`` (the motor task would otherwise keep flying the
  last command of a dead or hung controller);
* leak - the leak field True; low battery - ``battery_v`` below ``battery_warn_v``
  (warning) / below ``battery_abort_v`` for ``battery_debounce_s`` (abort);
* loop overruns - tick numbers that jump (ticks the monitor did not see); more than
  ``overrun_abort`` missed ticks within ``overrun_window_s`` aborts.

Policy (:data:`ACTIONS`; ASSUMPTION where the dissertation gives no number, see the
:class:`SafetyPolicy` defaults):

* degrade - a stale/implausible/stuck sensor is dropped from the estimator: ``use[name]``
  False, e.g. DVL dropped -> the EKF dead-reckons on its model + ADV + nav; the state
  returns to nominal when the channel recovers (event ``recovered``);
* abort - zero thrust and surface (``thrust_ok`` False, ``surface`` True), LATCHED: motor
  link lost, plant link lost, controller silent, leak, low battery, too many overruns, depth beyond
  ``max_depth_m``;
* leak (and low battery) override - :meth:`SafetyMonitor.set_override` (operator) lifts an
  abort whose causes are all in :data:`OVERRIDABLE`: mode DRIVE_HOME, thrust allowed so the
  vehicle can be driven back (the 1999 leak alarm shut the computer down with no way home,
  phoenix-facts sec. 8); the alarms stay on and are still logged.

Every transition is a :class:`SafetyEvent` (time s, cause, action, detail) in
:attr:`SafetyMonitor.events`, oldest first.
"""

from __future__ import annotations

import math
import struct
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from firmware_sim.model import finite

NOMINAL, DEGRADED, ABORT, DRIVE_HOME = 0, 1, 2, 3
MODE_NAMES = {NOMINAL: "nominal", DEGRADED: "degraded", ABORT: "abort",
              DRIVE_HOME: "drive_home"}
#: cause -> bit in :attr:`SafetyOutput.causes`
CAUSES = ("dvl", "adv", "compass", "depth", "battery_sensor", "leak", "low_battery",
          "motor_link", "plant_link", "overrun", "depth_limit", "controller")
CAUSE_BIT = {c: 1 << i for i, c in enumerate(CAUSES)}
_F8 = struct.Struct("d")  # a scalar's bytes as np.asarray(v, float).tobytes() has them
OVERRIDABLE = frozenset({"leak", "low_battery"})
ACTIONS = ("degrade", "abort", "warn", "log", "recovered", "override", "drive_home")


@dataclass(frozen=True)
class Channel:
    """One watched sensor field. ``field``: bus name; ``stale_s`` s; ``lo``/``hi``: the
    plausible range of every component (units of the field); ``stuck_s``: s of identical
    values that mean a frozen instrument (None: not checked); ``valid_field``: optional
    boolean field that must be True."""

    name: str
    field: str
    stale_s: float
    lo: float = -math.inf
    hi: float = math.inf
    stuck_s: float | None = None
    valid_field: str | None = None


PHOENIX_CHANNELS: tuple[Channel, ...] = (
    Channel("dvl", "dvl_vel_body", 2.0, -3.0, 3.0, None, "dvl_valid"),
    Channel("adv", "adv_vel_body", 1.0, -2.0, 2.0, 3.0),
    Channel("compass", "compass_heading_deg", 1.0, 0.0, 360.0, 3.0),
    Channel("depth", "depth_m", 2.0, -1.0, 100.0),
    Channel("battery_sensor", "battery_v", 5.0, 0.0, 40.0),
)
"""The Phoenix's sensors (firmware_sim.phoenix field names). Stale limits: 4 DVL pings at
2 Hz, 6 ADV samples, 8 compass words, 20 depth readings, 5 battery readings - ASSUMPTIONS
(the text gives none). Ranges: the DVL's 3 m/s, the ADV's +/-2 m/s range setting."""


@dataclass(frozen=True)
class SafetyPolicy:
    """Thresholds (ASSUMPTIONS where the dissertation gives none). Times s, voltages V,
    depth m. ``leak_field`` / ``battery_field`` / ``motor_counter`` name bus fields."""

    channels: tuple[Channel, ...] = PHOENIX_CHANNELS
    startup_s: float = 5.0
    leak_field: str = "leak"
    battery_field: str = "battery_v"
    battery_warn_v: float = 22.0
    battery_abort_v: float = 21.0
    battery_debounce_s: float = 2.0
    motor_counter: str | None = "can_status_rx"
    motor_timeout_s: float = 0.5
    command_field: str | None = "n_cmd"
    command_timeout_s: float = 1.0
    plant_link_s: float = 1.0
    max_depth_m: float = 50.0
    overrun_window_s: float = 8.0
    overrun_abort: int = 8

    def __post_init__(self) -> None:
        for name in ("startup_s", "battery_debounce_s", "motor_timeout_s", "plant_link_s",
                     "overrun_window_s", "command_timeout_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SafetyPolicy.{name}: must be > 0, got {v!r}")
        if not self.battery_abort_v < self.battery_warn_v:
            raise ValueError(f"SafetyPolicy.battery_abort_v {self.battery_abort_v} must be "
                             f"below battery_warn_v {self.battery_warn_v}")
        names = [c.name for c in self.channels]
        if len(set(names)) != len(names):
            raise ValueError(f"SafetyPolicy.channels: duplicate names {names}")
        for c in self.channels:
            if not c.stale_s > 0 or (c.stuck_s is not None and not c.stuck_s > 0):
                raise ValueError(f"channel {c.name}: stale_s/stuck_s must be > 0")
            if not c.lo < c.hi:
                raise ValueError(f"channel {c.name}: lo {c.lo} must be below hi {c.hi}")

    def fields(self) -> tuple[str, ...]:
        """Every bus field the monitor reads (a task's ``consumes``)."""
        out = [c.field for c in self.channels] + [c.valid_field for c in self.channels
                                                   if c.valid_field]
        out += [self.leak_field, self.battery_field]
        if self.motor_counter:
            out.append(self.motor_counter)
        if self.command_field:
            out.append(self.command_field)
        return tuple(dict.fromkeys(out))


@dataclass(frozen=True)
class SafetyEvent:
    """t: executive time (s); cause: one of :data:`CAUSES`; action: one of :data:`ACTIONS`;
    detail: free text (the measured value that triggered it)."""

    t: float
    cause: str
    action: str
    detail: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {"t": self.t, "cause": self.cause, "action": self.action, "detail": self.detail}


@dataclass(frozen=True)
class SafetyOutput:
    """The verdict of one tick: mode (NOMINAL..DRIVE_HOME), thrust_ok (False: command zero
    thrust), surface (abort: surface), use (channel -> may the estimator fuse it), causes
    (bit mask of :data:`CAUSE_BIT` currently active)."""

    mode: int
    thrust_ok: bool
    surface: bool
    use: Mapping[str, bool]
    causes: int

    @property
    def mode_name(self) -> str:
        return MODE_NAMES[self.mode]


@dataclass
class _ChannelState:
    last_seq: int = -1
    last_change_t: float = math.nan
    last_value: bytes | None = None
    seen: bool = False
    bad: str = ""  # current problem: "", "stale", "implausible", "stuck"


@dataclass
class SafetyMonitor:
    """Stateful detector + policy (module docstring). Feed :meth:`update` every tick."""

    policy: SafetyPolicy = field(default_factory=SafetyPolicy)
    events: list[SafetyEvent] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._ch = {c.name: _ChannelState() for c in self.policy.channels}
        self._t0: float | None = None
        self._active: set[str] = set()  # causes active now
        self._latched: set[str] = set()  # abort causes latched
        self._override = False
        self._motor_last = (-1, math.nan)  # (counter value, time it last grew)
        self._battery_low_since: float | None = None
        self._battery_warned = False
        self._last_tick: int | None = None
        self._missed: deque[tuple[float, int]] = deque()
        self.mode = NOMINAL
        self._depth_field = next((c.field for c in self.policy.channels if c.name == "depth"),
                                 None)

    # -- operator ---------------------------------------------------------------------------
    def set_override(self, t: float, on: bool = True) -> None:
        """Operator override of an overridable abort (leak, low battery): drive home."""
        if on != self._override:
            self._override = on
            cause = ",".join(sorted(self._latched & OVERRIDABLE)) or "none"
            self._event(t, cause, "override", "on" if on else "off")

    # -- per tick ---------------------------------------------------------------------------
    def update(self, t: float, samples: Mapping[str, Any], tick: int | None = None
               ) -> SafetyOutput:
        """One tick at executive time ``t`` (s) with the watched fields' samples."""
        if self._t0 is None:
            self._t0 = t
        p = self.policy
        use = {}
        for c in p.channels:
            problem, detail = self._check(c, t, samples)
            use[c.name] = not problem
            self._transition(t, c.name, problem, detail, abort=False)
        stamps = [float(samples[c.field].stamp) for c in p.channels
                  if c.field in samples and _valid(samples[c.field])]
        newest = max(stamps, default=self._t0)
        silent = t - newest > p.plant_link_s and (stamps or t - self._t0 >= p.startup_s)
        self._transition(t, "plant_link", "silent" if silent else "",
                         f"no sensor sample for {t - newest:.2f} s", abort=True)
        self._check_leak(t, samples)
        self._check_battery(t, samples)
        self._check_motor(t, samples)
        self._check_command(t, samples)
        self._check_overrun(t, tick)
        depth = samples.get(self._depth_field) if self._depth_field else None
        deep = depth is not None and _valid(depth) and finite(depth.value) \
            and float(depth.value) > p.max_depth_m
        self._transition(t, "depth_limit", "too deep" if deep else "",
                         f"depth {float(depth.value):.2f} m" if deep else "", abort=True)
        return self._verdict(t, use)

    def _verdict(self, t: float, use: dict[str, bool]) -> SafetyOutput:
        causes = 0
        for c in self._active | self._latched:
            causes |= CAUSE_BIT[c]
        if self._latched:
            mode = DRIVE_HOME if self._override and self._latched <= OVERRIDABLE else ABORT
        elif any(not u for u in use.values()):
            mode = DEGRADED
        else:
            mode = NOMINAL
        if mode != self.mode:
            if mode == DRIVE_HOME:
                self._event(t, ",".join(sorted(self._latched)), "drive_home",
                            "override: thrust allowed with the alarm on")
            self.mode = mode
        return SafetyOutput(mode, mode != ABORT, mode == ABORT, use, causes)

    # -- detectors --------------------------------------------------------------------------
    def _check(self, c: Channel, t: float, samples: Mapping[str, Any]) -> tuple[str, str]:
        st = self._ch[c.name]
        s = samples.get(c.field)
        if s is None or not _valid(s):
            if t - self._t0 >= self.policy.startup_s:
                return "stale", "never written"
            return "", ""
        st.seen = True
        age = t - float(s.stamp)
        if age > c.stale_s:
            return "stale", f"age {age:.2f} s > {c.stale_s} s"
        v = s.value
        scalar = type(v) is float or type(v) is int or type(v) is bool
        if s.seq != st.last_seq:
            raw = _F8.pack(v) if scalar else np.asarray(v, dtype=float).tobytes()
            if raw != st.last_value or math.isnan(st.last_change_t):
                st.last_value, st.last_change_t = raw, t
            st.last_seq = s.seq
        lo, hi = c.lo, c.hi
        # every component finite and inside [lo, hi], on Python floats (a field has 1-3)
        if not all(math.isfinite(x) and lo <= x <= hi for x in (
                (float(v),) if scalar else np.asarray(v, dtype=float).ravel().tolist())):
            value = np.asarray(v, dtype=float)
            return "implausible", f"value {np.round(value, 4).tolist()} outside [{lo}, {hi}]"
        if c.valid_field:
            v = samples.get(c.valid_field)
            if v is not None and _valid(v) and not bool(v.value):
                return "implausible", f"{c.valid_field} False"
        if c.stuck_s is not None and t - st.last_change_t >= c.stuck_s:
            return "stuck", f"unchanged for {t - st.last_change_t:.2f} s"
        return "", ""

    def _check_leak(self, t: float, samples: Mapping[str, Any]) -> None:
        s = samples.get(self.policy.leak_field)
        wet = s is not None and _valid(s) and bool(s.value)
        self._transition(t, "leak", "wet" if wet else "", "leak detector wet", abort=True)

    def _check_battery(self, t: float, samples: Mapping[str, Any]) -> None:
        p = self.policy
        s = samples.get(p.battery_field)
        if s is None or not _valid(s) or not finite(s.value):
            return
        v = float(s.value)
        if v < p.battery_warn_v and not self._battery_warned:
            self._battery_warned = True
            self._event(t, "low_battery", "warn", f"{v:.2f} V < {p.battery_warn_v} V")
        if v < p.battery_abort_v:
            if self._battery_low_since is None:
                self._battery_low_since = t
        else:
            self._battery_low_since = None
        low = self._battery_low_since is not None and \
            t - self._battery_low_since >= p.battery_debounce_s
        self._transition(t, "low_battery", "low" if low else "",
                         f"{v:.2f} V < {p.battery_abort_v} V for {p.battery_debounce_s} s",
                         abort=True)

    def _check_motor(self, t: float, samples: Mapping[str, Any]) -> None:
        p = self.policy
        if not p.motor_counter:
            return
        s = samples.get(p.motor_counter)
        n = int(s.value) if s is not None and _valid(s) else -1
        last, since = self._motor_last
        if n > last:  # it grew at the tick that wrote it (the motor task runs after this
            since = min(t, float(s.stamp))  # monitor in a tick: its stamp is a tick old)
            self._motor_last = (n, since)
        if math.isnan(since):
            lost = t - self._t0 >= p.startup_s
            detail = "no status frame ever"
        else:
            lost = t - since > p.motor_timeout_s
            detail = f"no status frame for {t - since:.2f} s"
        self._transition(t, "motor_link", "lost" if lost else "", detail, abort=True)

    def _check_command(self, t: float, samples: Mapping[str, Any]) -> None:
        """Controller silent: its command not rewritten for ``command_timeout_s`` (its stamp
        is the tick that wrote it; the controller runs after this monitor in a tick, so a
        live one is one tick old); never written counts once ``startup_s`` have passed."""
        p = self.policy
        if not p.command_field:
            return
        s = samples.get(p.command_field)
        if s is not None and _valid(s):
            age = t - float(s.stamp)
            silent, detail = age > p.command_timeout_s, f"no command for {age:.2f} s"
        else:
            silent = t - self._t0 >= p.startup_s
            detail = "no command ever"
        self._transition(t, "controller", "silent" if silent else "", detail, abort=True)

    def _check_overrun(self, t: float, tick: int | None) -> None:
        p = self.policy
        if tick is None:
            return
        if self._last_tick is not None and tick > self._last_tick + 1:
            missed = tick - self._last_tick - 1
            self._missed.append((t, missed))
            self._event(t, "overrun", "log", f"{missed} tick(s) missed before tick {tick}")
        self._last_tick = tick
        while self._missed and t - self._missed[0][0] > p.overrun_window_s:
            self._missed.popleft()
        total = sum(m for _, m in self._missed)
        self._transition(t, "overrun", "too many" if total > p.overrun_abort else "",
                         f"{total} ticks missed in {p.overrun_window_s} s", abort=True)

    # -- bookkeeping ------------------------------------------------------------------------
    def _transition(self, t: float, cause: str, problem: str, detail: str, abort: bool) -> None:
        """Record a change of ``cause`` (problem '' = healthy)."""
        if cause in self._ch:
            st = self._ch[cause]
            if problem == st.bad:
                return
            prev, st.bad = st.bad, problem
            if problem:
                self._active.add(cause)
                self._event(t, cause, "degrade", f"{problem}: {detail}")
            elif prev:
                self._active.discard(cause)
                self._event(t, cause, "recovered", f"was {prev}")
            return
        if problem and cause not in self._active:
            self._active.add(cause)
            if abort and cause not in self._latched:
                self._latched.add(cause)
                self._event(t, cause, "abort", f"{problem}: {detail}; zero thrust, surface")
        elif not problem and cause in self._active:
            self._active.discard(cause)
            self._event(t, cause, "log", "condition cleared (abort stays latched)")

    def _event(self, t: float, cause: str, action: str, detail: str) -> None:
        self.events.append(SafetyEvent(float(t), cause, action, detail))

    def summary(self) -> list[dict[str, Any]]:
        """The events as JSON-ready dicts (the run summary's ``safety_events``)."""
        return [e.as_dict() for e in self.events]


def gate_thrust(command: Any, thrust_ok: Any) -> np.ndarray:
    """The actuator command the firmware sends, given the law's ``command`` (any units:
    rev/s, volts; scalar or array) and the monitor's ``thrust_ok`` verdict (bool, or a
    per-element bool array): the command where thrust is allowed, 0 where the monitor
    aborted (thrust_ok False). ``thrust_ok`` None (no verdict on the bus yet) allows.
    The motor task (:mod:`firmware_sim.tasks.motor`) and the in-process drills apply
    this one function, so an abort check measures the firmware's own output."""
    if thrust_ok is None or thrust_ok is True:  # one verdict (the motor task's tick)
        return np.array(command, dtype=float)
    if thrust_ok is False:
        return np.zeros(np.shape(command))
    return np.where(np.asarray(thrust_ok, dtype=bool), np.asarray(command, dtype=float), 0.0)


def _valid(s: Any) -> bool:
    return bool(getattr(s, "valid", True)) and math.isfinite(float(getattr(s, "stamp", 0.0)))

