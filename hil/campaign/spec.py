"""A campaign spec (TOML) -> the list of runs it stands for, checked before anything starts.

Spec layout (every key optional unless said; times s of sim time)::

    [campaign]
    name = "matrix"
    scenarios = ["station-keep"]   # built-in names or TOML paths; one run set per scenario
    seeds = [1, 3]                 # run seeds: a list, or {first = 1, last = 3} (inclusive)
    onset_seed = 2026              # seeds the random onset draws (default 0)
    onset = {min_s = 20.0, max_s = 30.0}   # random fault onset window per run
    duration_s = 60.0              # vehicle time of every run (run.duration_s)
    settle_s = 5.0                 # statistics start (run.settle_s)
    mode = "lockstep"              # lockstep | realtime (the full stack; studies run
                                   # in process whatever the mode)
    timeout_s = 300.0              # wall s per run; a run over it is a failed row

    [grid]                         # scenario keys (--set) -> values: cartesian product
    "sea.hs_m" = [0.5, 1.0]

    [[cell]]                       # one fault kind on one target (hil/faults.py table)
    kind = "off"
    target = "dvl"
    rate = 0.01                    # fault parameters, fault duration_s, a fixed onset_s
    expect = {cause = "dvl", action = "degrade", within_s = 2.5}
    # or expect = {hold_m = 0.15}: station holds, sigma_x below the bound (m)
    # or expect = {abort = "leak", within_s = 1.25}: abort (cause, or "stop": the run
    #    stops itself) within the time, 0 V commanded from then on; with
    #    drive_within_s = S the 0 V is the plant's drives' (within S s of the abort)
    # or expect = {refused = true}: the run refuses the fault before starting (exit 2
    #    naming the target), e.g. a slowed serial sensor task in lockstep

    [[drill]]                      # a built-in drill (hil.drills), run per seed
    name = "dvl-dropout"

    [[study]]                      # an in-process study command, run per seed
    command = "sim"                # sim | sweep
    args = ["--controller", "smc"]

A cell without ``expect`` is a gap: it runs, its row says ``gap``. Every mistake is a
:class:`SpecError` naming the key (the CLI exits 2 with it) - raised by :func:`load`
before a single run starts. Onsets come from one generator per (onset_seed, cell, grid
point, seed), so the expansion - and with lockstep runs the whole table - does not depend
on the order or the number of workers.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil import faults as hil_faults

SPEC_DIR = Path(__file__).parent
"""Built-in campaign specs (``matrix``, ...), named without ``.toml`` on the CLI."""
MODES = ("lockstep", "realtime")
STUDIES = ("sim", "sweep")
CAMPAIGN_KEYS = ("name", "scenarios", "seeds", "onset_seed", "onset", "duration_s",
                 "settle_s", "mode", "timeout_s")
TOP_KEYS = ("campaign", "grid", "cell", "drill", "study")
CELL_KEYS = ("kind", "target", "duration_s", "onset_s", "expect", "timeout_s", "label")
EXPECT_KEYS = ("cause", "action", "within_s", "hold_m", "abort", "refused", "drive_within_s")
ONSET_TICK_S = 0.125
"""Onsets are rounded to the 8 Hz control period (s), so a fault starts on a tick."""


class SpecError(ValueError):
    """A bad campaign spec; the message names the key (CLI exit 2)."""


@dataclass(frozen=True)
class Run:
    """One run of a campaign. ``kind``: fault (a cell), drill or study; ``fault``: the
    fault table for hil.faults (with its ``start_s`` = onset) or None; ``grid``: scenario
    overrides of this grid point; ``expect``: the cell's expectation (None: a gap)."""

    index: int
    cell: str
    kind: str
    scenario: str
    seed: int
    mode: str
    duration_s: float
    settle_s: float
    timeout_s: float
    onset_s: float | None = None
    fault: dict[str, Any] | None = None
    grid: dict[str, Any] = field(default_factory=dict)
    expect: dict[str, Any] | None = None
    drill: str | None = None
    command: str | None = None
    args: tuple[str, ...] = ()

    @property
    def run_id(self) -> str:
        """Stable id of what the run does (not of its position): the resume key."""
        d = asdict(self)
        d.pop("index")
        return hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]

    def fault_arg(self) -> str | None:
        """The fault as a ``--fault KIND:key=value,...`` string (None without one)."""
        if self.fault is None:
            return None
        from hil.fault_routes import fault_arg

        return fault_arg(hil_faults.make(self.fault))


