"""``phoenix-hil identify LOG``: surge-model identification of chapter IV from a run's log.

LOG is a run's MCAP log (``phoenix-hil excite --hil`` / ``run``: the ADV, the DVL, the
commanded n, the motor-status shaft speeds and the shaft voltages) or a CSV with named
columns (``phoenix-hil excite``'s ``flight.csv``: time, n_cmd, shaft_port, shaft_stbd,
volt_port, volt_stbd, adv_u_r, adv_t, dvl_u_g, dvl_t).

Stage 1 is the dissertation's estimator: a Kalman filter / RLS (``--r`` measurement noise,
``--q`` the diagonal q_ii of Q, ``--forgetting``) on the Euler-discretised second-order model
linear in C1..C5, mapped to alpha, beta, gamma, tau with delta-method bounds. Stage 2 refines
them by output error of the continuous model on the sensors' own samples. Printed: both
against Table 4.1, the held-out NRMSE, residual whiteness (Ljung-Box), the per-shaft cubic
speed -> voltage maps; ``--toml`` writes the identified model as a TOML fragment (default
printed), ``--plot`` the parameter/covariance evolution, residual autocorrelation,
simulated-vs-measured and voltage-map figure. Bad data exits 2 naming what is missing.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.cli import UsageError, add_json_argument, nonneg_float, positive_float, write_json


def run(args: argparse.Namespace) -> int:
    from hil import identify
    from hil.ident_data import DataError, load

    if not 0.0 < args.forgetting <= 1.0:
        raise UsageError(f"--forgetting: {args.forgetting} is not in (0, 1]")
    cfg = identify.IdentifyConfig(velocity=args.velocity, holdout=args.holdout, r=args.r,
                                  q=args.q, forgetting=args.forgetting)
    try:
        data = load(args.log)
        summary = identify.identify(data, cfg)
    except DataError as exc:
        raise UsageError(str(exc)) from None
    print(identify.format_table(summary))
    frag = identify.toml_fragment(summary)
    if args.toml:
        args.toml.parent.mkdir(parents=True, exist_ok=True)
        args.toml.write_text(frag)
        print(f"TOML fragment -> {args.toml}")
    else:
        print("\n" + frag, end="")
    if args.plot:
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        identify.plot(summary, args.plot)
        print(f"plot -> {args.plot}")
    summary.pop("_arrays")
    summary["toml"] = frag
    write_json(summary, args.json)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("identify", help="chapter-IV surge identification (KF/RLS + output "
                       "error) from an MCAP log or CSV", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", type=Path, metavar="LOG", help="MCAP log or CSV with named columns")
    p.add_argument("--velocity", choices=("adv", "dvl", "both"), default="both",
                   help="velocity sensor(s) to identify from (default both)")
    p.add_argument("--holdout", type=positive_float("--holdout"), default=0.3,
                   metavar="FRACTION", help="tail of the record held out (default 0.3)")
    p.add_argument("--r", type=positive_float("--r"), default=0.01, metavar="R",
                   help="stage-1 measurement noise R (default 0.01, the text's)")
    p.add_argument("--q", type=nonneg_float("--q"), default=0.0, metavar="Q_II",
                   help="stage-1 process noise q_ii per coefficient (default 0: RLS; the "
                        "text's 5.0 keeps the filter from converging in SI units)")
    p.add_argument("--forgetting", type=positive_float("--forgetting"), default=1.0,
                   metavar="LAMBDA", help="stage-1 forgetting factor (0, 1] (default 1)")
    p.add_argument("--toml", type=Path, metavar="FILE", help="write the TOML fragment here")
    p.add_argument("--plot", type=Path, metavar="FILE", help="write the figure (PNG) here")
    add_json_argument(p)
    p.set_defaults(handler=run)
