"""Fault drills: rehearse at the desk what went wrong at sea (phoenix-facts secs. 4, 8).

Each drill runs a scenario with scheduled faults (:mod:`hil.faults`) and turns the run into
:class:`~hil.drills.core.Check` s - expectation, measured number, pass - one of which
always shows that the fault took effect (a fault with no effect fails its drill).
``phoenix-hil drills`` prints them; the tests assert them.

The registry is discovered: every module of this package with a module-level ``DRILLS``
dict (name -> :class:`~hil.drills.core.Drill`, or a plain ``(description, function)``
pair) contributes its drills, in the order of the modules' ``ORDER`` (default 50) then
name. Where the drills run (``mode`` in every result): ``lockstep`` / ``realtime`` - the
full stack (:mod:`hil.drills.stack`, :mod:`hil.drills.process` and the other modules);
``in-process (fallback)`` and ``device`` - :mod:`hil.drills.inprocess` (``mode="inprocess"``,
CLI ``--inprocess``; ``extra`` faults run there only).
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any

from .core import FALLBACK, Check, Drill, DrillResult
from .heading import HEADING_TURNS_DEG, heading_shortest_turn
from .inprocess import (
    _scenario,
    adv_garbage,
    check_inprocess,
    compass_stuck,
    dvl_dropout,
    failed_shaft,
    leak,
    simulate_faulted,
)

__all__ = ["BOTH", "DRILLS", "FALLBACK", "HEADING_TURNS_DEG", "INPROCESS_DRILLS", "MISSING",
           "STACK_DRILLS", "Check", "Drill", "DrillResult", "_scenario", "adv_garbage",
           "check_inprocess", "compass_stuck", "dvl_dropout", "failed_shaft",
           "heading_shortest_turn", "leak", "names", "run_drill", "simulate_faulted"]


def _discover() -> dict[str, Drill]:
    """name -> Drill from every module of this package that has a ``DRILLS`` dict; a name
    given twice is an error naming both modules."""
    mods = []
    for info in pkgutil.iter_modules(__path__):
        mod = importlib.import_module(f"{__name__}.{info.name}")
        if isinstance(getattr(mod, "DRILLS", None), dict):
            mods.append((getattr(mod, "ORDER", 50), info.name, mod))
    out: dict[str, Drill] = {}
    where: dict[str, str] = {}
    for _, name, mod in sorted(mods, key=lambda m: (m[0], m[1])):
        for drill, entry in mod.DRILLS.items():
            if drill in out:
                raise RuntimeError(f"drill {drill!r} defined in both hil.drills.{where[drill]} "
                                   f"and hil.drills.{name}")
            out[drill] = entry if isinstance(entry, Drill) else Drill(*entry)
            where[drill] = name
    return out


DRILLS: dict[str, Drill] = _discover()
"""name -> :class:`Drill` (description, run(seed=...) -> DrillResult, modes, extra)."""
STACK_DRILLS = tuple(n for n, d in DRILLS.items() if "lockstep" in d.modes)
"""Drills that run the full stack (they take ``mode``: lockstep or realtime)."""
BOTH = tuple(n for n in STACK_DRILLS if "inprocess" in DRILLS[n].modes)
"""Drills with a full-stack (default) and a fallback version (``mode="inprocess"``: the
in-process loop, or device level for adv-garbage and compass-stuck)."""
INPROCESS_DRILLS = tuple(n for n, d in DRILLS.items() if d.extra)
"""Drills that take ``extra`` faults."""
MISSING: dict[str, str] = {}
"""Drills of the issue not implemented, with the reason (printed by the CLI)."""


def names() -> list[str]:
    return list(DRILLS)


def run_drill(name: str, seed: int = 1, **kw: Any) -> DrillResult:
    """Run one drill by name; ValueError naming it if unknown. ``extra`` (in-process drills
    only): more ``--fault`` strings, added to the drill's run and to its reference runs."""
    if name not in DRILLS:
        raise ValueError(f"unknown drill {name!r}; known: {', '.join(DRILLS)}")
    return DRILLS[name].run(seed=seed, **kw)
