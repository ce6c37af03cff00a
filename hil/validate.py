"""``phoenix-hil validate``: every stated number of the dissertation, reproduced from the library.

A :class:`Row` is computed at call time by code in :mod:`hil.validation`; the table shows
the claim, the published (seed) value, the reproduced value, the acceptance band and
whether the reproduced value lies in it. Rows whose physics knowingly lands outside a
published band carry the analysis in ``note``.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass

import hil.validation


@dataclass(frozen=True)
class Row:
    """One reproduced claim.

    ``seed`` is the published value (or None when the text gives only a band),
    ``band`` the inclusive acceptance interval (lo, hi) for ``reproduced``.
    """

    claim: str
    seed: float | None
    reproduced: float
    band: tuple[float, float]
    unit: str = ""
    source: str = ""
    note: str = ""

    @property
    def ok(self) -> bool:
        lo, hi = self.band
        return bool(lo <= self.reproduced <= hi)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["ok"] = self.ok
        return d


def row_within(claim: str, seed: float, reproduced: float, rel: float, **kw) -> Row:
    """A row whose band is ``seed`` +/- ``rel`` (relative)."""
    half = abs(seed) * rel
    return Row(claim, seed, float(reproduced), (seed - half, seed + half), **kw)


def row_near(claim: str, seed: float, reproduced: float, tol: float, **kw) -> Row:
    """A row whose band is ``seed`` +/- ``tol`` (absolute)."""
    return Row(claim, seed, float(reproduced), (seed - tol, seed + tol), **kw)


def row_sources(quick: bool = False) -> list[tuple[str, Callable[..., Iterable[Row]]]]:
    """(module name, rows function) for every module of :mod:`hil.validation`."""
    out = []
    for info in sorted(pkgutil.iter_modules(hil.validation.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"hil.validation.{info.name}")
        out.append((info.name, module.rows))
    return out


def collect(only: Iterable[str] | None = None) -> list[Row]:
    """All rows (optionally of the named groups only)."""
    wanted = set(only) if only else None
    rows: list[Row] = []
    for name, fn in row_sources():
        if wanted is None or name in wanted:
            rows.extend(fn())
    return rows
