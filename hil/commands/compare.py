"""``phoenix-hil compare``: chapter V's Cases I-III (and dcc, none) on several seas, one table."""

from __future__ import annotations

import argparse

from hil.cli import UsageError, add_json_argument, write_json
from hil.commands.sim import add_override_arguments, scenario_from_args, surge_only
from hil.scenario import CONTROLLERS

DEFAULT_SCENARIOS = ("chapter5-sine", "chapter5-pm", "chapter5-pm-10m", "harbor-buoy")
CASE_LABEL = {"lqr": "I lqr", "lqr-ar": "II lqr-ar", "smc": "III smc", "dcc": "dcc",
              "none": "none"}


def compare(scenarios, controllers) -> list[dict]:
    """One summary dict per (scenario, controller); each run uses the scenario's seed."""
    from hil import study

    rows = []
    for s in scenarios:
        for name in controllers:
            sc = study.with_controller(s, name)
            rows.append(study.run_summary(sc, study.simulate(sc, ekf="batch")))
    return rows


def format_table(rows: list[dict]) -> str:
    """Fixed-width text table: sigma_x cm, DRR, sigma_n/n_max, max rpm, % saturated."""
    head = (f"{'scenario':16s} {'case':10s} {'sigma_x cm':>10s} {'DRR':>7s} "
            f"{'sig_n/nmax':>10s} {'rpm max':>8s} {'% sat':>6s}")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['scenario'][:16]:16s} {CASE_LABEL[r['controller']]:10s} "
            f"{100 * r['position_std_m']:10.2f} {r['drr']:7.3f} {r['rpm_std_norm']:10.3f} "
            f"{r['rpm_max_abs']:8.0f} {r['pct_time_saturated']:6.1f}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    names = list(args.scenarios or []) + ([args.scenario_opt] if args.scenario_opt else [])
    names = names or list(DEFAULT_SCENARIOS)
    scenarios = [surge_only(scenario_from_args(args, name), "compare") for name in names]
    controllers = args.controllers.split(",") if args.controllers else list(
        ("lqr", "lqr-ar", "smc", "dcc", "none"))
    bad = [c for c in controllers if c not in CONTROLLERS]
    if bad:
        known = ", ".join(CONTROLLERS)
        raise UsageError(f"--controllers: unknown {', '.join(bad)}; known: {known}")
    rows = compare(scenarios, controllers)
    print(format_table(rows))
    print("sigma_x about each run's mean position; 'none' drifts with the current, so its "
          "sigma_x is the drift, its DRR ~1 by definition. Settled statistics after "
          "run.settle_s; each run uses the scenario's seed.")
    write_json({"rows": rows}, args.json)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="Cases I (lqr), II (lqr-ar), III (smc), dcc and none on sine, PM and buoy seas",
        description="Run every controller on each scenario (default: "
        + ", ".join(DEFAULT_SCENARIOS) + ") and print one table.",
    )
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                   help="built-in names or TOML paths")
    p.add_argument("--scenario", dest="scenario_opt", metavar="NAME|PATH",
                   help="one more scenario (same as a positional)")
    p.add_argument("--controllers", metavar="LIST",
                   help="comma-separated subset of " + ",".join(CONTROLLERS))
    add_override_arguments(p)
    add_json_argument(p)
    p.set_defaults(handler=run)
