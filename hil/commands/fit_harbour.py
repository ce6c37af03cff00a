"""``phoenix-hil fit-harbour``: infer the harbour sea from the 1999 trial's published numbers
(:mod:`hil.harbour`) and compare the fit with, or write it into, the ``harbor`` scenario."""

from __future__ import annotations

import argparse

from hil.cli import (
    UsageError,
    add_json_argument,
    add_scenario_argument,
    positive_int,
    scenario_argument,
    write_json,
)


def run(args: argparse.Namespace) -> int:
    from hil import harbour
    from hil.scenario import load, resolve

    try:
        path = resolve(scenario_argument(args))
        base = load(str(path))
    except ValueError as exc:
        raise UsageError(f"SCENARIO: {exc}") from None
    if base.controller.name != "dcc":
        raise UsageError(f"SCENARIO: the trial flew the DCC; {path} has controller "
                         f"{base.controller.name!r}")
    seeds = tuple(range(1, args.seeds + 1))
    print("inputs (published, Table 8.1 / chapter VIII.A, 22 Apr 1999 run 3, eta = 100):")
    for k, v in harbour.PUBLISHED.items():
        print(f"  {k:28s} {v:g}")
    print(f"  casualty                     {harbour.FAILED_SHAFT_FAULT}")
    print("targets (derived): " + ", ".join(f"{k} = {v:.4g}" for k, v in
                                            harbour.TARGETS.items()))
    print(f"family: JONSWAP (gamma 3.3), free {', '.join(p.key for p in harbour.FAMILY)}; "
          f"base {path}; seeds {seeds[0]}..{seeds[-1]} x {base.run.duration_s:.0f} s")
    res = harbour.fit(base, seeds, log=None if args.quiet else
                      (lambda line: print("  eval:", line, flush=True)))
    print("fit: " + ", ".join(f"{p.name} = {res.params[p.name]:.4g} {p.unit}"
                             for p in harbour.FAMILY)
          + f"  ({res.evaluations} evaluations, {res.seconds:.0f} s)")
    print("simulated (seed means):")
    for k, v in res.stats.items():
        print(f"  {k:32s} {v:.4g}")
    print("residuals (simulated / target - 1): " + ", ".join(
        f"{k} {v:+.4f}" for k, v in res.residuals.items()))
    shipped = harbour.shipped_params(path)
    diff = harbour.reproduces(res.params, shipped)
    print("shipped in " + str(path) + ": " + ", ".join(
        f"{k} = {v:.4g} ({100 * diff[k]:.2f} % off)" for k, v in shipped.items()))
    out = res.as_dict()
    out["scenario_file"] = str(path)
    out["shipped"] = shipped
    out["reproduces_shipped"] = all(d <= harbour.TOLERANCE for d in diff.values())
    if args.write_scenario:
        harbour.write_scenario(res.params, path)
        print(f"wrote the fitted values into {path}")
    write_json(out, args.json)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from hil import harbour

    p = sub.add_parser(
        "fit-harbour",
        help="infer the Monterey harbour sea from the 1999 trial's run 3 (scenario harbor)",
        description="Fit the long-period JONSWAP band of the harbor scenario (Hs, Tp) to "
        "the published run 3 of 22 Apr 1999 (water-velocity std 2.7 cm/s, position std / "
        "ground-velocity std 6.4 s) by simulating the in-process DCC loop with the starboard "
        "shaft stopped from 50 s; print the inputs, the fit, its residuals and the "
        "parameters, and compare them with the scenario file "
        f"(reproduced within {100 * harbour.TOLERANCE:g} %).",
    )
    add_scenario_argument(p, default=harbour.SCENARIO)
    p.add_argument("--seeds", type=positive_int("--seeds"), default=len(harbour.FIT_SEEDS),
                   metavar="N", help=f"seeds 1..N of 10 min each (default "
                   f"{len(harbour.FIT_SEEDS)}; the shipped fit used that)")
    p.add_argument("--write-scenario", action="store_true",
                   help="write the fitted values into the scenario file")
    p.add_argument("-q", "--quiet", action="store_true", help="no per-evaluation lines")
    add_json_argument(p)
    p.set_defaults(handler=run)