@dataclass(frozen=True)
class Spec:
    name: str
    runs: tuple[Run, ...]
    source: str


def _num(v: Any, where: str, positive: bool = True) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise SpecError(f"{where}: expected a finite number, got {v!r}")
    if positive and v <= 0:
        raise SpecError(f"{where}: must be > 0, got {v!r}")
    return float(v)


def _unknown(table: Mapping[str, Any], known: tuple[str, ...], where: str) -> None:
    bad = sorted(set(table) - set(known))
    if bad:
        raise SpecError(f"{where}: unknown key(s) {', '.join(bad)}; known: {', '.join(known)}")


def _seeds(v: Any) -> list[int]:
    where = "campaign.seeds"
    if isinstance(v, Mapping):
        _unknown(v, ("first", "last"), where)
        a, b = v.get("first"), v.get("last")
        if not (isinstance(a, int) and isinstance(b, int)) or b < a:
            raise SpecError(f"{where}: need integers first <= last, got {dict(v)!r}")
        return list(range(a, b + 1))
    if not isinstance(v, list) or not v or not all(isinstance(s, int) and not
                                                   isinstance(s, bool) for s in v):
        raise SpecError(f"{where}: expected a list of integers or {{first, last}}, got {v!r}")
    if len(set(v)) != len(v):
        raise SpecError(f"{where}: a seed is listed twice ({v!r})")
    return list(v)


def _expect(e: Any, where: str) -> dict[str, Any] | None:
    from firmware_sim.safety import ACTIONS, CAUSES

    if e is None:
        return None
    where = f"{where}.expect"
    if not isinstance(e, Mapping):
        raise SpecError(f"{where}: expected a table, got {e!r}")
    _unknown(e, tuple(EXPECT_KEYS), where)
    out = dict(e)
    for k in ("within_s", "hold_m", "drive_within_s"):
        if k in out:
            out[k] = _num(out[k], f"{where}.{k}")
    shapes = [k for k in ("cause", "hold_m", "abort", "refused") if k in out]
    if len(shapes) != 1:
        raise SpecError(f"{where}: give exactly one of cause (safety report), hold_m (station "
                        f"holds), abort (0 V) or refused, got {shapes or 'none'}")
    if "refused" in out and (out["refused"] is not True or len(out) > 1):
        raise SpecError(f"{where}.refused: only refused = true, alone")
    if "cause" in out:
        if out["cause"] not in CAUSES:
            raise SpecError(f"{where}.cause: unknown cause {out['cause']!r}; known: "
                            f"{', '.join(CAUSES)}")
        out.setdefault("action", "degrade")
        if out["action"] not in ACTIONS:
            raise SpecError(f"{where}.action: unknown action {out['action']!r}; known: "
                            f"{', '.join(ACTIONS)}")
        if "within_s" not in out:
            raise SpecError(f"{where}: cause needs within_s (how fast the monitor reports)")
    elif "action" in out:
        raise SpecError(f"{where}.action: only with cause")
    if "abort" in out:
        if out["abort"] not in (*CAUSES, "stop"):
            raise SpecError(f"{where}.abort: unknown cause {out['abort']!r}; known: stop, "
                            f"{', '.join(CAUSES)}")
        if "within_s" not in out:
            raise SpecError(f"{where}: abort needs within_s")
    if "hold_m" in out and "within_s" in out:
        raise SpecError(f"{where}.within_s: not with hold_m")
    if "drive_within_s" in out and out.get("abort") in (None, "stop"):
        raise SpecError(f"{where}.drive_within_s: only with abort = CAUSE")
    return out


