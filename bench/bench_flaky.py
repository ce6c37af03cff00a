"""Benchmark: how often does a short full-stack lockstep run fail? (issue 13 item 5; goal 0)

Runs the same ``phoenix-hil run SCENARIO --duration S`` (lockstep: plant process, device
bridge on ptys, CAN over Zenoh, the executive) -N times, one after another (``--jobs J``:
J at a time, to load the machine harder), and prints how many failed, and for each failure
its exit code, ``exit_reason`` and the tail of the run's stderr and of its children's
(``stderr_tail`` of the summary). Every run has the same seed, so every completed run must
also have the same ``commands_digest``: the number of distinct digests is printed (1 is
the right answer; more is a determinism failure and counts as one).

Run: python3 bench/bench_flaky.py [-N 100] [--duration 30] [--jobs 1] [--scenario NAME]
Exit 0 if no run failed and the digests agree, else 1.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

RUN = "import sys; from hil.cli import main; sys.exit(main(sys.argv[1:]))"


def one_run(i: int, scenario: str, duration: float, timeout: float) -> dict[str, Any]:
    """Run i: its summary's exit fields, digest, wall time and stderr tails."""
    out = Path(tempfile.mkdtemp(prefix=f"flaky-{i}-"))
    cmd = [sys.executable, "-c", RUN, "run", scenario, "--lockstep", "--quiet", "--no-plot",
           "--duration", repr(duration), "--set", f"run.settle_s={duration / 3!r}",
           "--out", str(out), "--json", str(out / "s.json")]
    t0 = time.monotonic()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        rc, stderr = p.returncode, p.stderr
    except subprocess.TimeoutExpired as exc:  # subprocess.run killed it
        rc = None
        err = exc.stderr or b""
        stderr = (err.decode(errors="replace") if isinstance(err, bytes) else err) + \
            f"\n(bench: killed after {timeout:g} s)"
    wall = time.monotonic() - t0
    try:
        s = json.loads((out / "s.json").read_text())
    except (OSError, ValueError):
        s = {}
    shutil.rmtree(out, ignore_errors=True)
    return {"i": i, "rc": rc, "wall_s": wall, "exit_code": s.get("exit_code"),
            "exit_reason": s.get("exit_reason", "(no summary written)"),
            "ticks": s.get("ticks"), "digest": s.get("commands_digest"),
            "speedup": s.get("speedup"), "stderr": stderr.strip().splitlines()[-8:],
            "children_stderr": s.get("stderr_tail") or {}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-N", type=int, default=100, help="runs (default 100)")
    ap.add_argument("--duration", type=float, default=30.0, help="sim seconds per run")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time (default 1)")
    ap.add_argument("--scenario", default="station-keep")
    ap.add_argument("--timeout", type=float, default=300.0, help="wall s before a run is "
                    "killed and counted failed")
    a = ap.parse_args()
    if a.N < 1 or a.jobs < 1 or a.duration <= 0:
        ap.error("-N and --jobs must be >= 1, --duration > 0")
    print(f"{a.N} x phoenix-hil run {a.scenario} --lockstep --duration {a.duration:g}, "
          f"{a.jobs} at a time; {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.2f}", flush=True)
    t0 = time.monotonic()
    results = []
    with ThreadPoolExecutor(a.jobs) as pool:
        futures = [pool.submit(one_run, i, a.scenario, a.duration, a.timeout)
                   for i in range(a.N)]
        for f in futures:
            r = f.result()
            results.append(r)
            bad = r["rc"] != 0 or r["exit_code"] != 0
            if bad or (r["i"] + 1) % 10 == 0:
                print(f"  run {r['i'] + 1}/{a.N}: rc {r['rc']}, {r['wall_s']:.1f} s"
                      f"{', FAILED: ' + str(r['exit_reason']) if bad else ''}; load "
                      f"{os.getloadavg()[0]:.2f}", flush=True)
    failed = [r for r in results if r["rc"] != 0 or r["exit_code"] != 0]
    digests = Counter(r["digest"] for r in results if r not in failed)
    walls = sorted(r["wall_s"] for r in results)
    print(f"\n{len(failed)} of {a.N} runs failed; {len(digests)} distinct commands digest(s) "
          f"among the {a.N - len(failed)} completed; wall per run median "
          f"{walls[len(walls) // 2]:.1f} s, max {walls[-1]:.1f} s; total "
          f"{time.monotonic() - t0:.0f} s; load average now {os.getloadavg()[0]:.2f}")
    for r in failed:
        print(f"\n--- run {r['i'] + 1}: rc {r['rc']}, exit_code {r['exit_code']}, ticks "
              f"{r['ticks']}, exit_reason: {r['exit_reason']}")
        print("    stderr:", *r["stderr"], sep="\n      ")
        for name, lines in r["children_stderr"].items():
            print(f"    {name} stderr:", *lines, sep="\n      ")
    if len(digests) > 1:
        print("digests:", dict(digests))
    return 0 if not failed and len(digests) <= 1 else 1


if __name__ == "__main__":
    sys.exit(main())
