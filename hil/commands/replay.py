"""``phoenix-hil replay LOG``: feed a run's recorded sensor bytes back into the firmware in
lockstep and check that the recorded commands come out again, bit for bit.

The MCAP log of ``phoenix-hil run`` holds every bus field every tick, including the raw bytes
each sensor task read from each serial line (``<line>_raw`` / ``<line>_raw_n``) and the
executive's plan (task classes and parameters) in its ``phoenix-hil/bus`` metadata. Replay
rebuilds the same executive (same tasks, same parameters) with three changes: the serial
URLs point at fresh ptys held by this process, the instruments are not configured (no
device is there to answer; the recorded bytes start after the set-up dialogue), and the
motor task's CAN bus is python-can's in-process ``virtual`` bus with no motor controller
on it (it sends, nobody answers; its status fields are therefore not compared, and the
safety monitor's motor-link check is switched off). Per tick
k it writes line by line exactly the bytes recorded for tick k to the ptys, writes their
counts to ``link_expect`` and steps the executive; then it compares the commanded
propeller speed ``n_cmd``, the shaft voltages ``prop_voltage``, the CAN counter
``motor_cmd_seq`` and the DCC's estimates with the recorded values (exact equality; NaN
equals NaN). Works for lockstep and realtime logs alike: the tasks' outputs depend only
on the bytes read per tick.

Exit code 0 when every compared field of every tick matches, 1 otherwise (the first
mismatches are printed), 2 for a file that is not a run log.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from hil.cli import UsageError, add_json_argument, positive_float, write_json

COMPARED = ("n_cmd", "prop_voltage", "motor_cmd_seq", "est_x", "est_u_r", "est_F", "est_u_f",
            "dcc_fused", "nav_x")


def _plan(path: Path) -> dict[str, Any]:
    from mcap.records import Metadata

    from firmware_sim.logger import METADATA_NAME, iter_records

    for rec in iter_records(path):
        if isinstance(rec, Exception):
            break
        if isinstance(rec, Metadata) and rec.name == METADATA_NAME:
            return json.loads(rec.metadata["schema"])
    raise ValueError(f"{path}: no {METADATA_NAME!r} metadata (not a phoenix-hil run log)")


def _same(a: Any, b: Any) -> bool:
    fa = np.asarray([np.nan if x is None else x for x in np.ravel(np.asarray(a, dtype=object))],
                    dtype=float)
    fb = np.asarray([np.nan if x is None else x for x in np.ravel(np.asarray(b, dtype=object))],
                    dtype=float)
    return fa.shape == fb.shape and bool(np.all((fa == fb) | (np.isnan(fa) & np.isnan(fb))))


def replay_log(path: str | Path, max_report: int = 5,
               dcc_overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Replay ``path``; returns {ticks, compared, mismatches, first: [...], match}.

    ``dcc_overrides``: DccTask parameters to change (a what-if replay, e.g. ``{"r_adv":
    10.0}``: the same bytes through a differently tuned filter; commands then differ)."""
    from drivers.pty import PtyPort
    from firmware_sim.logger import read_log
    from firmware_sim.phoenix import phoenix_config
    from firmware_sim.supervisor import Executive
    from firmware_sim.tasks.serial_sensor import LINK_NAMES
    from hil.device_bridge import write_all

    path = Path(path)
    schema = _plan(path)
    tasks = {t["name"]: t for t in schema["extra"]["plan"]["tasks"]}
    missing = [n for n in ("dvl", "adv", "compass", "aux", "navigation", "dcc", "motor")
               if n not in tasks]
    if missing:
        raise ValueError(f"{path}: the logged plan lacks task(s) {missing}")
    log = read_log(path)
    if not log.ticks:
        raise ValueError(f"{path}: no complete tick in the log")
    period = float(schema["extra"]["plan"]["period"])
    ports = {n: PtyPort() for n in LINK_NAMES}
    exe = None
    report: dict[str, Any] = {"log": str(path), "ticks": 0, "compared": list(COMPARED),
                              "mismatches": 0, "first": [], "complete_log": log.complete}
    try:
        def params(name: str, drop: tuple[str, ...]) -> dict[str, Any]:
            return {k: v for k, v in tasks[name]["params"].items() if k not in drop}

        sensors = {n: params(n, ("url", "urls", "mode", "configure"))
                   for n in ("dvl", "adv", "compass", "aux")}
        motor = params("motor", ("mode", "can", "stats_path"))
        motor["mode"] = "realtime"  # take status frames as they come: none will
        motor["can"] = {"interface": "virtual", "channel": f"replay-{id(ports)}"}
        safety = dict(tasks["safety"]["params"]) if "safety" in tasks else {}
        safety["events_path"] = None
        # no motor controller answers in a replay: the motor-link check is off (the
        # recorded run's motor-link events, if any, cannot be reproduced)
        safety["policy"] = {**safety.get("policy", {}), "motor_counter": None}
        cfg = phoenix_config(mode="lockstep", ports={n: p.path for n, p in ports.items()},
                             dcc={**tasks["dcc"]["params"], **(dcc_overrides or {})},
                             motor=motor, sensors=sensors,
                             nav=tasks["navigation"]["params"], configure=False, safety=safety,
                             period=period)
        exe = Executive(cfg)
        exe.start()
        for row in log.ticks:
            k = int(row["n_cmd"]["tick"])
            counts = []
            for n in LINK_NAMES:
                cnt = int(row[f"{n}_raw_n"]["value"]) if row[f"{n}_raw_n"]["valid"] else 0
                data = bytes(row[f"{n}_raw"]["value"][:cnt]) if cnt else b""
                if data:
                    write_all(ports[n], data)
                counts.append(cnt)
            exe.step(writes={"link_expect": counts})
            got = exe.bus.read(COMPARED)
            for f in COMPARED:
                rec = row[f]
                if not rec["valid"] and not got[f].valid:
                    continue
                if rec["valid"] != got[f].valid or not _same(rec["value"], got[f].value):
                    report["mismatches"] += 1
                    if len(report["first"]) < max_report:
                        report["first"].append({"tick": k, "field": f, "recorded": rec["value"],
                                                "replayed": np.asarray(got[f].value).tolist()})
            report["ticks"] += 1
    finally:
        if exe is not None:
            summ = exe.stop("end of replay")
            report["leftover_names"] = summ.get("leftover_names", [])
        for p in ports.values():
            p.close()
    report["match"] = report["mismatches"] == 0 and report["ticks"] == len(log.ticks)
    return report