def _grid(g: Any, scenarios: list[str]) -> list[dict[str, Any]]:
    """The grid points (cartesian product, keys sorted); each key checked on every
    scenario with its first value."""
    if not isinstance(g, Mapping):
        raise SpecError(f"grid: expected a table of key = [values], got {g!r}")
    keys = sorted(g)
    values = []
    for k in keys:
        v = g[k]
        if not isinstance(v, list) or not v:
            raise SpecError(f"grid.{k}: expected a non-empty list of values, got {v!r}")
        values.append(v)
        for name in scenarios:
            for x in v:
                try:
                    hil_faults.load_scenario(name, {k: x})
                except (ValueError, KeyError, TypeError) as exc:
                    raise SpecError(f"grid.{k}: {exc}") from None
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*values)]


def _onset(seed0: int, label: str, grid_i: int, seed: int, lo: float, hi: float) -> float:
    """A uniform onset in [lo, hi] s on the control tick, from a generator keyed by the
    campaign's onset_seed, the cell label, the grid point and the run seed."""
    key = int.from_bytes(hashlib.sha1(label.encode()).digest()[:4], "little")
    rng = np.random.default_rng([int(seed0), key, int(grid_i), int(seed)])
    return round(float(rng.uniform(lo, hi)) / ONSET_TICK_S) * ONSET_TICK_S


def resolve(name_or_path: str) -> Path:
    """A built-in spec name (``matrix``) or a TOML path; SpecError if neither exists."""
    p = SPEC_DIR / f"{name_or_path}.toml"
    if "/" not in name_or_path and p.is_file():
        return p
    q = Path(name_or_path)
    if q.is_file():
        return q
    builtin = sorted(f.stem for f in SPEC_DIR.glob("*.toml"))
    raise SpecError(f"SPEC: no file {name_or_path!r} (built-in: {', '.join(builtin)})")


