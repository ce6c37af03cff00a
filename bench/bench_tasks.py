"""The tasks' own per-run cost: each Phoenix task's ``iterate`` on a run's recorded inputs.

    python bench/bench_tasks.py LOG [--against TREE] [--reps N] [--profile TASK]

LOG is the MCAP log of a ``phoenix-hil run`` (every bus field every tick, the plan with
the tasks' parameters). Each task (dvl, adv, compass, aux: pty read + decode + publish;
navigation; safety; dcc: EKF + SMC; motor: voltage map + CAN encode + send on python-can's
in-process ``virtual`` bus, nobody answering) is built from the logged parameters and
driven tick by tick in this process with the logged samples as its inputs (no bus, no
clock, no hand-over: what remains is the task's body). The sensor tasks read the logged
raw bytes from real ptys in lockstep mode (the bytes are written to the pty before the
timed call). Printed per task: wall and CPU time per ``iterate`` (us, best pass of
``--reps``), and a digest of everything it returned, tick by tick.

``--against TREE`` runs the same measurement with another checkout's code (e.g. a
baseline worktree of main, ``git worktree add --detach /work/wt/NAME-base main``) in a
subprocess, alternating with this tree's, and prints both side by side with the ratio
and whether the outputs' digests agree (they must: the per-tick outputs bit for bit).
(The same comparison of whole runs: ``bench_hil.py`` of each tree, each started from its
own tree's directory with ``PYTHONPATH`` set to it - the executive's children start with
``python -c``, which puts the working directory first on ``sys.path``.)
``--profile TASK`` prints cProfile's top functions of that task's iterate instead.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

TASKS = ("dvl", "adv", "compass", "aux", "navigation", "safety", "dcc", "motor")
LINKS = {"dvl": ("dvl",), "adv": ("adv",), "compass": ("tcm2",),
         "aux": ("depth", "leak", "battery")}
"""The serial links each sensor task reads."""
ROOT = Path(__file__).resolve().parent.parent


def _samples(row: dict, fields: dict, names) -> dict:
    from firmware_sim.bus import Sample

    out = {}
    for n in names:
        m = row[n]
        f = fields[n]
        v = m["value"]
        if v is None:
            v = np.zeros(f.shape, f.dtype) if f.shape else 0
        elif f.shape:
            v = np.asarray(v, dtype=f.dtype)
        elif f.dtype == "b1":
            v = bool(v)
        elif f.dtype.startswith(("i", "u")):
            v = int(v)
        else:
            v = float(v)
        stamp = float("nan") if m["stamp"] is None else float(m["stamp"])
        out[n] = Sample(v, int(m["seq"]), int(m["tick"]), stamp, bool(m["valid"]))
    return out


class _FakeBus:
    """What a task reads from the bus directly (``link_expect``, ``safety_override``)."""

    def __init__(self, names) -> None:
        self.row: dict = {}
        self.schema = type("S", (), {"names": tuple(names)})()

    def read_one(self, name: str):
        return self.row[name]


def _digest_update(h, out: Any) -> None:
    for k in sorted(out or {}):
        v = out[k]
        a = np.asarray(v)
        h.update(k.encode())
        h.update(a.astype(float).tobytes() if a.dtype != object else repr(v).encode())


def _build(name: str, spec: dict, ports: dict, tag: str):
    from firmware_sim.computers import load_class

    params = dict(spec["params"])
    if name in ("dvl", "adv", "compass"):
        params.update(url=ports[LINKS[name][0]].path, configure=False, mode="lockstep")
    elif name == "aux":
        params.update(urls={n: ports[n].path for n in ("depth", "leak", "battery")},
                      configure=False, mode="lockstep")
    elif name == "safety":
        params["events_path"] = None
    elif name == "motor":
        params.update(mode="realtime", stats_path=None,
                      can={"interface": "virtual", "channel": f"bench-{tag}"})
    elif name == "logger":
        raise ValueError("logger: not a task body of this bench")
    return load_class(spec["cls"])(**params)


def measure(log_path: str, reps: int, only: list[str], profile: str | None) -> dict:
    """{task: {wall_us, cpu_us, digest, ticks}} of this interpreter's code."""
    from drivers.pty import PtyPort
    from firmware_sim.logger import read_log
    from firmware_sim.task import Tick
    from firmware_sim.tasks.serial_sensor import LINK_NAMES
    from hil.commands.replay import _plan
    from hil.device_bridge import write_all

    schema = _plan(Path(log_path))
    plan = schema["extra"]["plan"]
    period = float(plan["period"])
    specs = {t["name"]: t for t in plan["tasks"]}
    log = read_log(log_path)
    fields = {f.name: f for f in log.fields}
    res: dict[str, dict] = {}
    for name in only:
        spec = specs[name]
        consumes = tuple(spec["consumes"])
        inputs = [_samples(r, fields, consumes) for r in log.ticks]
        direct = [_samples(r, fields, [n for n in ("link_expect", "safety_override")
                                       if n in r]) for r in log.ticks]
        best_w = best_c = float("inf")
        digest = ""
        for rep in range(reps):
            ports = {n: PtyPort() for n in LINK_NAMES}
            task = _build(name, spec, ports, f"{os.getpid()}-{rep}")
            fake = _FakeBus(fields)
            task.name, task.period, task.bus = name, period, fake
            task.setup()
            h = hashlib.sha256()
            wall = cpu = 0.0
            prof = None
            if profile == name and rep == reps - 1:
                import cProfile

                prof = cProfile.Profile()
            try:
                for row, inp, dr in zip(log.ticks, inputs, direct, strict=True):
                    k = int(row["n_cmd"]["tick"])
                    fake.row = dr
                    for n in LINKS.get(name, ()):
                        cnt = int(row[f"{n}_raw_n"]["value"]) if row[f"{n}_raw_n"]["valid"] \
                            else 0
                        if cnt:
                            write_all(ports[n], bytes(row[f"{n}_raw"]["value"][:cnt]))
                    tick = Tick(k, k * period, period, 0)
                    if prof is not None:
                        prof.enable()
                    w0, c0 = time.perf_counter(), time.process_time()
                    out = task.iterate(tick, inp)
                    w1, c1 = time.perf_counter(), time.process_time()
                    if prof is not None:
                        prof.disable()
                    wall += w1 - w0
                    cpu += c1 - c0
                    _digest_update(h, out)
            finally:
                task.teardown()
                for p in ports.values():
                    p.close()
            n = len(log.ticks)
            best_w, best_c = min(best_w, wall / n * 1e6), min(best_c, cpu / n * 1e6)
            digest = h.hexdigest()[:16]
            if prof is not None:
                import pstats

                pstats.Stats(prof, stream=sys.stderr).sort_stats("tottime").print_stats(25)
        res[name] = {"wall_us": best_w, "cpu_us": best_c, "digest": digest,
                     "ticks": len(log.ticks)}
    return res


