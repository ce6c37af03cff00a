"""The fault model: what goes wrong, where, when - one schema for scenarios and the CLI.

A :class:`FaultSpec` is one scheduled fault: ``kind`` (what), ``target`` (where),
``start_s`` (sim time, s since the run start), ``duration_s`` (s; ``None`` = permanent)
and kind-specific ``params``. Faults come from a scenario TOML's ``[[faults]]`` list::

    [[faults]]
    kind = "shaft_stopped"
    target = "shaft_stbd"
    start_s = 50.0            # duration_s omitted: permanent

    [[faults]]
    kind = "garbage"
    target = "adv"
    start_s = 100.0
    duration_s = 60.0
    rate = 0.01               # a kind parameter

or from ``--fault KIND:key=value,...`` on the command line (values are TOML literals,
bare words strings), e.g. ``--fault shaft_stopped:target=shaft_stbd,start_s=50`` or
``--fault intermittent:target=dvl,start_s=60,duration_s=30,p=0.5``. Every mistake is a
ValueError naming the culprit (the fault's position and source, and the kind, target or
key at fault); the CLI turns it into exit code 2.

Kinds x targets (parameters with their defaults):

====================  ==========================================  ==================================
kind                  targets                                     params
====================  ==========================================  ==================================
off                   dvl adv compass depth can plant_link,       -  (silent: no bytes / frames;
                      task.<name>                                 a task writes no outputs)
stuck                 dvl adv compass depth, task.<name>          -  (frozen at the value at start)
garbage               dvl adv compass depth can                   rate=0.01 (fraction of bytes
                                                                  with a bit flipped; of frames
                                                                  for can)
wrong                 dvl adv compass depth                       bias=0, scale=1, sign=false
                                                                  (value -> sign*scale*v + bias;
                                                                  one must differ)
slow                  dvl adv compass depth can plant_link,       factor=2 (devices/links: keep 1
                      task.<name>                                 frame in factor); tasks:
                                                                  delay_s=0.2 added per run
delayed               dvl adv compass depth can plant_link,       latency_s=0.5
                      task.<name>
intermittent          dvl adv compass depth can plant_link        p=0.5 (dropout probability per
                                                                  frame)
shaft_stopped         shaft_port shaft_stbd                       -  (does not turn, no thrust)
shaft_freewheel       shaft_port shaft_stbd                       -  (spins unloaded, no thrust)
thrust_loss           shaft_port shaft_stbd                       fraction=0.5 (in (0, 1])
adv_noise             adv                                         factor=10 (x the vendor noise)
dvl_bottom_lock_lost  dvl                                         -  (bottom-track invalid)
current_step          sea                                         delta_mps=0.1 (along the hull,
                                                                  positive ahead)
buoyancy_change       hull                                        delta_n=-8.9 (N, + = buoyant)
leak                  hull                                        -  (leak detector wet)
low_battery           battery                                     voltage_v=20.0 (V, in (0, 24])
lost_comms            comms                                       -  (operator radio link down: the
                                                                  drive-home override waits)
task_hang             task.<name>                                 -  (stops answering the clock)
task_crash            task.<name>                                 -  (raises, process exits 1)
====================  ==========================================  ==================================

``wrong`` acts on the target's primary value in its own unit: dvl ground velocity and adv
water velocity (m/s, every body component), compass heading (deg; result wrapped to
[0, 360)), depth (m). Executive tasks are named ``task.<name>`` (``task.dcc``; the sensor
tasks share their instruments' names), names from :data:`DEFAULT_TASKS` unless the caller
passes the plan's own (``tasks=``). The physical kinds have one natural target each; it
may be omitted (``current_step`` -> ``sea`` etc.). Randomness of a fault (which bytes,
which dropouts) comes from :meth:`FaultSpec.rng` / :meth:`FaultPlan.rng_for`, generators
derived from the run seed and the fault's position or target only: faults are
deterministic per seed.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drivers.fault_injection import FaultSpec, target_rng

DEVICES = ("dvl", "adv", "compass", "depth")
"""Serial instruments (the depth cell rides on the aux board)."""
SHAFTS = ("shaft_port", "shaft_stbd")
LINKS = ("can", "plant_link")
WORLD = ("sea", "hull", "battery", "comms")
"""Targets of the vehicle-wide physical faults."""

DEFAULT_TASKS = ("dvl", "adv", "compass", "aux", "navigation", "dcc", "motor", "logger",
                 "safety")
"""Executive task names (firmware_sim.phoenix + the safety task) accepted as targets
``task.<name>`` unless the plan's own names are given."""
TASK_PREFIX = "task."

