"""Wiring: the two computers (process groups), their tasks, and the start-up checks.

An :class:`ExecutiveConfig` lists the bus fields and the computers; each
:class:`Computer` lists :class:`TaskSpec` s (a Task class path plus JSON parameters).
:func:`plan` checks the configuration and resolves it into a :class:`Plan` (what each task
reads and writes, its divisor of the tick, its stage); every error is raised at start-up as
a :class:`ConfigError` whose message names the culprit.

Stages make a tick deterministic. Tasks are ordered by computer, then as listed, observers
(the logger) last. If task B reads a field task A writes, or A reads one B writes, the
later-listed of the two runs in a later stage: a task sees this tick's values of fields
written by tasks listed before it and last tick's values of fields written by tasks listed
after it (e.g. navigation listed before the DCC reads last tick's commanded rpm). Tasks in
one stage share no field, so running them concurrently cannot change any value read.

Processes (:attr:`Plan.units`): realtime runs every task in its own process (the clock
releases each at its deadline and cuts an overrun short). Lockstep has no deadline, and its
stages run one after the other whatever the processes; ``lockstep_processes`` says how the
tasks share them:

* "firmware" (the default): every task of both computers in one process,
  ``firmware.all``, which runs the stages in order; a Phoenix tick wakes it and the logger.
  The computers still talk only through the shared-memory bus and its lock, as every task
  reads and writes it; only the process wake-ups between them are gone (against
  "computer": 1.24-1.44x in 5 alternating pairs of bench_hil runs on a loaded host, 1.01x
  in 4 pairs on a quiet one);
* "computer": the tasks of one computer share one process, ``computer.<name>``;
* "task": a process per task, as realtime.

The same values in the same order in every layout, since a stage's tasks share no field
(the logs are byte-identical). Observers (the logger, which overlaps the next tick) and
tasks with a ``task_crash`` or ``task_hang`` fault (a fault of their own process) keep a
process each.
"""

from __future__ import annotations

import importlib
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from firmware_sim.schema import Field, Schema, field_list

RESERVED = ("clock", "supervisor")
MODES = ("realtime", "lockstep")
LOCKSTEP_PROCESSES = ("computer", "firmware", "task")
PROCESS_FAULTS = ("task_crash", "task_hang")
"""Task faults that act on the task's process: such a task never shares one."""


class ConfigError(ValueError):
    """A configuration refused at start-up; the message names the culprit."""


@dataclass(frozen=True)
class TaskSpec:
    """One task instance: ``cls`` is ``"package.module:ClassName"`` (or the class itself),
    ``params`` JSON-serialisable keyword arguments for its constructor. ``consumes``,
    ``produces``, ``frequency`` (Hz) and ``priority`` (SCHED_FIFO 1-99, None = normal)
    override the class attributes when given. ``faults``: the injected faults of this task
    (:meth:`drivers.fault_injection.FaultSpec.as_dict` dicts, target ``task.<name>``, kinds
    :data:`firmware_sim.task_faults.KINDS`), applied by the task process itself
    (:mod:`firmware_sim.task_faults`); they travel with the plan."""

    name: str
    cls: Any
    params: dict = field(default_factory=dict)
    consumes: tuple[str, ...] | None = None
    produces: tuple[str, ...] | None = None
    frequency: float | None = None
    priority: int | None = None
    faults: tuple[dict, ...] = ()


@dataclass(frozen=True)
class Computer:
    """A process group: ``mission`` (the QNX PC-104) or ``execution`` (the OS-9 GESPAC)."""

    name: str
    tasks: tuple[TaskSpec, ...]


@dataclass(frozen=True)
class ClockSpec:
    """The tick: period (s), the computer that owns it, SCHED_FIFO priority (None = normal),
    and spin (us) before each deadline (0 = pure clock_nanosleep)."""

    period: float = 0.125
    computer: str = "execution"
    priority: int | None = 80
    spin_us: float = 0.0