def load(name_or_path: str, seeds: list[int] | None = None) -> Spec:
    """Parse, check and expand a spec file (``seeds``: instead of campaign.seeds);
    SpecError naming the culprit."""
    path = resolve(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: {exc}") from None
    if seeds is not None:
        data = {**data, "campaign": {**data.get("campaign", {}), "seeds": list(seeds)}}
    return expand(data, str(path))


def expand(data: Mapping[str, Any], source: str = "spec") -> Spec:
    """The runs of a parsed spec, in order: scenario, grid point, cell / drill / study,
    seed."""
    from hil import drills

    _unknown(data, TOP_KEYS, source)
    c = data.get("campaign", {})
    if not isinstance(c, Mapping):
        raise SpecError("campaign: expected a table")
    _unknown(c, CAMPAIGN_KEYS, "campaign")
    name = str(c.get("name", Path(source).stem))
    scenarios = c.get("scenarios", ["station-keep"])
    if not isinstance(scenarios, list) or not scenarios:
        raise SpecError(f"campaign.scenarios: expected a non-empty list, got {scenarios!r}")
    for s in scenarios:
        try:
            hil_faults.load_scenario(s)
        except ValueError as exc:
            raise SpecError(f"campaign.scenarios: {exc}") from None
    seeds = _seeds(c.get("seeds", [1]))
    seed0 = c.get("onset_seed", 0)
    if not isinstance(seed0, int) or isinstance(seed0, bool):
        raise SpecError(f"campaign.onset_seed: expected an integer, got {seed0!r}")
    onset = c.get("onset", {"min_s": 20.0, "max_s": 30.0})
    if not isinstance(onset, Mapping):
        raise SpecError("campaign.onset: expected a table {min_s, max_s}")
    _unknown(onset, ("min_s", "max_s"), "campaign.onset")
    lo = _num(onset.get("min_s", 20.0), "campaign.onset.min_s", positive=False)
    hi = _num(onset.get("max_s", lo), "campaign.onset.max_s", positive=False)
    if not 0 <= lo <= hi:
        raise SpecError(f"campaign.onset: need 0 <= min_s <= max_s, got {lo}, {hi}")
    duration = _num(c.get("duration_s", 60.0), "campaign.duration_s")
    settle = _num(c.get("settle_s", 5.0), "campaign.settle_s", positive=False)
    if hi >= duration and data.get("cell"):
        raise SpecError(f"campaign.onset.max_s: {hi} s is not before the end of the run "
                        f"(duration_s {duration})")
    mode = c.get("mode", "lockstep")
    if mode not in MODES:
        raise SpecError(f"campaign.mode: {mode!r} is not one of {', '.join(MODES)}")
    timeout = _num(c.get("timeout_s", 300.0), "campaign.timeout_s")
    points = _grid(data.get("grid", {}), scenarios)

    entries: list[tuple[str, dict[str, Any]]] = []
    for kind in ("cell", "drill", "study"):
        tables = data.get(kind, [])
        if not isinstance(tables, list):
            raise SpecError(f"{kind}: expected an array of tables ([[{kind}]])")
        entries += [(kind, dict(t) | {"_where": f"{kind}[{i}]"}) for i, t in enumerate(tables)]
    if not entries:
        raise SpecError(f"{source}: no [[cell]], [[drill]] or [[study]]: nothing to run")

    runs: list[Run] = []
    labels: set[str] = set()
    for kind, t in entries:
        where = t.pop("_where")
        base = dict(seed=0, mode=mode, duration_s=duration, settle_s=settle, timeout_s=timeout)
        if kind == "cell":
            params = {k: v for k, v in t.items() if k not in CELL_KEYS}
            where = f"{where} ({t.get('kind')}:{t.get('target', '')})"
            try:
                spec = hil_faults.make({"kind": t.get("kind"), "target": t.get("target"),
                                        "start_s": 0.0, **({"duration_s": t["duration_s"]}
                                                           if "duration_s" in t else {}),
                                        **params}, where=where)
            except ValueError as exc:
                raise SpecError(str(exc)) from None
            expect = _expect(t.get("expect"), where)
            label = str(t.get("label", f"{spec.kind}:{spec.target}"))
            if "timeout_s" in t:
                base["timeout_s"] = _num(t["timeout_s"], f"{where}.timeout_s")
            fixed = t.get("onset_s")
            if fixed is not None:
                fixed = _num(fixed, f"{where}.onset_s", positive=False)
                if fixed >= duration:
                    raise SpecError(f"{where}.onset_s: {fixed} s is not before the end")
            fault = {"kind": spec.kind, "target": spec.target, **spec.params,
                     **({"duration_s": spec.duration_s} if spec.duration_s else {})}
            extra = dict(fault=fault, expect=expect)
        elif kind == "drill":
            _unknown(t, ("name", "timeout_s"), where)
            if t.get("name") not in drills.names():
                raise SpecError(f"{where}.name: unknown drill {t.get('name')!r}; known: "
                                f"{', '.join(drills.names())}")
            label = f"drill:{t['name']}"
            if "timeout_s" in t:
                base["timeout_s"] = _num(t["timeout_s"], f"{where}.timeout_s")
            extra, fixed = dict(drill=t["name"]), None
        else:
            _unknown(t, ("command", "args", "label", "timeout_s"), where)
            if t.get("command") not in STUDIES:
                raise SpecError(f"{where}.command: {t.get('command')!r} is not one of "
                                f"{', '.join(STUDIES)}")
            args = t.get("args", [])
            if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
                raise SpecError(f"{where}.args: expected a list of strings")
            label = str(t.get("label", f"{t['command']}:{' '.join(args)}".rstrip(":")))
            if "timeout_s" in t:
                base["timeout_s"] = _num(t["timeout_s"], f"{where}.timeout_s")
            extra, fixed = dict(command=t["command"], args=tuple(args)), None
            base["mode"] = "inprocess"
        if label in labels:
            raise SpecError(f"{where}: label {label!r} given twice (add label = \"...\")")
        labels.add(label)
        for scen in scenarios:
            for gi, point in enumerate(points):
                for seed in seeds:
                    onset = None
                    if kind == "cell":
                        onset = fixed if fixed is not None else _onset(seed0, label, gi,
                                                                       seed, lo, hi)
                        extra["fault"] = {**extra["fault"], "start_s": onset}
                    runs.append(Run(index=len(runs), cell=label, kind=kind, scenario=scen,
                                    **{**base, "seed": seed}, onset_s=onset, grid=point,
                                    **extra))
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):
        raise SpecError(f"{source}: two runs are identical (a cell or seed listed twice)")
    return Spec(name, tuple(runs), source)
