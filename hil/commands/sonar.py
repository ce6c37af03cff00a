"""``phoenix-hil sonar``: targets in a scanning-sonar capture (ST725-like framing,
drivers/sonar.py) reduced to north/east centroids (Appendix D).

* ``sonar LOG``: LOG is a run's MCAP log (a scenario with ``[devices.sonar]``: the sonar
  line's raw bytes as the firmware's sonar task read them, ``sonar_raw``) or a file of
  raw serial bytes. Decode the frames, take the last full sweep, threshold / cluster /
  size-limit / centroid (firmware_sim.sonar), print and ``--json`` the targets. The
  vehicle's pose: from an MCAP log the pose the firmware referred its last turn to
  (``sonar_pose``), whose online centroids (``sonar_targets_ne``) are printed beside;
  else ``--north/--east/--heading`` (which also override the log's);
* ``sonar --simulate OUT --target N,E [--target ...] [--range M --step DEG]``: write a
  sweep of the emulated head over reflectors at the given positions (at the head's depth)
  to OUT (then analyse it).

Positions in metres north/east of the origin; bearings degrees true. Exit 2 on bad input.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from hil.cli import UsageError, add_json_argument, nonneg_int, positive_float, write_json

MCAP_MAGIC = b"\x89MCAP"


def _target(text: str):
    try:
        n, e = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--target needs N,E in m, got {text!r}") from None
    return n, e


def log_bytes(path: Path) -> tuple[bytes, dict]:
    """(the sonar line's bytes, the firmware's last sonar fields) of a run's MCAP log;
    UsageError if it has no sonar channel."""
    from firmware_sim.logger import read_log

    try:
        log = read_log(path)
    except Exception as exc:
        raise UsageError(f"LOG: {path}: not a readable MCAP log ({exc})") from None
    if "sonar_raw" not in {f.name for f in log.fields}:
        raise UsageError(f"LOG: {path}: no sonar channel (sonar_raw); was the run's "
                         f"scenario's [devices.sonar] enabled?")
    chunks, last = [], None
    for row in log.ticks:
        raw, n = row["sonar_raw"], row["sonar_raw_n"]
        if raw["valid"] and raw["seq"] != last:
            last = raw["seq"]
            chunks.append(bytes(np.asarray(raw["value"], np.uint8)[:int(n["value"])]))
    online = {}
    if log.ticks:
        end = log.ticks[-1]
        for k in ("sonar_pose", "sonar_targets_ne", "sonar_sweeps"):
            if end[k]["valid"]:
                online[k] = np.asarray(end[k]["value"], float)
    return b"".join(chunks), online


def run(args: argparse.Namespace) -> int:
    from drivers.sonar import STEPS_DEG, SonarDecoder, SonarHead
    from drivers.truth import Reflector
    from firmware_sim.sonar import find_targets, sweep_image

    if args.simulate is not None:
        if not args.target:
            raise UsageError("--target: give at least one N,E with --simulate")
        if args.step not in STEPS_DEG:
            raise UsageError(f"--step: one of 0.9, 1.8, 3.6, got {args.step:g}")
        if not 1.0 <= args.range <= 100.0:
            raise UsageError(f"--range: 1..100 m, got {args.range:g}")
        if args.seed < 0:
            raise UsageError(f"--seed: must be >= 0, got {args.seed}")
        head = SonarHead([Reflector(n, e, 0.0) for n, e in args.target], args.range, args.step,
                         rng=np.random.default_rng(args.seed))
        args.simulate.parent.mkdir(parents=True, exist_ok=True)
        args.simulate.write_bytes(head.sweep((args.north or 0.0, args.east or 0.0, 0.0),
                                             args.heading or 0.0))
        print(f"sweep of {len(args.target)} target(s) -> {args.simulate}")
        if args.log is None:
            args.log = args.simulate
    if args.log is None:
        raise UsageError("give LOG or --simulate OUT")
    if not args.log.is_file():
        raise UsageError(f"LOG: no such file {str(args.log)!r}")
    data, online = b"", {}
    if args.log.read_bytes()[:5] == MCAP_MAGIC:
        data, online = log_bytes(args.log)
    else:
        data = args.log.read_bytes()
    pose = online.get("sonar_pose", np.zeros(3))
    north = float(pose[0]) if args.north is None else args.north
    east = float(pose[1]) if args.east is None else args.east
    heading = float(pose[2]) if args.heading is None else args.heading
    dec = SonarDecoder()
    pings = dec.feed(data)
    dec.flush()
    try:
        bearings, img, rng_m = sweep_image(pings)
    except ValueError as exc:
        raise UsageError(f"LOG: {exc}") from None
    res = find_targets(bearings, img, rng_m, (north, east), heading,
                       threshold=args.threshold, min_cells=args.min_cells)
    print(f"{args.log}: {dec.stats.frames_ok} pings ({dec.stats.frames_bad} bad frames), "
          f"range {rng_m:g} m, {img.shape[1]} bins, step {360.0 / len(bearings):g} deg; "
          f"vehicle at north {north:.2f} m east {east:.2f} m heading {heading:.1f} deg true; "
          f"{len(res.targets)} target(s), {res.rejected_small} small cluster(s) rejected")
    for t in res.targets:
        print(f"  north {t.north_m:8.2f} m  east {t.east_m:8.2f} m  range {t.range_m:6.2f} m"
              f"  bearing {t.bearing_true_deg:6.1f} deg true  cells {t.cells}")
    fw = []
    if "sonar_targets_ne" in online:
        fw = [[float(a), float(b)] for a, b in online["sonar_targets_ne"] if math.isfinite(a)]
        print(f"firmware (online, turn {int(online.get('sonar_sweeps', [0]))}): "
              + (", ".join(f"({a:.2f}, {b:.2f})" for a, b in fw) or "no targets")
              + " m north, east")
    write_json({"targets": [t.__dict__ for t in res.targets],
                "rejected_small": res.rejected_small, "rejected_large": res.rejected_large,
                "range_m": rng_m, "bins": int(img.shape[1]),
                "vehicle": {"north_m": north, "east_m": east, "heading_deg": heading},
                "firmware_targets_ne": fw,
                "frames_ok": dec.stats.frames_ok, "frames_bad": dec.stats.frames_bad}, args.json)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sonar", help="scanning-sonar targets -> north/east centroids",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", nargs="?", type=Path, metavar="LOG",
                   help="a run's MCAP log or raw sonar bytes")
    p.add_argument("--north", type=float, default=None,
                   help="vehicle north, m (default: the log's pose, or 0)")
    p.add_argument("--east", type=float, default=None,
                   help="vehicle east, m (default: the log's pose, or 0)")
    p.add_argument("--heading", type=float, default=None,
                   help="vehicle heading, deg true (default: the log's, or 0)")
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