@dataclass(frozen=True)
class ExecutiveConfig:
    """Everything the supervisor needs. ``mode``: "realtime" or "lockstep".
    ``safe_hook``: optional callable (or ``"module:function"``) the supervisor calls with
    ``(bus, {field: safe value})`` at shutdown if an actuator task could not command its
    safe values itself (e.g. it was killed). ``task_priority``: SCHED_FIFO priority of
    every task that does not set its own (None: SCHED_OTHER); keep it below the clock's.
    ``watchdog_periods``: realtime, a fault if no tick completes for this many periods
    (a dead process is noticed at once, through its pidfd, whatever this is).
    ``gc_freeze``: every executive process freezes its heap after start-up
    (:func:`firmware_sim.rt.freeze_heap`); False only to measure what that prevents.
    ``lockstep_processes``: "firmware" (every task in one process in lockstep, see the
    module docstring), "computer" (a computer's tasks share a process) or "task" (a
    process per task, as realtime always has)."""

    fields: tuple[Field, ...]
    computers: tuple[Computer, ...]
    clock: ClockSpec = ClockSpec()
    mode: str = "realtime"
    safe_hook: Any = None
    task_priority: int | None = None
    start_timeout: float = 20.0
    lockstep_timeout: float = 5.0
    watchdog_periods: float = 2.5
    gc_freeze: bool = True
    lockstep_processes: str = "firmware"

    def task_names(self) -> tuple[str, ...]:
        """Every configured task name, computer by computer."""
        return tuple(t.name for c in self.computers for t in c.tasks)

    def with_task(self, name: str, **changes: Any) -> ExecutiveConfig:
        """A copy with the TaskSpec ``name`` changed (``dataclasses.replace`` keywords, e.g.
        ``params=...``); ConfigError naming an unknown task."""
        if name not in self.task_names():
            raise ConfigError(f"task {name!r}: no such task (configured: "
                              f"{', '.join(self.task_names())})")
        comps = tuple(replace(c, tasks=tuple(replace(t, **changes) if t.name == name else t
                                             for t in c.tasks)) for c in self.computers)
        return replace(self, computers=comps)

    def with_task_faults(self, faults: Iterable[Any]) -> ExecutiveConfig:
        """A copy with each fault (a FaultSpec or its ``as_dict()``) on target
        ``task.<name>`` appended to that task's ``faults``; ConfigError naming a target that
        is not a configured task (faults on other targets are not the executive's)."""
        from firmware_sim.task_faults import TARGET_PREFIX

        names = self.task_names()
        cfg = self
        for f in faults:
            d = dict(f.as_dict() if hasattr(f, "as_dict") else f)
            target = str(d.get("target", ""))
            name = target[len(TARGET_PREFIX):] if target.startswith(TARGET_PREFIX) else None
            if name not in names:
                known = ", ".join(TARGET_PREFIX + n for n in names)
                raise ConfigError(f"fault {d.get('kind')}@{target}: not an executive task "
                                  f"(targets: {known})")
            spec = next(t for c in cfg.computers for t in c.tasks if t.name == name)
            cfg = cfg.with_task(name, faults=(*spec.faults, d))
        return cfg


@dataclass(frozen=True)
class PlannedTask:
    name: str
    cls: str
    params: dict
    computer: str
    consumes: tuple[str, ...]
    produces: tuple[str, ...]
    divisor: int
    stage: int
    priority: int | None
    observer: bool
    faults: tuple[dict, ...] = ()

    @property
    def snapshot_only(self) -> bool:
        """An observer with no outputs and no faults (the logger): it owes a tick only its
        snapshot of the bus, so its own work overlaps the next tick
        (:mod:`firmware_sim.task`, :mod:`firmware_sim.chain`)."""
        return self.observer and not self.produces and not self.faults


@dataclass(frozen=True)
class Plan:
    """The checked configuration, as stored in the bus block (``schema.extra``)."""

    period: float
    mode: str
    clock_computer: str
    clock_priority: int | None
    spin_us: float
    computers: tuple[str, ...]
    tasks: tuple[PlannedTask, ...]
    safe_hook: str | None
    start_timeout: float
    lockstep_timeout: float
    watchdog_periods: float = 2.5
    gc_freeze: bool = True
    notes: tuple[str, ...] = ()
    lockstep_processes: str = "firmware"

    @property
    def stages(self) -> list[list[str]]:
        n = max((t.stage for t in self.tasks), default=-1) + 1
        return [[t.name for t in self.tasks if t.stage == s] for s in range(n)]

    @property
    def units(self) -> dict[str, tuple[str, ...]]:
        """The executive's task processes: name -> the tasks it runs, in plan order (see
        the module docstring). A process of one task is named after it, a shared one
        ``firmware.all`` or ``computer.<name>`` (a dot no task name has)."""
        units: dict[str, tuple[str, ...]] = {}
        share = self.mode == "lockstep" and self.lockstep_processes != "task"
        groups = [("firmware.all", self.computers)] if self.lockstep_processes == "firmware" \
            else [(f"computer.{c}", (c,)) for c in self.computers]
        for unit, comps in groups:
            alone = [t.name for t in self.tasks if t.computer in comps and (
                not share or t.observer or any(f.get("kind") in PROCESS_FAULTS
                                               for f in t.faults))]
            shared = tuple(t.name for t in self.tasks
                           if t.computer in comps and t.name not in alone)
            if len(shared) > 1:
                units[unit] = shared
            else:
                alone += shared
            units.update((n, (n,)) for n in alone)
        return units

    def computers_of(self, roles: Iterable[str]) -> str:
        """The computer(s) of tasks ``roles``, in plan order, joined by "+" (the process
        group a process of these tasks belongs to; "mission+execution" for
        ``firmware.all``)."""
        comp = {t.name: t.computer for t in self.tasks}
        return "+".join(dict.fromkeys(comp[r] for r in roles))

    def unit_of(self) -> dict[str, str]:
        """Task name -> the name of the process that runs it."""
        return {r: u for u, roles in self.units.items() for r in roles}

    def task(self, name: str) -> PlannedTask:
        for t in self.tasks:
            if t.name == name:
                return t
        raise KeyError(name)

    def to_json(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "tasks"}
        d["tasks"] = [dict(t.__dict__) for t in self.tasks]
        return json.loads(json.dumps(d))

    @classmethod
    def from_json(cls, d: dict) -> Plan:
        tasks = tuple(PlannedTask(**{**t, "consumes": tuple(t["consumes"]),
                                     "produces": tuple(t["produces"]),
                                     "faults": tuple(t.get("faults", ()))})
                      for t in d["tasks"])
        rest = {k: v for k, v in d.items() if k != "tasks"}
        rest["computers"] = tuple(rest["computers"])
        rest["notes"] = tuple(rest.get("notes", ()))
        return cls(tasks=tasks, **rest)


