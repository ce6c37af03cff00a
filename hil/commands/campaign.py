"""``phoenix-hil campaign SPEC.toml``: many drills, faults and seeds at once, on this
machine or a Dask cluster (hil.campaign); a table per campaign, its aggregate and plots.
Exit 0 when every judged run passed, 1 otherwise, 2 for a bad spec or option (before any
run starts), 130 on Ctrl-C (nothing left running)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hil.cli import UsageError, positive_int


def run(args: argparse.Namespace) -> int:
    from hil.campaign import execute, spec, table

    seeds = None
    if args.seeds is not None:
        try:
            seeds = [int(x) for x in args.seeds.split(",")]
        except ValueError:
            raise UsageError(f"--seeds: expected integers like 1,2,3, got {args.seeds!r}"
                             ) from None
    try:
        sp = spec.load(args.spec, seeds)
    except spec.SpecError as exc:
        raise UsageError(str(exc)) from None
    if args.workers and args.scheduler:
        raise UsageError("--workers and --scheduler exclude each other (the cluster at "
                         "--scheduler has its own workers)")
    if args.scheduler and not args.scheduler.startswith(("tcp://", "tls://", "inproc://")):
        raise UsageError(f"--scheduler: expected tcp://HOST:PORT, got {args.scheduler!r}")
    out = args.out or Path("out") / f"campaign-{sp.name}"
    if args.list:
        for r in sp.runs:
            onset = f" onset {r.onset_s:g} s" if r.onset_s is not None else ""
            print(f"{r.index:4d} {r.run_id} {r.cell} seed {r.seed}{onset} {r.grid or ''}")
        print(f"{len(sp.runs)} runs")
        return 0
    try:
        rows, info = execute.run(sp, out, args.workers, args.scheduler)
    except KeyboardInterrupt:
        print("campaign: interrupted; finished runs are recorded, a rerun resumes",
              file=sys.stderr)
        return 130
    pq_path, csv_path = table.write(rows, out, sp.name)
    plots = table.plot(rows, out, sp.name)
    (out / f"{sp.name}-pass.md").write_text(table.markdown(rows))
    print(table.aggregate(rows))
    print(f"\ntable: {pq_path} and {csv_path}; pass table {out / f'{sp.name}-pass.md'}; "
          f"plots: {', '.join(map(str, plots))}")
    print(f"{info['ran']} run(s) now, {info['skipped']} recorded before; "
          f"{info['wall_s']:.0f} s on {info['workers']} worker(s); processes left behind: "
          f"{len(info['left_behind'])}")
    return 0 if all(r["passed"] is not False for r in rows) else 1


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "campaign", help="fault campaigns: every fault x device x seed, on Dask",
        description="Expand a campaign spec (TOML: scenarios, [[cell]] faults with their "
        "expectations, [[drill]]s, [[study]]s, a [grid] of scenario keys, seeds, a random "
        "onset window) into runs, execute them on a local Dask cluster (one worker process "
        "per core) or an existing one, and write one table (Parquet + CSV, a row per run), "
        "the pass table per fault and device, the distributions of sigma_x, DRR and "
        "detection latency, and two plots. The --out folder records finished runs: a "
        "rerun skips them. Built-in specs: matrix (every kind x target of hil/faults.py). "
        "Exit 1 if a judged run failed.")
    p.add_argument("spec", metavar="SPEC.toml", help="campaign spec: a TOML path or a "
                   "built-in name (matrix)")
    p.add_argument("--workers", type=positive_int("--workers"), metavar="N",
                   help="local cluster size (default: the number of cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="use the Dask cluster at ADDRESS, e.g. tcp://HOST:8786")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="campaign folder (default out/campaign-NAME): records, table, plots")
    p.add_argument("--seeds", metavar="LIST",
                   help="run seeds instead of the spec's campaign.seeds, e.g. 1 or 1,2")
    p.add_argument("--list", action="store_true",
                   help="print the expanded runs (index, id, cell, seed, onset) and exit")
    p.set_defaults(handler=run)
