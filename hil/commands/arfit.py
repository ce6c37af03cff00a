"""``phoenix-hil arfit RECORD``: AR models of a wave record vs order (chapter III.D).

RECORD is ``buoy`` (the shipped Spotter record) or a Spotter displacement CSV. For each of
``--orders`` (``2..100`` or ``4,6,8``) the AR model is fitted by least squares, Yule-Walker
and (orders <= 16 and multiples of 25) RLS; printed: innovation variance / variance, the
spectral mismatch against the Welch PSD, the order where the variance curve flattens and
the best-matching order. ``--export-order P --toml FILE`` writes the AR(P) model in the form
the DCC's EKF takes (``[ar]`` coeffs, innovation_var, mean; use ``--series velocity --fs 8``
for the along-hull water velocity at the firmware's 8 Hz).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.cli import UsageError, add_json_argument, positive_float, positive_int, write_json


def parse_orders(text: str) -> list[int]:
    """``2..100`` or ``4,6,8`` -> sorted orders >= 1; UsageError naming --orders."""
    try:
        if ".." in text:
            a, b = text.split("..", 1)
            out = list(range(int(a), int(b) + 1))
        else:
            out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--orders: {text!r} is not A..B or a comma list of integers") from None
    if not out or min(out) < 1:
        raise UsageError(f"--orders: {text!r}: need orders >= 1")
    return sorted(set(out))


def run(args: argparse.Namespace) -> int:
    from hil import arfit

    orders = parse_orders(args.orders)
    try:
        s = arfit.load_series(args.record, args.series, args.depth, args.water_depth, args.fs)
        res = arfit.analyse(s, orders)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    print(f"{res['series']}: {res['samples']} samples at {res['fs_hz']:g} Hz, variance "
          f"{res['variance']:.4g} {res['unit']}^2")
    print(f"{'order':>5s} {'LS var/var':>11s} {'YW var/var':>11s} {'RLS var/var':>11s} "
          f"{'mismatch':>9s}")
    for r in res["orders"]:
        rls = f"{r['rls_var_norm']:11.4g}" if "rls_var_norm" in r else f"{'-':>11s}"
        print(f"{r['order']:5d} {r['ls_var_norm']:11.4g} {r['yw_var_norm']:11.4g} {rls} "
              f"{r['mismatch_ls']:9.3f}")
    print(f"innovation variance flattens (within {100 * arfit.FLAT_TOL:.0f} % of order "
          f"{orders[-1]}) at order {res['flattens_at_order']}, 90 % of its decrease over the "
          f"orders reached at order {res['order_90pct_of_decrease']}; spectral mismatch "
          f"smallest at order {res['best_mismatch_order']}")
    out = {k: v for k, v in res.items() if not k.startswith("_")}
    if args.export_order is not None:
        try:
            ar = arfit.export(s, args.export_order)
        except ValueError as exc:
            raise UsageError(f"--export-order: {exc}") from None
        text = arfit.export_toml(ar, s.what)
        out["export"] = ar
        if args.toml:
            args.toml.parent.mkdir(parents=True, exist_ok=True)
            args.toml.write_text(text)
            print(f"AR({args.export_order}) -> {args.toml}")
        else:
            print(text, end="")
    if args.plot:
        arfit.plot(s, res, args.plot, tuple(p for p in (8, 100, res["flattens_at_order"])
                                            if p in orders))
        print(f"plot -> {args.plot}")
    write_json(out, args.json)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("arfit", help="AR models of a wave record vs order (LS, Yule-Walker, "
                       "RLS); export for the DCC's EKF", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("record", metavar="RECORD", help="'buoy' or a Spotter displacement CSV")
    p.add_argument("--orders", default="2..100", help="A..B or a comma list (default 2..100)")
    p.add_argument("--series", choices=("elevation", "velocity"), default="elevation")
    p.add_argument("--depth", type=positive_float("--depth"), default=22.5, metavar="M",
                   help="velocity series: depth below the surface (default 22.5 m, Fig. 3.10)")
    p.add_argument("--water-depth", type=positive_float("--water-depth"), default=45.0,
                   metavar="M", help="velocity series: water depth (default 45 m)")
    p.add_argument("--fs", type=positive_float("--fs"), metavar="HZ",
                   help="resample the series to this rate (8 for the EKF)")
    p.add_argument("--export-order", type=positive_int("--export-order"), metavar="P")
    p.add_argument("--toml", type=Path, metavar="FILE", help="write the exported AR here")
    p.add_argument("--plot", type=Path, metavar="FILE")
    add_json_argument(p)
    p.set_defaults(handler=run)
