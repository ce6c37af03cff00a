"""What every drill shares: checks and results, the drill registry entry, one full-stack run.

A drill is a function ``f(seed=1, mode=..., **kw) -> DrillResult``; its :class:`Check` s are
expectation / measured number / pass, one of which always shows that the fault took effect
(a fault with no effect fails its drill). :func:`hil_run` is one full-stack run
(:class:`hil.runner.HilRun` of station-keep) as a context manager: the run's folder (its
MCAP log, pids.json) lives until the ``with`` block ends, so the log can be read inside.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

FALLBACK = "in-process (fallback)"
STACK_MODES = ("lockstep", "realtime")
"""Modes of a full-stack drill; ``inprocess`` selects a drill's fallback where it has one."""


class Drill(NamedTuple):
    """A registry entry (a module's ``DRILLS`` values): what the drill rehearses, the function
    that runs it, the modes it accepts (the first is its default) and whether it takes
    ``extra`` faults (``--fault`` on the CLI; the in-process fallbacks only)."""

    description: str
    run: Callable[..., DrillResult]
    modes: tuple[str, ...] = STACK_MODES
    extra: bool = False


@dataclass(frozen=True)
class Check:
    """One expectation of a drill: text, measured value (unit), pass; ``detail``: what a
    failed check knows of why (a failed run's exit reason and its children's stderr)."""

    expectation: str
    measured: float
    passed: bool
    unit: str = ""
    detail: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {"expectation": self.expectation, "measured": self.measured,
                "passed": self.passed, "unit": self.unit, "detail": self.detail}