def _child(tree: str, args: argparse.Namespace) -> dict:
    env = {**os.environ, "PYTHONPATH": tree}
    cmd = [sys.executable, str(Path(__file__).resolve()), args.log, "--reps", str(args.reps),
           "--tasks", ",".join(args.tasks), "--emit-json"]
    out = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("--against", metavar="TREE", help="another checkout to compare with")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--tasks", type=lambda s: s.split(","), default=list(TASKS))
    ap.add_argument("--profile", metavar="TASK")
    ap.add_argument("--emit-json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    bad = [t for t in args.tasks if t not in TASKS]
    if bad:
        ap.error(f"--tasks: unknown task(s) {bad}; one of {TASKS}")
    if not Path(args.log).is_file():
        ap.error(f"log: {args.log} is not a file")
    if args.emit_json:
        print(json.dumps(measure(args.log, args.reps, args.tasks, None)))
        return 0
    if not args.against:
        res = measure(args.log, args.reps, args.tasks, args.profile)
        print(f"{'task':<11}{'wall us':>9}{'cpu us':>9}  digest ({res[args.tasks[0]]['ticks']}"
              f" ticks)")
        for t, r in res.items():
            print(f"{t:<11}{r['wall_us']:9.1f}{r['cpu_us']:9.1f}  {r['digest']}")
        return 0
    mine, base = str(ROOT), str(Path(args.against).resolve())
    runs: dict[str, list[dict]] = {"base": [], "this": []}
    for _ in range(2):  # alternate, so both see the same load
        runs["base"].append(_child(base, args))
        runs["this"].append(_child(mine, args))
    print(f"load average {os.getloadavg()[0]:.2f}; us per iterate (best of {args.reps} "
          f"passes x 2 runs), base = {base}")
    print(f"{'task':<11}{'base wall':>10}{'this wall':>10}{'ratio':>7}{'base cpu':>10}"
          f"{'this cpu':>10}{'ratio':>7}  outputs")
    ok = True
    for t in args.tasks:
        b = {k: min(r[t][k] for r in runs["base"]) for k in ("wall_us", "cpu_us")}
        m = {k: min(r[t][k] for r in runs["this"]) for k in ("wall_us", "cpu_us")}
        same = runs["base"][0][t]["digest"] == runs["this"][0][t]["digest"]
        ok &= same
        print(f"{t:<11}{b['wall_us']:10.1f}{m['wall_us']:10.1f}{m['wall_us'] / b['wall_us']:7.2f}"
              f"{b['cpu_us']:10.1f}{m['cpu_us']:10.1f}{m['cpu_us'] / b['cpu_us']:7.2f}  "
              f"{'identical' if same else 'DIFFER'} {runs['this'][0][t]['digest']}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