TASKS = "<task>"  # placeholder in the table: any executive task name

#: kind -> (targets, {param: default}); TASKS stands for every task name
KINDS: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "off": (DEVICES + LINKS + (TASKS,), {}),
    "stuck": (DEVICES + (TASKS,), {}),
    "garbage": (DEVICES + ("can",), {"rate": 0.01}),
    "wrong": (DEVICES, {"bias": 0.0, "scale": 1.0, "sign": False}),
    "slow": (DEVICES + LINKS + (TASKS,), {"factor": 2, "delay_s": 0.2}),
    "delayed": (DEVICES + LINKS + (TASKS,), {"latency_s": 0.5}),
    "intermittent": (DEVICES + LINKS, {"p": 0.5}),
    "shaft_stopped": (SHAFTS, {}),
    "shaft_freewheel": (SHAFTS, {}),
    "thrust_loss": (SHAFTS, {"fraction": 0.5}),
    "adv_noise": (("adv",), {"factor": 10.0}),
    "dvl_bottom_lock_lost": (("dvl",), {}),
    "current_step": (("sea",), {"delta_mps": 0.1}),
    "buoyancy_change": (("hull",), {"delta_n": -8.9}),
    "leak": (("hull",), {}),
    "low_battery": (("battery",), {"voltage_v": 20.0}),
    "lost_comms": (("comms",), {}),
    "task_hang": ((TASKS,), {}),
    "task_crash": ((TASKS,), {}),
}

DEVICE_KINDS = ("off", "stuck", "garbage", "wrong", "slow", "delayed", "intermittent")
"""Kinds applied to a byte stream / frame stream (drivers.fault_injection)."""
PLANT_KINDS = ("shaft_stopped", "shaft_freewheel", "thrust_loss", "current_step",
               "buoyancy_change", "leak", "low_battery")
"""Kinds the plant applies (plant.faults)."""
SENSOR_PHYSICS_KINDS = ("adv_noise", "dvl_bottom_lock_lost")
"""Physical kinds the instrument emulators apply (the world seen by the sensor)."""
TASK_KINDS = ("task_hang", "task_crash", "slow", "off", "stuck", "delayed")

COMMON_KEYS = ("kind", "target", "start_s", "duration_s")


def _check_param(kind: str, key: str, value: Any, where: str) -> Any:
    """Type and range of one kind parameter; ValueError naming ``where``.``key``."""
    default = KINDS[kind][1][key]
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{where}: {key} must be true/false, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: {key} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{where}: {key} must be finite, got {value!r}")
    ranges = {"rate": (0.0, 1.0), "p": (0.0, 1.0), "fraction": (0.0, 1.0),
              "latency_s": (0.0, math.inf), "delay_s": (0.0, math.inf),
              "voltage_v": (0.0, 24.0), "factor": (0.0, math.inf)}
    if key in ranges:
        lo, hi = ranges[key]
        if not lo < v <= hi:
            raise ValueError(f"{where}: {key} must lie in ({lo:g}, {hi:g}], got {value!r}")
    if kind == "slow" and key == "factor":
        if v < 2 or v != int(v):
            raise ValueError(f"{where}: factor must be an integer >= 2 (keep 1 frame in "
                             f"factor), got {value!r}")
        return int(v)
    if kind == "adv_noise" and key == "factor" and v <= 1.0:
        raise ValueError(f"{where}: factor must be > 1 (excess noise), got {value!r}")
    return v


