"""``phoenix-hil seaway``: the vehicle as a mobile wave sensor (dissertation ch. VII, VIII).

Input: a run's MCAP log or a CSV (``LOG``; see hil.seaway_input for the column sets, a
headerless Spotter displacement file also works), or ``--scenario S``: the scenario's sea
synthesised at the vehicle by the plant (station, or ``--speed`` along the scenario heading).
Output: Hs, peak period, bulk mean direction and spread, the MEM peaks, the heading command
of the mission rule (head into the dominant energy, shortest turn), per-frequency values in
the JSON; ``--png`` the polar directional spectrum and the 1-D spectrum.
EVERY direction is nautical: where the waves come FROM, degrees true.

Method: Welch (Hann, 50 % overlap, linear detrend, ``--resolution`` bins, degrees of
freedom reported; fewer than ``--min-dof`` is an error), Fourier moments a1 b1 a2 b2,
cos-2s fit, maximum entropy (Lygre & Krogstad 1986), the iterative Doppler correction for
the vehicle's mean velocity over the ground (``--no-doppler`` to skip it).

``--current-run CSV --fix-end=N,E``: set and drift from a triangular time-based run
(columns t, leg, heading_cmd_deg, heading_deg, speed_mps; with ground_north, ground_east
[m/s, DVL over ground] also the per-leg short-term averages); alone or with a wave input.

Exit 2 for bad input: a missing file or channel, a record too short for the resolution.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hil.cli import (
    UsageError,
    add_json_argument,
    nonneg_float,
    nonneg_int,
    positive_float,
    write_json,
)

CONVENTION = "nautical FROM, deg true"


def _pair(option: str):
    def parse(text: str) -> tuple[float, float]:
        try:
            a, b = (float(v) for v in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{option} needs two numbers A,B, got {text!r}") from None
        if not (np.isfinite(a) and np.isfinite(b)):
            raise argparse.ArgumentTypeError(f"{option} must be finite, got {text!r}")
        return a, b
    return parse


def _load_input(args):
    from hil import seaway_input as si

    if args.log is not None and args.scenario is not None:
        raise UsageError("give LOG or --scenario, not both")
    try:
        if args.scenario is not None:
            from hil.commands.sim import scenario_from_args

            s = scenario_from_args(args, args.scenario)
            return si.from_scenario(s, args.speed or 0.0, args.duration)
        if args.speed is not None:
            raise UsageError("--speed: only with --scenario (a log carries its own velocity)")
        path = Path(args.log)
        if not path.is_file():
            raise UsageError(f"LOG: no such file {str(path)!r}")
        if path.suffix.lower() == ".mcap":
            return si.from_log(path, args.depth, args.water_depth)
        return si.from_csv(path, args.depth, args.water_depth)
    except si.InputError as exc:
        raise UsageError(str(exc)) from None


def _estimate(args, inp):
    from firmware_sim.seaway.directional import estimate
    from firmware_sim.seaway.spectra import RecordTooShort

    try:
        return estimate(inp.vertical, inp.east, inp.north, inp.fs, kind=inp.kind,
                        depth=inp.depth_m, water_depth=inp.water_depth_m,
                        velocity_ne=inp.velocity_ne, doppler=not args.no_doppler,
                        resolution_hz=args.resolution, band_hz=args.band,
                        min_dof=args.min_dof)
    except RecordTooShort as exc:
        raise UsageError(f"--resolution: {inp.source}: {exc}") from None
    except ValueError as exc:
        raise UsageError(f"{inp.source}: {exc}") from None


def _waves(args) -> dict:
    from firmware_sim.seaway.mission import heading_command

    inp = _load_input(args)
    est = _estimate(args, inp)
    summ = est.summary()
    peaks = summ["mem_peaks_from_deg"]
    cmd = heading_command(est.bulk_from_deg, est.bulk_spread_deg, inp.heading_deg,
                          rule=args.rule, peak_from_deg=peaks[0] if peaks else None)
    summ.update({
        "source": inp.source, "fs_hz": inp.fs, "duration_s": inp.duration_s,
        "sensor_depth_m": inp.depth_m, "water_depth_m": inp.water_depth_m,
        "input": inp.info,
        "heading_command": {"rule": args.rule, "heading_cmd_deg_true": cmd.heading_cmd_deg,
                            "from_heading_deg_true": inp.heading_deg,
                            "turn_deg_starboard_positive": cmd.turn_deg,
                            "held": cmd.held, "reason": cmd.reason},
    })
    doppler = (f"Doppler-corrected for {np.hypot(*inp.velocity_ne):.2f} m/s over ground"
               if est.doppler else "no Doppler correction"
               + (" (--no-doppler)" if args.no_doppler and np.hypot(*inp.velocity_ne) else ""))
    print(f"seaway from {inp.source}: {inp.duration_s:.0f} s at {inp.fs:.3g} Hz, "
          f"{inp.kind}; Welch {est.resolution_hz:.4f} Hz bins, {est.dof:.0f} dof; {doppler}")
    print(f"  Hs {est.hs_m:.3f} m   Tp {est.tp_s:.2f} s")
    print(f"  bulk mean direction {est.bulk_from_deg:.1f} deg ({CONVENTION}), spread "
          f"{est.bulk_spread_deg:.1f} deg, cos-2s s = {est.bulk_cos2s_s:.1f}")
    print(f"  MEM peaks (frequency-integrated): "
          f"{', '.join(f'{p:.0f}' for p in peaks) or 'none'} deg ({CONVENTION})")
    print(f"  heading command: {cmd.heading_cmd_deg:.1f} deg true (turn {cmd.turn_deg:+.1f} "
          f"deg from {inp.heading_deg:.1f}): {cmd.reason}")
    if args.png is not None:
        from hil.seaway_plots import plot_seaway

        plot_seaway(est, args.png, title=inp.source)
        print(f"  plot -> {args.png}")
    return summ


def _current(args) -> dict:
    import csv

    from firmware_sim.seaway.current import leg_averages, legs_from_samples, set_and_drift

    path = args.current_run
    if not path.is_file():
        raise UsageError(f"--current-run: no such file {str(path)!r}")
    if args.fix_end is None:
        raise UsageError("--fix-end: required with --current-run (final fix north,east in m "
                         "from the start)")
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        header = reader.fieldnames or []
        rows = list(reader)
    need = ("t", "leg", "heading_cmd_deg", "heading_deg", "speed_mps")
    missing = [c for c in need if c not in header]
    if missing or len(rows) < 2:
        raise UsageError(f"--current-run: {path}: missing column(s) {', '.join(missing)}"
                         if missing else f"--current-run: {path}: fewer than 2 rows")
    try:
        col = {c: np.array([float(r[c]) for r in rows]) for c in header if c in need
               or c in ("ground_north", "ground_east")}
    except ValueError as exc:
        raise UsageError(f"--current-run: {path}: non-numeric value ({exc})") from None
    legs = legs_from_samples(col["t"], col["leg"], col["heading_cmd_deg"], col["heading_deg"],
                             col["speed_mps"])
    cur = set_and_drift(legs, args.fix_start, args.fix_end)
    out = {"closing_error": cur.as_dict(),
           "legs": [{"heading_cmd_deg": lg.heading_cmd_deg, "duration_s": lg.duration_s,
                     "speed_mps": lg.speed_mps, "heading_error_deg": lg.heading_error_deg}
                    for lg in legs],
           "convention": "current set = direction it flows TOWARD, deg true"}
    print(f"current from the closing error of {len(legs)} legs: set "
          f"{cur.set_deg:.0f} deg true (toward), drift {cur.drift_mps:.3f} m/s")
    if "ground_north" in col and "ground_east" in col:
        per = leg_averages(col["leg"], np.stack([col["ground_north"], col["ground_east"]], 1),
                           col["heading_deg"], col["speed_mps"])
        out["leg_averages"] = [c.as_dict() for c in per]
        for i, c in enumerate(per):
            print(f"  leg {i}: short-term average set {c.set_deg:.0f} deg, drift "
                  f"{c.drift_mps:.3f} m/s")
    return out


def run(args: argparse.Namespace) -> int:
    if args.png is not None and args.png.suffix.lower() != ".png":
        raise UsageError(f"--png: expected a .png file name, got {str(args.png)!r}")
    if args.log is None and args.scenario is None and args.current_run is None:
        raise UsageError("give LOG, --scenario NAME|PATH or --current-run CSV")
    summary: dict = {"direction_convention": "waves: nautical, direction waves come FROM, "
                     "degrees true; current: direction it flows TOWARD, degrees true"}
    if args.log is not None or args.scenario is not None:
        summary["waves"] = _waves(args)
    if args.current_run is not None:
        summary["current"] = _current(args)
    write_json(summary, args.json)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("seaway", help="wave direction, spectra and current from the vehicle "
                       "(ch. VII)", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", nargs="?", metavar="LOG", help="MCAP log or CSV of a run")
    p.add_argument("--scenario", metavar="NAME|PATH",
                   help="synthesise the scenario's sea at the vehicle instead of a LOG")
    p.add_argument("--speed", type=nonneg_float("--speed"), metavar="M/S",
                   help="with --scenario: vehicle speed over ground along its heading "
                   "(default 0, station)")
    p.add_argument("--duration", type=positive_float("--duration"), metavar="S",
                   help="with --scenario: record length (default: the scenario's run)")
    p.add_argument("--seed", type=nonneg_int("--seed"), metavar="N",
                   help="with --scenario: its random seed")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                   help="with --scenario: override a scenario field (repeatable)")
    p.add_argument("--resolution", type=positive_float("--resolution"), default=0.01,
                   metavar="HZ", help="Welch frequency resolution (default 0.01 Hz)")
    p.add_argument("--band", type=_pair("--band"), default=(0.04, 0.4), metavar="LO,HI",
                   help="analysis band of true frequencies, Hz (default 0.04,0.4)")
    p.add_argument("--min-dof", type=positive_float("--min-dof"), default=16.0, metavar="N",
                   help="fewest degrees of freedom accepted (default 16)")
    p.add_argument("--no-doppler", action="store_true",
                   help="skip the Doppler correction (take encounter frequencies as true)")
    p.add_argument("--depth", type=nonneg_float("--depth"), metavar="M",
                   help="sensor depth (default: from the log's depth cell)")
    p.add_argument("--water-depth", type=positive_float("--water-depth"), metavar="M",
                   help="water depth (default: depth + DVL altitude from the log)")
    p.add_argument("--rule", choices=("bulk", "peak"), default="bulk",
                   help="heading rule: into the bulk direction (default) or the strongest "
                   "MEM peak")
    p.add_argument("--current-run", type=Path, metavar="CSV",
                   help="triangular time-based run for set and drift")
    p.add_argument("--fix-start", type=_pair("--fix-start"), default=(0.0, 0.0),
                   metavar="N,E", help="start fix, m (default 0,0)")
    p.add_argument("--fix-end", type=_pair("--fix-end"), metavar="N,E",
                   help="final fix, m north,east (negative values: --fix-end=-120,45)")
    add_json_argument(p)
    p.add_argument("--png", type=Path, metavar="FILE.png", help="write the plots")
    p.set_defaults(handler=run)
