"""Profile a short lockstep ``phoenix-hil run``: one flame graph (SVG) per process.

    python bench/profile_hil.py [--duration S] [--scenario NAME] [--out DIR] [--rate HZ]

Starts ``phoenix-hil run --lockstep`` (plant process, device bridge, the executive's
spawner, clock and tasks, the runner) for S s of vehicle time (default 60 s = 480 ticks),
waits until the run writes ``pids.json`` (every process is up and the ticking phase
begins), then attaches one ``py-spy record`` per process (sampling without pausing the
target, ``--nonblocking``; on-CPU samples only, or with ``--idle`` also the time spent
waiting on a semaphore, a pipe or a Zenoh reply) until that process exits. Writes
``DIR/<role>.svg`` (runner, plant, bridge, clock, dvl, adv, ..., logger; ``--format raw``:
collapsed stacks in ``DIR/<role>.txt``, to grep and sum) and
``DIR/summary.json`` (the run's summary, whose ``phases_ms_per_tick`` splits the tick), and
prints the phases and each task's execution time per tick.

py-spy is a test extra (``pip install -e '.[test]'``, or ``pip install py-spy``); it needs
ptrace rights on the processes (the same user, and ``kernel.yama.ptrace_scope`` 0, or root).
"On-CPU" means runnable to py-spy: a process woken while both cores are busy is
sampled where it waits for one (after a semaphore post or a wait, e.g. ``wait_sem``), so
on 2 cores those lines measure contention, not work. Sampling adds load: the phases
measured under the profiler are slower than a plain run's (compare with
``bench/bench_hil.py``); the flame graphs show where each process spends its time, not the
absolute speed.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path


def _py_spy() -> str:
    exe = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    if not Path(exe).exists():
        raise SystemExit("profile_hil: py-spy not found; pip install py-spy (test extra)")
    return exe


def _wait_pids(path: Path, proc: subprocess.Popen, timeout: float) -> dict:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists():
            try:
                return json.loads(path.read_text())
            except ValueError:  # being written
                pass
        if proc.poll() is not None:
            raise SystemExit(f"profile_hil: the run exited with code {proc.returncode} "
                             f"before it started ticking")
        time.sleep(0.05)
    raise SystemExit(f"profile_hil: {path} not written within {timeout:g} s")


def cpu_s(pid: int) -> float | None:
    """CPU time (user + system, s) of process ``pid`` so far, all its threads; None if gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


FORMATS = {"flamegraph": ".svg", "raw": ".txt", "speedscope": ".json"}
"""py-spy record's output formats and the file name ending of each."""


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--duration", type=float, default=60.0, help="vehicle seconds (60)")
    p.add_argument("--scenario", default="station-keep")
    p.add_argument("--out", type=Path, default=Path("out/profile"), help="where the profiles go")
    p.add_argument("--rate", type=int, default=40,
                   help="py-spy samples per second per process (40)")
    p.add_argument("--idle", action="store_true",
                   help="sample waiting threads too (where the wall time goes, not the CPU)")
    p.add_argument("--format", choices=tuple(FORMATS), default="flamegraph",
                   help="py-spy's output: flamegraph (SVG, default), raw (collapsed stacks, "
                        "one 'frame;frame;... count' line each: grep and sum them), "
                        "speedscope (JSON)")
    p.add_argument("--no-spy", action="store_true",
                   help="no flame graphs: only the CPU time per tick of each process")
    a = p.parse_args()
    spy = None if a.no_spy else _py_spy()
    out = a.out
    out.mkdir(parents=True, exist_ok=True)
    run_dir = out / "run"
    shutil.rmtree(run_dir, ignore_errors=True)
    exe = str(Path(sys.executable).with_name("phoenix-hil"))
    run = subprocess.Popen([exe, "run", a.scenario, "--lockstep", "--duration",
                            repr(a.duration), "--set",
                            f"run.settle_s={min(60.0, a.duration / 4)!r}", "--out",
                            str(run_dir), "--no-plot", "--quiet", "--json",
                            str(out / "summary.json")],
                           stdout=subprocess.DEVNULL)
    spies: list[tuple[str, subprocess.Popen]] = []
    try:
        pids = _wait_pids(run_dir / "pids.json", run, 120.0)
        procs = {"runner": pids["runner"], "plant": pids["plant"], "bridge": pids["bridge"],
                 **{r: pid for r, pid in pids["executive"].items() if r != "spawner"}}
        procs = {r: pid for r, pid in procs.items() if pid is not None}
        for role, pid in procs.items():
            if spy is None:
                continue
            spies.append((role, subprocess.Popen(
                [spy, "record", "--pid", str(pid), "--rate", str(a.rate), "--nonblocking",
                 *(["--idle"] if a.idle else []), "--format", a.format, "--output",
                 str(out / f"{role}{FORMATS[a.format]}")],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)))
        cpu0 = {r: cpu_s(pid) for r, pid in procs.items()}
        cpu1 = dict(cpu0)
        while run.poll() is None:  # the last reading before each process exits
            for r, pid in procs.items():
                c = cpu_s(pid)
                if c is not None:
                    cpu1[r] = c
            time.sleep(0.2)
        rc = run.wait()
    finally:
        if run.poll() is None:
            run.terminate()
            run.wait(30)
        for role, sp in spies:
            try:
                _, err = sp.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                sp.terminate()
                _, err = sp.communicate()
            if sp.returncode:
                print(f"py-spy {role}: exit {sp.returncode}: {err.decode()[-300:]}",
                      file=sys.stderr)
    summary = json.loads((out / "summary.json").read_text())
    print(f"run exit {rc}: {summary['exit_reason']}; {summary['ticks']} ticks, "
          f"speed-up {summary['speedup']:.1f}x (under the profiler)")
    ph = summary["phases_ms_per_tick"]
    print("phases ms/tick: " + ", ".join(f"{k} {v:.3f}" for k, v in ph.items())
          + f"; sum {sum(ph.values()):.3f}")
    print("task exec p50 ms: " + ", ".join(
        f"{r} {t['exec_p50_ms']:.3f}" for r, t in summary["task_timing"].items()))
    ticks = max(summary["ticks"], 1)
    per = {r: 1e3 * (cpu1[r] - cpu0[r]) / ticks for r in procs if cpu0[r] is not None}
    print(f"CPU ms/tick (user+system, all threads; ticking phase and stop): total "
          f"{sum(per.values()):.2f}: " + ", ".join(f"{r} {v:.2f}" for r, v in per.items()))
    if spies:
        print("profiles: " + ", ".join(str(out / f"{r}{FORMATS[a.format]}") for r, _ in spies))
    return rc


if __name__ == "__main__":
    sys.exit(main())