def run(args: argparse.Namespace) -> int:
    if not args.log.exists():
        raise UsageError(f"LOG: no such file {args.log}")
    from firmware_sim.supervisor import ExecutiveFault

    try:
        rep = replay_log(args.log, dcc_overrides={"r_adv": args.r_adv} if args.r_adv else None)
    except ValueError as exc:
        raise UsageError(f"LOG: {exc}") from None
    except ExecutiveFault as exc:
        print(f"phoenix-hil replay: error: the firmware stopped: {exc}")
        return 1
    print(f"replayed {rep['ticks']} ticks of {args.log}: "
          f"{'commands reproduced exactly' if rep['match'] else 'MISMATCH'} "
          f"({rep['mismatches']} mismatching values in {', '.join(COMPARED)})")
    for m in rep["first"]:
        r, g = m["recorded"], m["replayed"]
        print(f"  tick {m['tick']} {m['field']}: recorded {r} replayed {g}")
    write_json(rep, args.json)
    return 0 if rep["match"] else 1


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="feed a run log's sensor bytes back into the firmware; check the commands",
        description="Replay the raw serial bytes recorded in a `phoenix-hil run` MCAP log "
        "through the same firmware tasks in lockstep and compare the commands tick by tick.")
    p.add_argument("log", type=Path, metavar="LOG", help="run.mcap from phoenix-hil run --out")
    p.add_argument("--r-adv", type=positive_float("--r-adv"), metavar="R",
                   help="what-if: replay with another EKF R_ADV ((mm/s)^2); the commands are "
                   "then expected to differ")
    add_json_argument(p)
    p.set_defaults(handler=run)
