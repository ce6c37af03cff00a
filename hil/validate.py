"""``phoenix-hil validate``: every stated number of the dissertation, reproduced from the library.

A :class:`Row` is computed at call time by code in :mod:`hil.validation`; the table shows
the claim, the published (seed) value, the reproduced value, the acceptance band and
whether the reproduced value lies in it. Rows whose physics knowingly lands outside a
published band carry the analysis in ``note`` and are listed, by id, in
:mod:`hil.known_deviations` (a test runs the whole table against that list).

Every row has a stable ``id`` ``GROUP/NAME``: GROUP is its :mod:`hil.validation` module,
NAME the row's own ``id`` or, where it gives none, the slug of its claim
(:func:`slug`).
"""

from __future__ import annotations

import importlib
import pkgutil
import re
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, replace

import hil.validation


@dataclass(frozen=True)
class Row:
    """One reproduced claim.

    ``seed`` is the published value (or None when the text gives only a band),
    ``band`` the inclusive acceptance interval (lo, hi) for ``reproduced``; ``id`` a short
    stable name (lower case, ``-``), unique in its group (:func:`collect` qualifies it).
    """

    claim: str
    seed: float | None
    reproduced: float
    band: tuple[float, float]
    unit: str = ""
    source: str = ""
    note: str = ""
    id: str = ""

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


def slug(text: str) -> str:
    """``text`` lower-cased with every run of other characters than [a-z0-9] one ``-``."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def collect(only: Iterable[str] | None = None) -> list[Row]:
    """All rows (optionally of the named groups only), each ``id`` qualified as
    ``GROUP/NAME`` (module docstring)."""
    wanted = set(only) if only else None
    rows: list[Row] = []
    for name, fn in row_sources():
        if wanted is None or name in wanted:
            rows.extend(replace(r, id=f"{name}/{r.id or slug(r.claim)}") for r in fn())
    return rows
