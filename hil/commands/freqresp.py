"""``phoenix-hil freqresp``: Fig 5.31 (disturbance -> position and ground velocity over the
sea spectrum) and Figs 6.11-12 (ADV -> propeller for two R_ADV), estimated from the
closed-loop simulation (cross-spectral H1 over seeds; see :mod:`hil.study.freqresp` for the
method). ``--analytic`` sets each gain's measured |u_g/u_f| beside the firmware SMC's
closed-loop analysis (table, and dashed curves in the plot): at the u_f spectral peak, and
as the DRR that analysis gives over the sea's spectrum against the simulated DRR."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hil.cli import add_json_argument, add_scenario_argument, positive_int, write_json
from hil.commands.sim import add_override_arguments, scenario_from_args, surge_only
from hil.commands.sweep import parse_gains

DEFAULT_ETAS = "10,50,100"
DEFAULT_R_ADV = "10,100"


def run(args: argparse.Namespace) -> int:
    from hil import study
    from hil.study import freqresp

    etas = parse_gains(args.gains)
    r_advs = parse_gains(args.r_adv, "--r-adv-list") if args.r_adv else []
    s = surge_only(scenario_from_args(args), "freqresp")
    s_smc = s if s.controller.name in ("smc", "dcc") else study.with_controller(s, "smc")
    seeds = [s.run.seed + i for i in range(args.seeds)]
    f_sea, p_sea = freqresp.sea_spectrum(s, seeds)
    band = freqresp.energetic_band(f_sea, p_sea)
    resp = freqresp.disturbance_responses(s_smc, etas, seeds)
    curves, ground = resp["x"], resp["u_g"]
    print(f"disturbance -> position |X/u_f| (s), {s_smc.controller.name} on {s.name}, "
          f"{len(seeds)} seeds; energetic band {f_sea[band][0]:.3f}-{f_sea[band][-1]:.3f} Hz")
    print(f"{'f Hz':>7s} {'S_uf':>9s} " + " ".join(f"{c.label:>11s}" for c in curves))
    for i in np.flatnonzero(band)[:: max(1, int(band.sum()) // 12)]:
        print(f"{f_sea[i]:7.3f} {p_sea[i]:9.2e} " + " ".join(f"{c.mag[i]:11.3f}" for c in curves))
    for c in curves:
        print(f"  {c.label:>11s}: DRR {c.stats['drr']:.3f}, sigma_n/n_max "
              f"{c.stats['rpm_std_norm']:.3f}, sigma_x {100 * c.stats['position_std_m']:.2f} cm")
    comparison = freqresp.compare_with_analysis(f_sea, p_sea, ground)
    if args.analytic:
        fp = comparison["peak_hz"]
        print(f"|u_g/u_f| measured vs the firmware SMC's closed-loop analysis; u_f spectral "
              f"peak {fp:.3f} Hz = {2 * np.pi * fp:.3f} rad/s")
        print(f"{'':>13s} {'|H| sim':>8s} {'analytic':>8s} {'DRR sim':>8s} {'analytic':>8s}")
        for a in comparison["gains"]:
            print(f"  {a['label']:>11s} {a['mag_at_peak_sim']:8.3f} "
                  f"{a['mag_at_peak_analytic']:8.3f} {a['drr_sim']:8.3f} "
                  f"{a['drr_analytic']:8.3f}")
    adv = freqresp.adv_to_propeller(s, r_advs, seeds) if r_advs else []
    if adv:
        f = adv[0].f
        print(f"ADV -> propeller |n/u_ADV| ((rev/s)/(m/s)), dcc, paired runs, {len(seeds)} seeds")
        print(f"{'f Hz':>7s} " + " ".join(f"{a.label + ' sim':>14s} {'linear':>8s}"
                                          for a in adv))
        for i in range(1, len(f) - 1, max(1, len(f) // 12)):
            print(f"{f[i]:7.3f} " + " ".join(f"{a.mag[i]:14.2f} {a.linear[i]:8.2f}"
                                             for a in adv))
        for a in adv:
            print(f"  {a.label}: sigma_x {100 * a.stats['position_std_m']:.2f} cm, "
                  f"sigma_n/n_max {a.stats['rpm_std_norm']:.3f}")
    if args.png is not None:
        from hil import plots

        plots.plot_freqresp(f_sea[band], p_sea[band],
                            {c.label: (c.f[band], c.mag[band]) for c in curves},
                            {a.label: (a.f[1:-1], a.mag[1:-1]) for a in adv}
                            | {f"{a.label} linear": (a.f[1:-1], a.linear[1:-1]) for a in adv},
                            args.png,
                            ground={g.label: (g.f[band], g.mag[band]) for g in ground},
                            analytic={g.label: (g.f[band], g.linear[band]) for g in ground}
                            if args.analytic else None)
    write_json({
        "scenario": s.name, "seeds": seeds, "method": "H1 cross-spectral estimate over seeds",
        "sea": {"f_hz": f_sea, "psd": p_sea, "band": band},
        "disturbance_to_position": [{"label": c.label, "f_hz": c.f, "mag_s": c.mag,
                                     "analytic_mag_s": c.linear,
                                     "coherence": c.coherence, "stats": c.stats}
                                    for c in curves],
        "disturbance_to_ground_velocity": [{"label": g.label, "f_hz": g.f, "mag": g.mag,
                                            "analytic_mag": g.linear,
                                            "coherence": g.coherence} for g in ground],
        "analytic_comparison": comparison,
        "adv_to_propeller": [{"label": a.label, "f_hz": a.f, "mag": a.mag,
                              "linear_mag": a.linear, "coherence": a.coherence,
                              "stats": a.stats} for a in adv],
    }, args.json)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "freqresp",
        help="closed-loop |X/u_f| over the sea spectrum (Fig 5.31) and ADV -> propeller "
        "(Figs 6.11-12)",
        description="Frequency responses measured on the simulated closed loop by "
        "cross-spectral estimation over seeds.",
    )
    add_scenario_argument(p, default="chapter5-pm-10m")
    p.add_argument("--gains", default=DEFAULT_ETAS, metavar="LIST",
                   help=f"SMC eta values for Fig 5.31 (default {DEFAULT_ETAS})")
    p.add_argument("--r-adv-list", dest="r_adv", default=DEFAULT_R_ADV, metavar="LIST",
                   help=f"EKF R_ADV settings for Figs 6.11-12 (default {DEFAULT_R_ADV}; "
                   "empty to skip)")
    p.add_argument("--seeds", type=positive_int("--seeds"), default=4, metavar="N")
    p.add_argument("--png", type=Path, metavar="FILE", help="write the plots")
    p.add_argument("--analytic", action="store_true",
                   help="compare each gain's measured |u_g/u_f| with the firmware SMC's "
                   "closed-loop analysis (table; dashed curves in the --png plot)")
    add_override_arguments(p)
    add_json_argument(p)
    p.set_defaults(handler=run)
