"""``phoenix-hil sonar``: targets in a scanning-sonar capture (ST725-like framing,
drivers/sonar.py) reduced to north/east centroids (Appendix D).

* ``sonar LOG [--north N --east E --heading DEG]``: decode the frames of LOG (raw serial
  bytes), take the last full sweep, threshold / cluster / size-limit / centroid
  (firmware_sim.sonar), print and ``--json`` the targets;
* ``sonar --simulate OUT --target N,E [--target ...] [--range M --step DEG]``: write a
  sweep of the emulated head over the given targets to OUT (then analyse it).

Positions in metres north/east of the origin; bearings degrees true. Exit 2 on bad input.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hil.cli import UsageError, add_json_argument, nonneg_int, positive_float, write_json


def _target(text: str):
    try:
        n, e = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--target needs N,E in m, got {text!r}") from None
    return n, e


def sweep_image(pings) -> tuple[np.ndarray, np.ndarray, float]:
    """(bearings, intensity image, range) of the LAST full turn of ``pings`` (same range,
    bins and step); UsageError if there is none."""
    if not pings:
        raise UsageError("LOG: no valid sonar frame found")
    last = pings[-1]
    same = [p for p in pings if (p.range_m, p.nbins, p.step_deg) ==
            (last.range_m, last.nbins, last.step_deg)]
    per_turn = int(round(360.0 / last.step_deg))
    if len(same) < per_turn:
        raise UsageError(f"LOG: {len(same)} pings, a full sweep needs {per_turn}")
    turn = same[-per_turn:]
    order = np.argsort([p.bearing_deg for p in turn])
    return (np.array([turn[i].bearing_deg for i in order]),
            np.stack([turn[i].intensity for i in order]), last.range_m)


def run(args: argparse.Namespace) -> int:
    from drivers.sonar import STEPS_DEG, SonarDecoder, SonarHead, Target
    from firmware_sim.sonar import find_targets

    if args.simulate is not None:
        if not args.target:
            raise UsageError("--target: give at least one N,E with --simulate")
        if args.step not in STEPS_DEG:
            raise UsageError(f"--step: one of 0.9, 1.8, 3.6, got {args.step:g}")
        head = SonarHead([Target(n, e) for n, e in args.target], args.range, args.step,
                         rng=np.random.default_rng(args.seed))
        args.simulate.parent.mkdir(parents=True, exist_ok=True)
        args.simulate.write_bytes(head.sweep(args.north, args.east, args.heading))
        print(f"sweep of {len(args.target)} target(s) -> {args.simulate}")
        if args.log is None:
            args.log = args.simulate
    if args.log is None:
        raise UsageError("give LOG or --simulate OUT")
    if not args.log.is_file():
        raise UsageError(f"LOG: no such file {str(args.log)!r}")
    dec = SonarDecoder()
    pings = dec.feed(args.log.read_bytes())
    dec.flush()
    bearings, img, rng_m = sweep_image(pings)
    res = find_targets(bearings, img, rng_m, (args.north, args.east), args.heading,
                       threshold=args.threshold, min_cells=args.min_cells)
    print(f"{args.log}: {dec.stats.frames_ok} pings ({dec.stats.frames_bad} bad frames), "
          f"range {rng_m:g} m, {img.shape[1]} bins, step {360.0 / len(bearings):g} deg; "
          f"{len(res.targets)} target(s), {res.rejected_small} small cluster(s) rejected")
    for t in res.targets:
        print(f"  north {t.north_m:8.2f} m  east {t.east_m:8.2f} m  range {t.range_m:6.2f} m"
              f"  bearing {t.bearing_true_deg:6.1f} deg true  cells {t.cells}")
    write_json({"targets": [t.__dict__ for t in res.targets],
                "rejected_small": res.rejected_small, "rejected_large": res.rejected_large,
                "range_m": rng_m, "bins": int(img.shape[1]),
                "frames_ok": dec.stats.frames_ok, "frames_bad": dec.stats.frames_bad}, args.json)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sonar", help="scanning-sonar targets -> north/east centroids",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", nargs="?", type=Path, metavar="LOG", help="raw sonar bytes")
    p.add_argument("--north", type=float, default=0.0, help="vehicle north, m")
    p.add_argument("--east", type=float, default=0.0, help="vehicle east, m")
    p.add_argument("--heading", type=float, default=0.0, help="vehicle heading, deg true")
    p.add_argument("--threshold", type=positive_float("--threshold"), default=10.0,
                   help="high-return threshold (default 10)")
    p.add_argument("--min-cells", type=nonneg_int("--min-cells"), default=4,
                   help="smallest cluster kept, cells (default 4)")
    p.add_argument("--simulate", type=Path, metavar="OUT", help="write an emulated sweep")
    p.add_argument("--target", type=_target, action="append", metavar="N,E",
                   help="with --simulate: a target at N,E m (repeatable; --target=-5,3)")
    p.add_argument("--range", type=positive_float("--range"), default=20.0, help="range, m")
    p.add_argument("--step", type=float, default=0.9, help="step 0.9 | 1.8 | 3.6 deg")
    p.add_argument("--seed", type=int, default=0, help="noise seed of --simulate")
    add_json_argument(p)
    p.set_defaults(handler=run)
