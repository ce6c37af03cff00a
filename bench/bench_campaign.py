"""Campaign throughput: runs per minute at 1 and 2 Dask workers, side by side with the shell
loop it replaces (``phoenix-hil drills NAME --seed S``, one after the other).

    python bench/bench_campaign.py [--drills a,b,...] [--seeds N]

The same runs three ways, each in a fresh campaign folder (nothing skipped): a serial loop
of ``phoenix-hil drills`` child processes, ``phoenix-hil campaign`` with ``--workers 1``
and with ``--workers 2`` (Dask LocalCluster start-up included: what a user waits for).
Prints wall s, runs/minute and the ratios to the serial loop. The default drills are the
short full-stack ones (12-40 s of vehicle time). The machine's other load counts: on 2
shared cores the 2-worker speed-up is bounded by what the others leave free.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT = "safety-overrun,task-crash,controller-off,can-loss"
CLI = [sys.executable, "-m", "hil.cli"]


def _campaign(spec: Path, workers: int, out: Path) -> float:
    t0 = time.monotonic()
    subprocess.run([*CLI, "campaign", str(spec), "--workers", str(workers), "--out", str(out)],
                   stdout=subprocess.DEVNULL, check=False)
    return time.monotonic() - t0


def _serial(drills: list[str], seeds: list[int]) -> float:
    t0 = time.monotonic()
    for d in drills:
        for s in seeds:
            subprocess.run([*CLI, "drills", d, "--seed", str(s)], stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, check=False)
    return time.monotonic() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drills", default=DEFAULT, help=f"comma list (default {DEFAULT})")
    ap.add_argument("--seeds", type=int, default=1, help="seeds per drill (default 1)")
    a = ap.parse_args()
    drills = a.drills.split(",")
    seeds = list(range(1, a.seeds + 1))
    n = len(drills) * len(seeds)
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "bench.toml"
        spec.write_text(f"[campaign]\nname = \"bench\"\nseeds = {seeds}\n" + "".join(
            f"[[drill]]\nname = \"{d}\"\n" for d in drills))
        res = {"serial loop (phoenix-hil drills)": _serial(drills, seeds)}
        for w in (1, 2):
            res[f"campaign --workers {w}"] = _campaign(spec, w, Path(tmp) / f"w{w}")
    base = res["serial loop (phoenix-hil drills)"]
    print(f"{n} runs ({', '.join(drills)} x {len(seeds)} seed(s))")
    print(f"{'how':36s} {'wall s':>8s} {'runs/min':>9s} {'vs serial':>10s}")
    for k, v in res.items():
        print(f"{k:36s} {v:8.1f} {60 * n / v:9.2f} {base / v:9.2f}x")


if __name__ == "__main__":
    main()
