"""``phoenix-hil sweep``: DRR vs normalised propeller input over SMC gains (Figure 8.9)."""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from hil.cli import (
    UsageError,
    add_json_argument,
    add_scenario_argument,
    positive_float,
    positive_float_list,
    positive_int,
    write_json,
)
from hil.commands.sim import add_override_arguments, scenario_from_args, surge_only
from hil.scenario import CONTROLLERS

DEFAULT_GAINS = "10,25,50,100"


def parse_gains(text: str, option: str = "--gains") -> list[float]:
    """``"10,25,50"`` -> [10.0, 25.0, 50.0]; UsageError naming ``option`` unless all > 0."""
    return positive_float_list(text, option)


def write_csv(points: list[dict], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = list(points[0])
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(points)


SHAFTS = ("both", "one")
"""``--shafts`` values: both shafts turning, or the starboard shaft stopped from 50 s (the
22 Apr 1999 casualty, :data:`hil.harbour.FAILED_SHAFT_FAULT`)."""


def parse_shafts(text: str) -> list[str]:
    """``"both,one"`` -> ["both", "one"]; UsageError naming --shafts otherwise."""
    items = [x.strip() for x in text.split(",") if x.strip()]
    bad = [x for x in items if x not in SHAFTS]
    if not items or bad:
        raise UsageError(f"--shafts: expected a list of {', '.join(SHAFTS)}, got {text!r}")
    return list(dict.fromkeys(items))


def print_points(points: list[dict], shafts: str) -> None:
    print(f"{shafts} shaft{'s' if shafts == 'both' else ''}:")
    print(f"{'label':>10s} {'eta':>6s} {'runs':>4s} {'DRR':>7s} {'+/-':>6s} "
          f"{'sig_n/nmax':>10s} {'sigma_x cm':>10s} {'rpm max':>8s} {'% sat':>6s}")
    for p in points:
        print(f"{p['label']:>10s} {p['eta']:6.4g} {p['runs']:4d} {p['drr']:7.3f} "
              f"{p['drr_sd']:6.3f} {p['input']:10.3f} {100 * p['position_std_m']:10.2f} "
              f"{p['rpm_max_abs']:8.0f} {p['pct_time_saturated']:6.1f}")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hil import harbour

    gains = parse_gains(args.gains)
    shafts = parse_shafts(args.shafts)
    s = surge_only(scenario_from_args(args), "sweep")
    if s.controller.name not in ("smc", "dcc"):
        raise UsageError(f"--controller: the sweep varies the SMC gain eta; use smc or dcc, "
                         f"not {s.controller.name!r}")
    for opt, path, ext in (("--csv", args.csv, ".csv"), ("--png", args.png, ".png")):
        if path is not None and path.suffix.lower() != ext:
            raise UsageError(f"{opt}: expected a {ext} file name, got {str(path)!r}")
    seeds = [s.run.seed + i for i in range(args.seeds)]
    n_ticks = int(round(s.run.duration_s * s.run.control_rate_hz))
    sets: dict[str, list[dict]] = {}
    for which in shafts:
        with tqdm(total=n_ticks, desc=f"sweep {len(gains)}x{len(seeds)} {which}", unit="tick",
                  disable=args.quiet) as bar:
            sets[which] = harbour.predict(s, gains, seeds, failed_shaft=which == "one",
                                          progress=bar.update)
        print_points(sets[which], which)
    if args.csv is not None:
        write_csv([{"shafts": k, **p} for k, pts in sets.items() for p in pts], args.csv)
    if args.png is not None:
        from hil import plots

        plots.plot_sweep(sets.get("both", []), args.png, one_shaft=sets.get("one"),
                         title=f"{s.name}: {s.controller.name}, {len(seeds)} seeds x "
                         f"{s.run.duration_s:.0f} s")
    write_json({"scenario": s.name, "controller": s.controller.name, "seeds": seeds,
                "duration_s": s.run.duration_s, "points": sets.get("both", []),
                "points_one_shaft": sets.get("one", [])}, args.json)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="DRR vs normalised input over SMC gains (Figure 8.9), batched over seeds",
        description="Sweep the SMC gain eta (dcc by default) over many seeds in one numpy "
        "batch and report DRR against sigma_n/n_max, plus the free-drift point, with both "
        "shafts and with one (default scenario harbor: the sea fitted by fit-harbour; the "
        "--png plot superimposes Table 8.1's runs at their gain labels, Fig 8.9).",
    )
    add_scenario_argument(p, default="harbor")
    p.add_argument("--controller", choices=[c for c in CONTROLLERS if c in ("smc", "dcc")],
                   help="smc or dcc (default: the scenario's)")
    p.add_argument("--gains", default=DEFAULT_GAINS, metavar="LIST",
                   help=f"comma-separated eta values, each > 0 (default {DEFAULT_GAINS})")
    p.add_argument("--seeds", type=positive_int("--seeds"), default=25, metavar="N",
                   help="seeds per gain (default 25; seeds are scenario seed .. +N-1)")
    p.add_argument("--shafts", default="both,one", metavar="LIST",
                   help="both (shafts turning) and/or one (starboard shaft stopped from 50 s, "
                   "as on 22 Apr 1999); default both,one")
    p.add_argument("--csv", type=Path, metavar="FILE", help="write the points as CSV")
    p.add_argument("--png", type=Path, metavar="FILE", help="write the Figure 8.9 plot")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_override_arguments(p)
    add_json_argument(p)
    p.set_defaults(handler=run)


__all__ = ["register", "parse_gains", "positive_float"]
