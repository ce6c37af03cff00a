"""``phoenix-hil validate``: print the reproduced-claims table, exit 1 if any row fails.

A row outside its band prints ``FAIL`` with its id, its analysis (note) and, when it is a
documented known deviation (:mod:`hil.known_deviations`), the listed reason; a miss that
is not on that list, or a listed row back in band, is called out after the table."""

from __future__ import annotations

import argparse

from hil.cli import UsageError, add_json_argument, write_json
from hil.known_deviations import KNOWN
from hil.validate import collect, row_sources


def _fmt(value: float | None) -> str:
    if value is None:
        return "-"
    return f"{value:.4g}"


def run(args: argparse.Namespace) -> int:
    groups = [name for name, _ in row_sources()]
    if args.only:
        unknown = sorted(set(args.only) - set(groups))
        if unknown:
            raise UsageError(
                f"--only: unknown group(s) {', '.join(unknown)}; known: {', '.join(groups)}"
            )
    rows = collect(args.only)
    header = f"{'claim':60s} {'seed':>10s} {'reproduced':>11s} {'band':>23s} {'ok':>4s}"
    print(header)
    print("-" * len(header))
    for r in rows:
        band = f"[{_fmt(r.band[0])}, {_fmt(r.band[1])}]"
        status = "ok" if r.ok else "FAIL"
        print(f"{r.claim[:60]:60s} {_fmt(r.seed):>10s} {_fmt(r.reproduced):>11s} {band:>23s} "
              f"{status:>4s}")
        if args.verbose or not r.ok:
            print(f"    id: {r.id}")
        if not r.ok and r.id in KNOWN:
            print(f"    known deviation: {KNOWN[r.id]}")
        if r.note and (args.verbose or not r.ok):
            print(f"    note: {r.note}")
    failed = [r for r in rows if not r.ok]
    print(f"\n{len(rows) - len(failed)} of {len(rows)} rows within band")
    ids = {r.id for r in rows}
    unexpected = sorted(r.id for r in failed if r.id not in KNOWN)
    back_in_band = sorted(i for i in KNOWN if i in ids and i not in {r.id for r in failed})
    if unexpected:
        print(f"misses NOT in the known-deviation list: {', '.join(unexpected)}")
    if back_in_band:
        print(f"known deviations now within band (update hil/known_deviations.py): "
              f"{', '.join(back_in_band)}")
    write_json({"rows": [r.as_dict() | {"known_deviation": KNOWN.get(r.id, "")} for r in rows],
                "failed": len(failed), "total": len(rows), "unexpected": unexpected,
                "known_back_in_band": back_in_band}, args.json)
    return 1 if failed else 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate",
        help="reproduce the dissertation's stated numbers and check them against their bands",
        description="Reproduce the dissertation's stated numbers from the library (not from "
        "constants) and print claim / seed value / reproduced / band / ok. "
        "Exit 1 if any row fails.",
    )
    p.add_argument("--only", nargs="+", metavar="GROUP", help="only these row groups (modules)")
    p.add_argument("-v", "--verbose", action="store_true", help="print every row's note")
    add_json_argument(p)
    p.set_defaults(handler=run)
