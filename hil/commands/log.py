"""``phoenix-hil log``: executive logs (MCAP written by the logger task).

* ``log export LOG --csv FILE``  one CSV row per complete tick (``-`` = stdout);
* ``log info LOG``               fields with units and writers, tick count, whether the
  file ended cleanly or was cut short (a killed logger).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli import UsageError

if TYPE_CHECKING:
    from firmware_sim.logger import LogContents


def _existing(path: Path) -> Path:
    if not path.is_file():
        raise UsageError(f"LOG: no such file {str(path)!r}")
    return path


def _read(path: Path, read: Callable[[Path], LogContents]) -> LogContents:
    """``read(path)``; a missing file or a log of another format (ValueError) is a usage
    error naming LOG."""
    try:
        return read(_existing(path))
    except ValueError as exc:
        raise UsageError(f"LOG: {exc}") from None


def run_export(args: argparse.Namespace) -> int:
    from firmware_sim.logger import export_csv, read_log

    log = _read(args.log, read_log)
    if str(args.csv) == "-":  # a reader that leaves (`| head`): hil.cli.main, exit 141
        export_csv(log, sys.stdout, meta=args.meta, units=args.units)
    else:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        with open(args.csv, "w", newline="") as out:
            n = export_csv(log, out, meta=args.meta, units=args.units)
        print(f"{n} ticks -> {args.csv}", file=sys.stderr)
    return 0


def run_info(args: argparse.Namespace) -> int:
    from firmware_sim.logger import read_log

    c = _read(args.log, read_log)
    print(f"{args.log}: {len(c.ticks)} complete ticks, "
          f"{'closed cleanly' if c.complete else 'cut short (' + str(c.error) + ')'}")
    print(f"{'field':16s} {'dtype':6s} {'shape':8s} {'unit':8s} writer")
    for f in c.fields:
        print(f"{f.name:16s} {f.dtype:6s} {str(list(f.shape)):8s} {f.unit:8s} {f.writer}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("log", help="executive MCAP logs: export to CSV, info",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    lsub = p.add_subparsers(dest="log_command", metavar="ACTION")
    lsub.required = True
    e = lsub.add_parser("export", help="MCAP log -> CSV")
    e.add_argument("log", type=Path, metavar="LOG")
    e.add_argument("--csv", type=Path, required=True, metavar="FILE", help="output ('-': stdout)")
    e.add_argument("--meta", action="store_true", help="add <field>.seq and <field>.stamp")
    e.add_argument("--units", action="store_true", help="second header row with units")
    e.set_defaults(handler=run_export)
    i = lsub.add_parser("info", help="fields, units, writers, completeness")
    i.add_argument("log", type=Path, metavar="LOG")
    i.set_defaults(handler=run_info)
