"""``phoenix-hil sim``: one in-process closed-loop run (plant + simulated sensors + controller).

Also home of the scenario options shared by ``compare`` and ``sweep``
(:func:`add_override_arguments`, :func:`scenario_from_args`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hil.cli import (
    UsageError,
    add_json_argument,
    add_scenario_argument,
    nonneg_int,
    positive_float,
    scenario_argument,
    write_json,
)
from hil.scenario import CONTROLLERS, DEFAULT_SCENARIO, Scenario, load, parse_set

# flag -> (dotted scenario key, type, help)
_FLAGS: dict[str, tuple[str, Any, str]] = {
    "--eta": ("controller.smc.eta", positive_float("--eta"), "SMC gain eta"),
    "--phi": ("controller.smc.phi", positive_float("--phi"), "SMC boundary layer phi"),
    "--lam": ("controller.smc.lam", positive_float("--lam"), "SMC surface bandwidth lambda (1/s)"),
    "--lqr-r": ("controller.lqr.r", positive_float("--lqr-r"), "LQR control weight R"),
    "--r-adv": ("controller.ekf.r_adv", positive_float("--r-adv"), "EKF ADV noise setting R_ADV"),
    "--hs": ("sea.hs_m", positive_float("--hs"), "significant wave height (m)"),
    "--depth": ("vehicle.depth_m", positive_float("--depth"), "vehicle depth (m)"),
    "--water-depth": ("sea.water_depth_m", positive_float("--water-depth"), "water depth (m)"),
    "--excess-noise": ("sensors.excess_noise", positive_float("--excess-noise"),
                       "ADV noise factor over the vendor figure"),
    "--settle": ("run.settle_s", float, "statistics start after this many seconds"),
}


def add_override_arguments(p: argparse.ArgumentParser, duration: bool = True) -> None:
    """``--duration``, ``--seed``, ``--set KEY=VALUE`` and the named parameter flags."""
    if duration:
        p.add_argument("--duration", type=positive_float("--duration"), metavar="S",
                       help="simulated seconds (default: the scenario's)")
    p.add_argument("--seed", type=nonneg_int("--seed"), metavar="N",
                   help="random seed (default: the scenario's)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                   help="override any scenario field, e.g. --set sea.hs_m=0.5 (repeatable)")
    for flag, (key, typ, text) in _FLAGS.items():
        p.add_argument(flag, type=typ, dest="ovr_" + key.replace(".", "__"), metavar="VALUE",
                       help=f"{text} (= --set {key}=...)")


def overrides_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The dotted-key overrides the user gave (``--set`` first, named flags win)."""
    try:
        ovr = parse_set(getattr(args, "set", []))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    for name, value in vars(args).items():
        if name.startswith("ovr_") and value is not None:
            ovr[name[4:].replace("__", ".")] = value
    if getattr(args, "duration", None) is not None:
        ovr["run.duration_s"] = args.duration
    if getattr(args, "seed", None) is not None:
        ovr["run.seed"] = args.seed
    if getattr(args, "controller", None):
        ovr["controller.name"] = args.controller
    return ovr


def scenario_from_args(args: argparse.Namespace, name: str | None = None) -> Scenario:
    """Load the named scenario with the command-line overrides; UsageError naming the option."""
    name = name or scenario_argument(args)
    ovr = overrides_from_args(args)
    try:
        base = load(name)
    except ValueError as exc:
        raise UsageError(f"--scenario: {exc}") from None
    try:
        return base.with_overrides(ovr)
    except ValueError as exc:
        key = str(exc).split(":")[0]
        flag = next((f for f, (k, _, _) in _FLAGS.items() if k == key
                     and getattr(args, "ovr_" + k.replace(".", "__"), None) is not None), None)
        if key in ("run.duration_s", "run.settle_s") and flag is None \
                and getattr(args, "duration", None) is not None:
            flag = "--duration"
        raise UsageError(f"{flag or '--set'}: {exc}") from None


def scenario_and_faults_from_args(args: argparse.Namespace):
    """(Scenario, FaultPlan) of the scenario argument - a TOML file may carry ``[[faults]]``
    - with the command-line overrides and ``--fault`` strings (after the file's); a bad
    scenario, override or fault is a UsageError naming it (exit 2)."""
    from hil import faults as hil_faults

    try:
        scenario, plan = hil_faults.load_scenario(scenario_argument(args), None,
                                                  cli=getattr(args, "fault", None) or ())
    except ValueError as exc:
        raise UsageError(str(exc) if str(exc).startswith("--fault") else
                         f"--scenario: {exc}") from None
    if not plan:  # plain scenario: the shared override flags with their error attribution
        return scenario_from_args(args), plan
    try:
        return scenario.with_overrides(overrides_from_args(args)), plan
    except ValueError as exc:
        raise UsageError(f"--set: {exc}") from None


def surge_only(scenario: Scenario, command: str) -> Scenario:
    """``scenario``, if the in-process study can fly it (it is the surge model); else a
    UsageError naming the scenario's model and the full-stack ``run`` that flies it."""
    if scenario.vehicle.model != "surge":
        raise UsageError(f"vehicle.model: {scenario.vehicle.model!r} (scenario "
                         f"{scenario.name!r}) is not flown by `{command}` (the in-process "
                         f"study is the surge model); use `phoenix-hil run` (full stack) for "
                         f"the {scenario.vehicle.model} vehicle")
    return scenario


def run(args: argparse.Namespace) -> int:
    from hil import study  # heavy imports only when a run happens

    scenario = surge_only(scenario_from_args(args), "sim")
    if args.plot is not None and args.plot.suffix.lower() != ".png":
        raise UsageError(f"--plot: expected a .png file name, got {str(args.plot)!r}")
    result = study.simulate(scenario)
    summary = study.run_summary(scenario, result)
    for key in ("scenario", "controller", "duration_s", "seed", "position_std_m",
                "ground_velocity_std_mps", "fluid_velocity_std_mps", "drr", "rpm_std_norm",
                "rpm_max_abs", "rpm_demand_max_abs", "pct_time_saturated"):
        v = summary[key]
        print(f"{key:26s} {v:.5g}" if isinstance(v, float) else f"{key:26s} {v}")
    write_json(summary, args.json)
    if args.plot is not None:
        from hil import plots

        title = f"{scenario.name} / {scenario.controller.name}"
        plots.plot_run(result, Path(args.plot), title=title)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sim",
        help="in-process closed loop: plant + simulated sensors + controller",
        description="Run one scenario in process (no links) and print the station-keeping "
        "statistics (after the scenario's settling time).",
    )
    add_scenario_argument(p, default=DEFAULT_SCENARIO)
    p.add_argument("--controller", choices=CONTROLLERS,
                   help="none | lqr | lqr-ar | smc (true states + measured u_f) | dcc (EKF on "
                   "noisy asynchronous sensors + SMC); default: the scenario's")
    add_override_arguments(p)
    add_json_argument(p)
    p.add_argument("--plot", type=Path, metavar="FILE.png",
                   help="write position / rpm / fluid-velocity / thrust plots")
    p.set_defaults(handler=run)