def _targets_of(kind: str, tasks: Sequence[str]) -> tuple[str, ...]:
    out: list[str] = []
    for t in KINDS[kind][0]:
        out.extend([TASK_PREFIX + n for n in tasks] if t == TASKS else [t])
    return tuple(out)


def make(data: Mapping[str, Any], index: int = 0, where: str = "",
         tasks: Sequence[str] = DEFAULT_TASKS) -> FaultSpec:
    """A validated :class:`FaultSpec` from a table {kind, target, start_s, duration_s,
    param...}. ``where`` names the source in error messages (default ``fault[index]``)."""
    where = where or f"fault[{index}]"
    if not isinstance(data, Mapping):
        raise ValueError(f"{where}: expected a table, got {data!r}")
    kind = data.get("kind")
    if kind is None:
        raise ValueError(f"{where}: no kind given; known kinds: {', '.join(KINDS)}")
    if kind not in KINDS:
        raise ValueError(f"{where}: unknown fault kind {kind!r}; known: {', '.join(KINDS)}")
    where = f"{where} ({kind})"
    targets = _targets_of(kind, tasks)
    target = data.get("target")
    if target is None:
        if len(targets) != 1:
            raise ValueError(f"{where}: no target given; {kind} acts on one of "
                             f"{', '.join(targets)}")
        target = targets[0]
    if target not in targets:
        raise ValueError(f"{where}: unknown target {target!r} for {kind}; known: "
                         f"{', '.join(targets)}")
    defaults = KINDS[kind][1]
    if kind == "slow":  # one parameter per target family
        defaults = {"delay_s": defaults["delay_s"]} if target.startswith(TASK_PREFIX) else \
            {"factor": defaults["factor"]}
    unknown = sorted(set(data) - set(COMMON_KEYS) - set(defaults))
    if unknown:
        known = ", ".join(COMMON_KEYS + tuple(defaults))
        raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)}; known: {known}")
    start = data.get("start_s", 0.0)
    if isinstance(start, bool) or not isinstance(start, int | float) \
            or not math.isfinite(start):
        raise ValueError(f"{where}: start_s must be a finite number, got {start!r}")
    if start < 0:
        raise ValueError(f"{where}: start_s must be >= 0 (s since the run start), got {start!r}")
    duration = data.get("duration_s")
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, int | float) \
                or not math.isfinite(duration):
            raise ValueError(f"{where}: duration_s must be a finite number (omit it for a "
                             f"permanent fault), got {duration!r}")
        if duration <= 0:
            raise ValueError(f"{where}: duration_s must be > 0, got {duration!r}")
        duration = float(duration)
    params = {k: _check_param(kind, k, data.get(k, d), where) for k, d in defaults.items()}
    if kind == "wrong" and params["bias"] == 0 and params["scale"] == 1 and not params["sign"]:
        raise ValueError(f"{where}: a wrong fault needs bias != 0, scale != 1 or sign = true "
                         f"(as given it changes nothing)")
    return FaultSpec(kind, str(target), float(start), duration, params, index)


def parse_cli(text: str, index: int = 0, tasks: Sequence[str] = DEFAULT_TASKS) -> FaultSpec:
    """One ``--fault KIND:key=value,...`` string (``KIND`` alone for the defaults)."""
    where = f"--fault {text!r}"
    kind, _, rest = text.partition(":")
    data: dict[str, Any] = {"kind": kind.strip()}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        if "=" not in item:
            raise ValueError(f"{where}: expected key=value, got {item!r}")
        key, value = (x.strip() for x in item.split("=", 1))
        if key in data:
            raise ValueError(f"{where}: key {key!r} given twice")
        try:
            data[key] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            data[key] = value
    return make(data, index, where, tasks)


