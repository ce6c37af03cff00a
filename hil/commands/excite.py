"""``phoenix-hil excite``: the chapter-IV open-loop identification input, its spectrum and
its flight.

The scenario (default ``excite``: still water, the eq. 2.94 hull, the flown drive chain,
controller ``open-loop``) defines the input (``controller.excite``: square waves of several
periods). The command prints the fraction of the input's power in 0.02-0.35 Hz and in the
dominant 0.05-0.08 Hz band and writes the spectrum (``DIR/input_spectrum.png``), then flies
it: in-process (``DIR/flight.csv``: commanded n, shaft speeds and voltages, the simulated
ADV u_r and DVL u_g samples) or with ``--hil`` through the full HIL stack in lockstep (the
open-loop task in the firmware's controller slot; ``DIR/run.mcap`` holds what the
vehicle's own sensors saw). Either file is the LOG of ``phoenix-hil identify``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hil.cli import UsageError, add_json_argument, add_scenario_argument, write_json

DEFAULT = "excite"


def run(args: argparse.Namespace) -> int:
    from hil import excite
    from hil.cli import scenario_argument
    from hil.commands.sim import overrides_from_args, scenario_from_args

    s = scenario_from_args(args, scenario_argument(args) or DEFAULT)
    if s.controller.name != "open-loop":
        raise UsageError(f"scenario {s.name!r}: controller.name is {s.controller.name!r}; "
                         f"excite flies controller.name = \"open-loop\"")
    try:
        design = excite.design_from_spec(s.controller.excite, s.run.control_rate_hz)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    dt = 1.0 / s.run.control_rate_hz
    n = design.schedule(dt, int(round(s.run.duration_s / dt)))
    frac = excite.band_fractions(n, dt)
    out = args.out if args.out is not None else Path("out") / f"excite-{s.name}"
    out.mkdir(parents=True, exist_ok=True)
    excite.plot_spectrum(n, dt, out / "input_spectrum.png")
    print(f"input: {len(design.periods_s)} square-wave segments, periods "
          f"{', '.join(f'{p:g}' for p in design.periods_s)} s, amplitude "
          f"{design.amplitude_rps:g} rev/s x levels {design.levels}, one design "
          f"{design.duration_s:g} s, run {s.run.duration_s:g} s")
    print(f"power of n in {excite.BAND[0]}-{excite.BAND[1]} Hz: "
          f"{100 * frac['n_band_fraction']:.1f} %, in {excite.DOMINANT[0]}-"
          f"{excite.DOMINANT[1]} Hz: {100 * frac['n_dominant_fraction']:.1f} %, peak "
          f"{frac['n_peak_hz']:.3f} Hz (n|n|: {100 * frac['n_abs_n_band_fraction']:.1f} %, "
          f"{100 * frac['n_abs_n_dominant_fraction']:.1f} %, {frac['n_abs_n_peak_hz']:.3f} Hz)")
    summary = {"scenario": s.name, "design": {"periods_s": list(design.periods_s),
                                              "cycles": list(design.cycles),
                                              "amplitude_rps": design.amplitude_rps,
                                              "levels": list(design.levels)},
               "spectrum": frac, "spectrum_png": str(out / "input_spectrum.png")}
    if args.hil:
        from hil.runner import HilRun, RunConfig
        from hil.runner import run as run_hil

        name = scenario_argument(args) or DEFAULT
        cfg = RunConfig(scenario=name, overrides=overrides_from_args(args), out_dir=out,
                        status=sys.stderr.isatty(), plot=False)
        try:
            configured = HilRun(cfg)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        result = run_hil(cfg, configured)
        summary.update({"mode": "hil-lockstep", "log": str(out / "run.mcap"),
                        "exit_reason": result.get("exit_reason"),
                        "ticks": result.get("ticks")})
        print(f"HIL run: {result.get('ticks')} ticks, {result.get('exit_reason')}; log "
              f"{out / 'run.mcap'}")
        code = int(result.get("exit_code", 0))
    else:
        cols = excite.fly(s)
        excite.write_csv(cols, out / "flight.csv")
        summary.update({"mode": "in-process", "log": str(out / "flight.csv"),
                        "ticks": int(cols["time"].size)})
        print(f"in-process flight: {cols['time'].size} ticks -> {out / 'flight.csv'}")
        code = 0
    print(f"identify with: phoenix-hil identify {summary['log']}")
    write_json(summary, args.json)
    return code


def register(sub: argparse._SubParsersAction) -> None:
    from hil.commands.sim import add_override_arguments

    p = sub.add_parser("excite", help="open-loop identification input: spectrum and flight "
                       "(in-process or --hil)", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_argument(p, DEFAULT)
    p.add_argument("--hil", action="store_true",
                   help="fly it through the full HIL stack (lockstep) instead of in-process")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="output directory (default out/excite-<scenario>)")
    add_override_arguments(p)
    add_json_argument(p)
    p.set_defaults(handler=run)
