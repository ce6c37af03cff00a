"""``phoenix-hil drills [NAME...]``: run the built-in fault drills, print drill /
expectation / measured / pass, exit 1 if any drill fails (2 for a bad name or option)."""

from __future__ import annotations

import argparse
import math
import sys

from hil.cli import UsageError, add_json_argument, write_json
from hil.faults import add_fault_argument, plan_from_args


def _fmt(v: float) -> str:
    if isinstance(v, float) and not math.isfinite(v):
        return "nan"
    return f"{v:.4g}"


def _announce(i: int, n: int, name: str) -> None:
    """Which drill starts and how many remain, on stderr (the table goes to stdout)."""
    left = n - i - 1
    print(f"drills: {i + 1}/{n} {name} running ({left} remaining)", file=sys.stderr,
          flush=True)


def run(args: argparse.Namespace) -> int:
    from hil import drills

    known = drills.names() + list(drills.MISSING)
    wanted = args.names or known
    unknown = [n for n in wanted if n not in known]
    if unknown:
        raise UsageError(f"NAME: unknown drill(s) {', '.join(unknown)}; known: "
                         f"{', '.join(known)}")
    extra = plan_from_args(args)  # a bad --fault exits 2 before anything runs
    try:
        drills.check_inprocess(extra, "--fault")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.fault:
        stack = [n for n in wanted if n not in drills.INPROCESS_DRILLS]
        if stack:
            raise UsageError(f"--fault: extra faults apply to the in-process drills only "
                             f"({', '.join(drills.INPROCESS_DRILLS)}), not {', '.join(stack)}")
    if args.inprocess and args.realtime:
        raise UsageError("--inprocess and --realtime exclude each other")
    if args.list:
        for n in known:
            d = drills.DRILLS.get(n)
            text = f"{d.description} [{', '.join(d.modes)}]" if d else \
                f"NOT IMPLEMENTED: {drills.MISSING[n]}"
            print(f"{n:22s} {text}")
        return 0
    results = []
    header = f"{'drill':22s} {'mode':22s} {'expectation':66s} {'measured':>10s} {'pass':>5s}"
    print(header)
    print("-" * len(header))
    for i_drill, name in enumerate(wanted):
        _announce(i_drill, len(wanted), name)
        kw: dict = {}
        if args.inprocess and name in drills.BOTH:
            kw["mode"] = "inprocess"
        elif args.realtime and name in drills.DRILLS and "realtime" in drills.DRILLS[name].modes:
            kw["mode"] = "realtime"  # lockstep-only drills keep lockstep (their mode column)
        if args.fault:
            kw["extra"] = list(args.fault)
        try:
            if name in drills.MISSING:
                raise NotImplementedError(drills.MISSING[name])
            r = drills.run_drill(name, seed=args.seed, **kw)
        except Exception as exc:  # a drill that cannot run is a failed drill, named
            r = drills.DrillResult(name, "error", [drills.Check(
                f"runs ({type(exc).__name__})", math.nan, False)], note=str(exc))
        results.append(r)
        for i, c in enumerate(r.checks):
            label = name if i == 0 else ""
            mode = r.mode if i == 0 else ""
            print(f"{label:22s} {mode:22s} {c.expectation[:66]:66s} {_fmt(c.measured):>10s} "
                  f"{'ok' if c.passed else 'FAIL':>5s}")
            if c.detail:
                print(f"{'':22s} why: {c.detail}")
        if r.note:
            print(f"{'':22s} note: {r.note}")
        sys.stdout.flush()
    failed = [r.drill for r in results if not r.passed]
    print(f"\n{len(results) - len(failed)} of {len(results)} drills passed"
          + (f"; failed: {', '.join(failed)}" if failed else ""))
    write_json({"drills": [r.as_dict() for r in results], "failed": failed,
                "seed": args.seed}, args.json)
    return 1 if failed else 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "drills", help="run the fault drills (failed shaft, ADV noise, leak, ...) and check "
        "each expectation",
        description="Run built-in fault drills and print drill / mode / expectation / "
        "measured / pass. Each drill's mode says where it ran: lockstep/realtime (full "
        "stack), device (emulator bytes + decoder + safety monitor) or in-process "
        "(fallback: the study loop with plant faults and the safety monitor). Exit 1 if "
        "any drill fails.")
    p.add_argument("names", nargs="*", metavar="NAME", help="drills to run (default: all)")
    p.add_argument("--realtime", action="store_true",
                   help="full-stack drills at wall-clock 8 Hz instead of lockstep (those that "
                   "are lockstep-only - their timing is defined in sim time - stay lockstep)")
    p.add_argument("--inprocess", action="store_true",
                   help="run the drills that have one in their fallback (the in-process loop, "
                   "or device level for adv-garbage and compass-stuck) instead of the full "
                   "stack; --list shows the modes of each")
    p.add_argument("--seed", type=int, default=1, help="run seed (default 1)")
    p.add_argument("--list", action="store_true", help="list the drills and exit")
    add_fault_argument(p)
    add_json_argument(p)
    p.set_defaults(handler=run)