@dataclass(frozen=True)
class FaultPlan:
    """The faults of one run (ordered; index = position) and queries by time and target."""

    faults: tuple[FaultSpec, ...] = ()

    def __iter__(self):
        return iter(self.faults)

    def __len__(self) -> int:
        return len(self.faults)

    def __bool__(self) -> bool:
        return bool(self.faults)

    def for_target(self, target: str, kinds: Iterable[str] | None = None) -> tuple[FaultSpec, ...]:
        """The faults on ``target`` (optionally only of ``kinds``)."""
        ks = None if kinds is None else set(kinds)
        return tuple(f for f in self.faults if f.target == target
                     and (ks is None or f.kind in ks))

    def of_kinds(self, kinds: Iterable[str]) -> tuple[FaultSpec, ...]:
        ks = set(kinds)
        return tuple(f for f in self.faults if f.kind in ks)

    def active(self, t: float, target: str | None = None,
               kinds: Iterable[str] | None = None) -> tuple[FaultSpec, ...]:
        """Faults acting at ``t`` (s), optionally on ``target`` / of ``kinds``."""
        ks = None if kinds is None else set(kinds)
        return tuple(f for f in self.faults if f.active(t)
                     and (target is None or f.target == target)
                     and (ks is None or f.kind in ks))

    def rng_for(self, target: str, seed: int) -> np.random.Generator:
        """The generator of ``target``'s fault wrapper in run ``seed`` (FaultyDevice,
        FaultyBus): independent of the sea and sensor-noise streams and of other targets."""
        return target_rng(target, seed)

    def as_list(self) -> list[dict[str, Any]]:
        """JSON-ready list (the run summary's ``faults``)."""
        return [f.as_dict() for f in self.faults]


def plan(tables: Sequence[Mapping[str, Any]] = (), cli: Sequence[str] = (),
         tasks: Sequence[str] = DEFAULT_TASKS, source: str = "faults") -> FaultPlan:
    """The run's faults: the scenario's ``[[faults]]`` tables first, then the ``--fault``
    strings (numbered on in that order)."""
    if not isinstance(tables, list | tuple):
        raise ValueError(f"{source}: expected a list of tables ([[faults]]), got {tables!r}")
    out = [make(d, i, f"{source}[{i}]", tasks) for i, d in enumerate(tables)]
    out += [parse_cli(c, len(out) + j, tasks) for j, c in enumerate(cli)]
    return FaultPlan(tuple(out))


def split_scenario_data(data: Mapping[str, Any]) -> tuple[dict[str, Any], list[Any]]:
    """(scenario table without ``faults``, the ``faults`` list) of a parsed scenario TOML.
    :func:`hil.scenario.from_dict` refuses unknown top-level keys, so the faults are taken
    out before it sees the table."""
    d = dict(data)
    faults = d.pop("faults", [])
    return d, faults


def load_scenario(name_or_path: str | None, overrides: Mapping[str, Any] | None = None,
                  cli: Sequence[str] = (), tasks: Sequence[str] = DEFAULT_TASKS):
    """(Scenario, FaultPlan) of a built-in scenario or TOML file that may carry
    ``[[faults]]``, plus ``--fault`` strings. ValueError naming any culprit."""
    from hil import scenario as sc

    path = sc.resolve(name_or_path)
    try:
        data = tomllib.loads(Path(path).read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"scenario file {path}: {exc}") from None
    body, tables = split_scenario_data(data)
    s = sc.from_dict(body, source=str(path))
    if overrides:
        s = s.with_overrides(dict(overrides))
    return s, plan(tables, cli, tasks, source=f"{Path(path).name}: faults")


def add_fault_argument(parser) -> None:
    """Add the repeatable ``--fault KIND:key=value,...`` option to an argparse parser."""
    parser.add_argument(
        "--fault", action="append", default=[], metavar="KIND:key=value,...",
        help="schedule a fault (repeatable), e.g. shaft_stopped:target=shaft_stbd,start_s=50;"
        " kinds and targets: hil/faults.py")


def plan_from_args(args, tables: Sequence[Mapping[str, Any]] = (),
                   tasks: Sequence[str] = DEFAULT_TASKS) -> FaultPlan:
    """The FaultPlan of a scenario's tables plus ``args.fault``; a bad specification is a
    :class:`hil.cli.UsageError` (exit 2) naming it."""
    from hil.cli import UsageError

    try:
        return plan(tables, getattr(args, "fault", []) or [], tasks)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