@dataclass
class DrillResult:
    """A drill's outcome: where it ran (``mode``), its checks, faults and safety events."""

    drill: str
    mode: str
    checks: list[Check]
    faults: list[dict[str, Any]] = field(default_factory=list)
    safety_events: list[dict[str, Any]] = field(default_factory=list)
    note: str = ""
    measured: dict[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return bool(self.checks) and all(c.passed for c in self.checks)

    def as_dict(self) -> dict[str, Any]:
        return {"drill": self.drill, "mode": self.mode, "passed": self.passed,
                "checks": [c.as_dict() for c in self.checks], "faults": self.faults,
                "safety_events": self.safety_events, "note": self.note,
                "measured": self.measured}


def lt(text: str, value: float, limit: float, unit: str = "") -> Check:
    """Check that ``value < limit`` (``text`` gets the limit and unit appended)."""
    return Check(f"{text} < {limit:g}{(' ' + unit) if unit else ''}", float(value),
                 bool(value < limit), unit)


def gt(text: str, value: float, limit: float, unit: str = "") -> Check:
    """Check that ``value > limit`` (``text`` gets the limit and unit appended)."""
    return Check(f"{text} > {limit:g}{(' ' + unit) if unit else ''}", float(value),
                 bool(value > limit), unit)


FAILED_SHAFT_AT_S = 50.0
"""s: when the failed-shaft drill stops the starboard shaft (both versions, validate)."""


# ---------------------------------------------------------------- full stack


@contextlib.contextmanager
def hil_run(seed: int, duration_s: float, at_tick: int | None = None,
            inject: Callable[[Any], None] | None = None, out_dir=None, mode: str = "lockstep",
            plant_faults: Sequence[str] = (), overrides: dict[str, Any] | None = None,
            settle_s: float = 2.0, faults: Sequence[str] = (),
            override_at_s: float | None = None, scenario: str = "station-keep"
            ) -> Iterator[tuple[dict[str, Any], Any, int]]:
    """One full-stack run (hil.runner) of ``scenario``, as a context manager yielding
    (summary, run, inject time ns); ``out_dir`` None: a temporary folder removed when the
    block ends (read the run's log inside it). ``inject(run)`` is called once, at tick
    ``at_tick``, from the runner's per-tick status hook. ``plant_faults``: ``--fault``
    strings for a plant process this function starts itself (the runner's external-plant
    mode, ``RunConfig.plant``). ``faults``: ``--fault`` strings the runner hands to the
    plant, the device bridge and the executive it starts (``RunConfig.faults``); not together
    with ``plant_faults``. ``override_at_s``: the operator's drive-home override
    (``RunConfig.override_at_s``)."""
    from firmware_sim import rt
    from hil.runner import HilRun, RunConfig

    stamp = {"ns": 0}

    def drill_run(cfg: RunConfig) -> HilRun:
        run = HilRun(cfg)

        def on_tick(k: int) -> None:
            if inject is not None and k == at_tick and not stamp["ns"]:
                stamp["ns"] = rt.now_ns()
                inject(run)

        run.loop.on_tick = on_tick
        return run

    ov = {"run.duration_s": duration_s, "run.settle_s": settle_s, "run.seed": seed,
          **(overrides or {})}
    if faults and plant_faults:
        raise ValueError("faults and plant_faults exclude each other (external plant)")
    with contextlib.ExitStack() as stack:
        if out_dir is None:
            out_dir = stack.enter_context(tempfile.TemporaryDirectory())
        cfg = RunConfig(scenario=scenario, overrides=ov, mode=mode, out_dir=out_dir, plot=False,
                        faults=tuple(faults), override_at_s=override_at_s)
        summary, run = _start_and_run(cfg, drill_run, plant_faults)
        yield summary, run, stamp["ns"]


def _start_and_run(cfg: Any, make_run: Callable[[Any], Any], plant_faults: Sequence[str]
                   ) -> tuple[dict[str, Any], Any]:
    """Run ``make_run(cfg)``; with ``plant_faults``, against a plant process started here
    (stopped by SIGINT afterwards, whatever happened)."""
    import signal

    from drivers.zenoh_config import loopback_endpoint
    from hil.children import Child, plant_argv
    from hil.runner import load_scenario

    plant = None
    try:
        if plant_faults:
            endpoint = loopback_endpoint()
            argv = plant_argv(cfg, load_scenario(cfg), endpoint,
                              Path(cfg.out_dir) / f".drill-plant-{os.getpid()}.json")
            for f in plant_faults:
                argv += ["--fault", f]
            plant = Child("plant", argv)
            plant.expect("phoenix-hil plant: ready", 60.0)
            cfg = replace(cfg, plant=endpoint)
        run = make_run(cfg)
        summary = run.run()
    finally:
        if plant is not None:
            plant.stop(signal.SIGINT, grace=10.0)
    return summary, run


@functools.lru_cache(maxsize=1)  # the run being read; a new one evicts it
def _log_ticks(path: str, mtime_ns: int, size: int) -> tuple[dict[str, Any], ...]:
    """The tick rows of the MCAP log at ``path`` (cached by path, mtime and size: a drill
    reading several fields parses the file once)."""
    from firmware_sim.logger import read_log

    return tuple(read_log(path).ticks)


def _ticks(run: Any) -> tuple[dict[str, Any], ...]:
    st = os.stat(run.stack.log_path)
    return _log_ticks(str(run.stack.log_path), st.st_mtime_ns, st.st_size)


def log_series(run: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(t s, values) of bus field ``name`` per tick from the run's MCAP log."""
    rows = [r for r in _ticks(run) if name in r]
    t = np.array([r[name]["stamp"] for r in rows], float)
    return t, np.array([r[name]["value"] for r in rows], float)


def log_seq(run: Any, name: str) -> tuple[np.ndarray, np.ndarray, list[Any]]:
    """(tick time s, bus write seq, values) of field ``name`` per tick from the run's log:
    a seq that moved from one tick to the next means a new sample reached the bus."""
    rows = [r[name] for r in _ticks(run) if name in r]
    return (np.array([r["time"] for r in rows], float), np.array([r["seq"] for r in rows]),
            [r["value"] for r in rows])


def new_samples(t: np.ndarray, seq: np.ndarray, t0: float, t1: float) -> int:
    """Ticks in [t0, t1) s at which a new sample of the field reached the bus."""
    m = (t[1:] >= t0) & (t[1:] < t1)
    return int(np.sum(np.diff(seq)[m] > 0))


def window_x(run: Any, t0: float, t1: float) -> np.ndarray:
    """True X (m) of the plant steps with t0 <= t < t1 (s)."""
    tx, x = truth_x(run)
    return x[(tx >= t0) & (tx < t1)]


def first_event(events: Sequence[dict[str, Any]], cause: str, action: str, t0: float
                ) -> dict[str, Any] | None:
    """The first safety event (summary dict) of ``cause`` with ``action`` at t >= ``t0`` s."""
    return next((e for e in events if e["cause"] == cause and e["action"] == action
                 and e["t"] >= t0), None)


def completed(summary: dict[str, Any], run_s: float | None) -> Check:
    """Check that the run ended cleanly (exit 0) after all ``run_s`` s of ticks (8 Hz;
    realtime: within 2 ticks - the wall clock decides where the last one falls; None: any
    number). A failed check carries the run's exit reason, its tick count and the last
    lines of its children's stderr, so an intermittent failure reads from the report."""
    want, got = int(round((run_s or 0.0) * 8)), int(summary.get("ticks") or 0)
    slack = 2 if summary.get("mode") == "realtime" else 0
    ok = summary.get("exit_code") == 0 and (run_s is None or abs(got - want) <= slack)
    detail = ""
    if not ok:
        tails = "".join(f"\n  {name} stderr:\n    " + "\n    ".join(lines)
                        for name, lines in (summary.get("stderr_tail") or {}).items() if lines)
        detail = (f"exit_reason: {summary.get('exit_reason')!r}; ticks {got}"
                  + (f" of {want}" if run_s is not None else "") + tails)
    return Check("run completed", float(summary.get("exit_code", 1)), ok, detail=detail)


def truth_x(run: Any) -> tuple[np.ndarray, np.ndarray]:
    """(t s, X m) of the plant's truth as the runner recorded it."""
    steps = sorted(run.series.truth)
    tr = np.array([run.series.truth[k][:2] for k in steps], float).reshape(-1, 2)
    return tr[:, 0], tr[:, 1]


def dn_std_series(t: np.ndarray, n: np.ndarray, settle_s: float) -> float:
    """std of the tick-to-tick change of ``n`` (rev/s) after ``settle_s`` s:
    propeller activity at the loop rate (what shears shaft pins)."""
    m = t >= settle_s
    return float(np.std(np.diff(n[m])))


def sim_value(summary: dict[str, Any], key: str) -> float:
    """A summary statistic as float (NaN when the run did not produce it)."""
    v = summary.get(key)
    return math.nan if v is None else float(v)


def stack_checks(summary: dict[str, Any], run: Any, t_inject_ns: int, what: str,
                  limit_s: float = 0.5) -> tuple[list[Check], dict[str, float]]:
    """Checks shared by the process drills: detected, motors to zero, clean non-zero exit,
    log intact, nothing left running."""
    import os

    from firmware_sim.logger import read_log

    exe = run.stack.exe_summary or {}
    stop_ns = exe.get("stop_ns") or 0
    react = (stop_ns - t_inject_ns) / 1e9 if stop_ns and t_inject_ns else math.nan
    safe = exe.get("safe_state", {}).get("prop_voltage", {})
    log_path = run.stack.log_path
    log = read_log(log_path) if log_path and os.path.exists(log_path) else None
    children = [c.get("exit") for c in exe.get("children", {}).values()]
    m = {"stop_after_s": react, "exit_code": float(summary.get("exit_code", 0)),
         "log_ticks": float(len(log.ticks)) if log else 0.0,
         "ticks_before": float(summary.get("ticks", 0))}
    checks = [
        lt(f"{what}: motors to 0 V within (s of the fault)", react, limit_s, "s"),
        Check("motor voltage commanded 0 V at shutdown", float(safe.get("value", math.nan)),
              safe.get("value") == 0.0),
        Check("clean non-zero exit naming the cause", m["exit_code"],
              summary.get("exit_code") == 1 and bool(summary.get("exit_reason"))),
        Check("log intact (MCAP complete, every tick until the fault)", m["log_ticks"],
              bool(log and log.complete and len(log.ticks) >= m["ticks_before"] - 1)),
        Check("every executive child reaped", float(sum(c is None for c in children)),
              bool(children) and all(c is not None for c in children)),
    ]
    return checks, m


def either(stack: Callable[..., DrillResult], inproc: Callable[..., DrillResult]
           ) -> Callable[..., DrillResult]:
    """A drill with both a full-stack and an in-process version: ``mode`` lockstep
    (default) / realtime run the stack, ``inprocess`` the fallback (``extra`` faults: the
    fallback only)."""

    def run(seed: int = 1, mode: str = "lockstep", **kw: Any) -> DrillResult:
        if mode == "inprocess" or kw.get("extra"):
            return inproc(seed=seed, **kw)
        return stack(seed=seed, mode=mode, **kw)

    run.__doc__ = stack.__doc__
    return run