def class_path(cls: Any) -> str:
    """``"module:Qualified.Name"`` of a class or function (strings pass through)."""
    return cls if isinstance(cls, str) else f"{cls.__module__}:{cls.__qualname__}"


def load_class(path: str) -> Any:
    """Import ``"module:Qualified.Name"``."""
    mod, _, qual = path.partition(":")
    if not mod or not qual:
        raise ConfigError(f"task class {path!r}: expected 'module:ClassName'")
    try:
        obj: Any = importlib.import_module(mod)
        for part in qual.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"task class {path!r}: cannot import ({exc})") from None
    return obj


def _names(value: Any, what: str) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence):
        raise ConfigError(f"{what}: expected a list of field names, got {value!r}")
    return tuple(value)


def plan(config: ExecutiveConfig) -> Plan:
    """Check ``config`` and resolve it; raise :class:`ConfigError` naming the culprit."""
    from firmware_sim.task import Task  # local: task imports this module
    from firmware_sim.task_faults import check_faults

    period = config.clock.period
    if not (isinstance(period, int | float) and math.isfinite(period) and period > 0):
        raise ConfigError(f"clock period: must be > 0 s, got {period!r}")
    for opt in ("start_timeout", "lockstep_timeout", "watchdog_periods"):
        v = getattr(config, opt)
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ConfigError(f"{opt}: must be > 0, got {v!r}")
    if config.watchdog_periods < 1.5:
        raise ConfigError(f"watchdog_periods: must be >= 1.5 (a tick takes up to one period "
                          f"to complete), got {config.watchdog_periods}")
    if config.mode not in MODES:
        raise ConfigError(f"mode: must be one of {MODES}, got {config.mode!r}")
    if config.lockstep_processes not in LOCKSTEP_PROCESSES:
        raise ConfigError(f"lockstep_processes: must be one of {LOCKSTEP_PROCESSES}, "
                          f"got {config.lockstep_processes!r}")
    if config.clock.spin_us < 0 or config.clock.spin_us * 1e-6 >= period:
        raise ConfigError(f"clock spin_us: must be in [0, period), got {config.clock.spin_us}")
    if config.clock.priority is not None and not 1 <= config.clock.priority <= 99:
        raise ConfigError(f"clock priority: must be 1..99 or None, got {config.clock.priority}")
    fields = field_list(config.fields)
    try:
        schema = Schema(fields)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    by_name = schema.by_name()
    comp_names = [c.name for c in config.computers]
    if len(set(comp_names)) != len(comp_names):
        raise ConfigError(f"computer names repeated: {comp_names}")
    if config.clock.computer not in comp_names:
        raise ConfigError(f"clock computer {config.clock.computer!r} is not one of {comp_names}")

    resolved: list[dict] = []
    seen: set[str] = set()
    for comp in config.computers:
        for spec in comp.tasks:
            n = spec.name
            if not isinstance(n, str) or not n.replace("_", "a").isalnum():
                raise ConfigError(f"task name {n!r}: use letters, digits and '_'")
            if n in RESERVED:
                raise ConfigError(f"task name {n!r} is reserved")
            if n in seen:
                raise ConfigError(f"task name {n!r} used twice")
            seen.add(n)
            cls = load_class(class_path(spec.cls))
            if not (isinstance(cls, type) and issubclass(cls, Task)):
                raise ConfigError(f"task {n!r}: {class_path(spec.cls)} is not a Task subclass")
            try:
                json.dumps(spec.params)
            except TypeError as exc:
                raise ConfigError(f"task {n!r}: params not JSON-serialisable ({exc})") from None
            observer = bool(cls.observer)
            consumes = _names(spec.consumes if spec.consumes is not None else cls.consumes,
                              f"task {n!r} consumes")
            produces = _names(spec.produces if spec.produces is not None else cls.produces,
                              f"task {n!r} produces")
            if observer:
                consumes = schema.names
            freq = spec.frequency if spec.frequency is not None else cls.frequency
            divisor = 1
            if freq is not None:
                if not (isinstance(freq, int | float) and math.isfinite(freq) and freq > 0):
                    raise ConfigError(f"task {n!r}: frequency must be > 0 Hz, got {freq!r}")
                ratio = 1.0 / (period * freq)
                divisor = round(ratio)
                if divisor < 1 or abs(ratio - divisor) > 1e-9 * max(1.0, ratio):
                    raise ConfigError(f"task {n!r}: frequency {freq:g} Hz is not the tick rate "
                                      f"{1 / period:g} Hz divided by a whole number")
            prio = spec.priority if spec.priority is not None else cls.priority
            if prio is None:
                prio = config.task_priority
            if prio is not None and not 1 <= prio <= 99:
                raise ConfigError(f"task {n!r}: priority must be 1..99 or None, got {prio}")
            for f in consumes:
                if f not in by_name:
                    raise ConfigError(f"task {n!r} consumes unknown field {f!r}")
            for f in produces:
                if f not in by_name:
                    raise ConfigError(f"task {n!r} produces unknown field {f!r}")
            try:
                faults = check_faults(n, spec.faults)
            except ValueError as exc:
                raise ConfigError(str(exc)) from None
            resolved.append(dict(name=n, cls=class_path(spec.cls), params=dict(spec.params),
                                 computer=comp.name, consumes=consumes, produces=produces,
                                 divisor=divisor, priority=prio, observer=observer,
                                 faults=faults))

    writers: dict[str, str] = {}
    for t in resolved:
        for f in t["produces"]:
            if f in writers:
                raise ConfigError(f"field {f!r} has two writers: tasks {writers[f]!r} and "
                                  f"{t['name']!r}")
            writers[f] = t["name"]
    for f, w in writers.items():
        if by_name[f].writer != w:
            raise ConfigError(f"task {w!r} writes field {f!r}, whose declared writer is "
                              f"{by_name[f].writer!r}")
    notes = []
    for t in resolved:
        for f in t["consumes"]:
            if f not in writers:
                if t["observer"]:
                    continue
                raise ConfigError(f"task {t['name']!r} reads field {f!r}, which nobody writes "
                                  f"(declared writer {by_name[f].writer!r} is not configured "
                                  "or does not produce it)")
    for f in fields:
        if f.name not in writers:
            notes.append(f"field {f.name!r} has no configured writer (writer "
                         f"{f.writer!r}); it stays invalid")

    # stages (see module docstring); observers run last, one per stage
    ordered = [t for t in resolved if not t["observer"]] + [t for t in resolved if t["observer"]]
    stage: dict[str, int] = {}
    for i, t in enumerate(ordered):
        if t["observer"]:
            continue
        mine_r, mine_w = set(t["consumes"]), set(t["produces"])
        s = 0
        for u in ordered[:i]:
            if mine_r & set(u["produces"]) or mine_w & set(u["consumes"]):
                s = max(s, stage[u["name"]] + 1)
        stage[t["name"]] = s
    nxt = max(stage.values(), default=-1) + 1
    for t in ordered:
        if t["observer"]:
            stage[t["name"]] = nxt
            nxt += 1
    tasks = tuple(PlannedTask(stage=stage[t["name"]], **t) for t in ordered)
    return Plan(period=float(period), mode=config.mode, clock_computer=config.clock.computer,
                clock_priority=config.clock.priority, spin_us=float(config.clock.spin_us),
                computers=tuple(comp_names), tasks=tasks,
                safe_hook=None if config.safe_hook is None else class_path(config.safe_hook),
                start_timeout=float(config.start_timeout),
                lockstep_timeout=float(config.lockstep_timeout),
                watchdog_periods=float(config.watchdog_periods),
                gc_freeze=bool(config.gc_freeze), notes=tuple(notes),
                lockstep_processes=config.lockstep_processes)


def bus_schema(config: ExecutiveConfig, p: Plan) -> Schema:
    """The bus schema carrying the plan (so every process reads it from the block)."""
    roles = ("clock", *(t.name for t in p.tasks))
    return Schema(field_list(config.fields), roles, {"plan": p.to_json()})
