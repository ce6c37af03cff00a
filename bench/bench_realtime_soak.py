"""Benchmark: the full HIL stack in realtime for a long time under CPU load (issue 13 "must
hold": a 1-hour realtime run with two CPU hogs, 0 missed deadlines with SCHED_FIFO; without
FIFO, p99 and the misses and their cause).

Runs ``phoenix-hil run --realtime`` (plant process, device bridge on ptys, CAN over Zenoh, the
two-computer executive with the DCC) for --duration seconds of wall time while --hogs busy-loop
processes compete for the CPU, then prints ticks, missed deadlines (split into the host's -
a miss whose tick coincides with hypervisor steal - and the firmware's), the executive clock's
lateness p50/p99/max, the plant's own pacing, and per-task timing. ``--both`` runs with
SCHED_FIFO and then without it (the same command with CAP_SYS_NICE dropped through
``setpriv``, as an unprivileged user would run it) and prints them side by side.

The hogs run at nice 19: this machine is shared with other jobs, and a nice-0 hog would take
their CPU too. A SCHED_FIFO run preempts any SCHED_OTHER hog whatever its nice value; a
SCHED_OTHER run competes with them by CFS weight (nice 19 is 15/1024 of a nice-0 task), and
with everything else the machine runs (the load average is printed before and after).

Run: python3 bench/bench_realtime_soak.py [--duration S] [--hogs N] [--no-fifo | --both]
     [--scenario NAME] [--json FILE]   (defaults: 3600 s, 2 hogs, FIFO only)
Exit 0 if every run had 0 missed deadlines (FIFO) / p99 <= 5 ms (SCHED_OTHER), else 1.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HOG = ("import signal\nfrom firmware_sim import rt\nrt.die_with_parent(signal.SIGKILL)\n"
       "while True:\n    pass\n")
RUN = "import sys; from hil.cli import main; sys.exit(main(sys.argv[1:]))"
DROP_FIFO = ("setpriv", "--inh-caps=-sys_nice", "--bounding-set=-sys_nice")
"""Prefix that runs a command without CAP_SYS_NICE (root keeps its uid, loses FIFO)."""
GOAL_OTHER_P99_MS = 5.0


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt  # SIGTERM/SIGHUP: stop the run and the hogs (finally blocks)


def start_hogs(n: int) -> list[subprocess.Popen]:
    """``n`` busy loops at nice 19 that die with this process (prctl PDEATHSIG)."""
    return [subprocess.Popen([sys.executable, "-c", HOG], preexec_fn=lambda: os.nice(19))
            for _ in range(n)]


def stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait()


def one_run(duration: float, hogs: int, fifo: bool, scenario: str) -> dict[str, Any]:
    """One realtime run of the full stack; its summary plus the load average around it."""
    out = Path(tempfile.mkdtemp(prefix="soak-"))
    cmd = [sys.executable, "-c", RUN, "run", scenario, "--realtime", "--quiet", "--no-plot",
           "--duration", repr(duration), "--set", f"run.settle_s={min(60.0, duration / 4)!r}",
           "--out", str(out), "--json", str(out / "s.json")]
    if not fifo:
        if shutil.which(DROP_FIFO[0]) is None:
            raise SystemExit("--no-fifo/--both need setpriv (util-linux) to drop "
                             "CAP_SYS_NICE")
        cmd = [*DROP_FIFO, *cmd]
    load0 = os.getloadavg()
    procs = start_hogs(hogs)
    run = None
    t0 = time.monotonic()
    try:
        run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        print(f"  run pid {run.pid}, hog pids {[p.pid for p in procs]}", flush=True)
        stdout, stderr = run.communicate(timeout=duration + 600)
    except BaseException:
        if run is not None and run.poll() is None:
            run.send_signal(signal.SIGINT)  # the run stops its children (Ctrl-C path)
            try:
                run.wait(60)
            except subprocess.TimeoutExpired:
                run.kill()
                run.wait()
        raise
    finally:
        stop(procs)
    wall = time.monotonic() - t0
    try:
        s = json.loads((out / "s.json").read_text())
    except (OSError, ValueError):
        s = {"exit_reason": f"no summary (exit {run.returncode}): {stderr[-2000:]}"}
    shutil.rmtree(out, ignore_errors=True)
    s["_bench"] = {"fifo": fifo, "hogs": hogs, "wall_s": wall, "load_before": load0,
                   "load_after": os.getloadavg(), "stderr": stderr.strip().splitlines()[-5:],
                   "returncode": run.returncode}
    return s


def rows(s: dict[str, Any]) -> dict[str, str]:
    """The printed quantities of one run (strings, for the side-by-side table)."""
    def f(v: Any, fmt: str = "{:.3f}") -> str:
        return "n/a" if v is None else fmt.format(v)

    b = s["_bench"]
    total = s.get("deadline_misses")
    host = s.get("deadline_misses_host")
    pt = s.get("plant_timing") or {}
    r = {
        "policy": "SCHED_FIFO" if b["fifo"] else "SCHED_OTHER (CAP_SYS_NICE dropped)",
        "exit": f"{s.get('exit_code')} {s.get('exit_reason')!r}",
        "ticks": f(s.get("ticks"), "{}"),
        "wall s": f(b["wall_s"], "{:.0f}"),
        "deadline misses": f(total, "{}"),
        "  of them host (steal)": f(host, "{}"),
        "  of them firmware": "n/a" if total is None or host is None else str(total - host),
        "steal in missed ticks ms": f(s.get("steal_in_missed_ms"), "{:.1f}"),
        "host steal whole run ms": f(s.get("host_steal_ms"), "{:.0f}"),
        "clock late p50 ms": f(s.get("lateness_p50_ms")),
        "clock late p99 ms": f(s.get("lateness_p99_ms")),
        "clock late max ms": f(s.get("lateness_max_ms")),
        "gc max ms (any task)": f(s.get("gc_max_ms")),
        "plant misses": f(pt.get("deadline_misses"), "{}"),
        "plant late p99 ms": f(pt.get("lateness_p99_ms")),
        "plant late max ms": f(pt.get("lateness_max_ms")),
        "load avg before/after": f"{b['load_before'][0]:.2f} / {b['load_after'][0]:.2f}",
    }
    for role, t in (s.get("task_timing") or {}).items():
        r[f"task {role} missed/late p99/exec p99"] = (
            f"{t.get('missed')} / {f(t.get('late_p99_ms'))} / {f(t.get('exec_p99_ms'))}")
    return r


def ok(s: dict[str, Any]) -> bool:
    if s.get("exit_code") != 0:
        return False
    if s["_bench"]["fifo"]:
        return s.get("deadline_misses") == 0
    p99 = s.get("lateness_p99_ms")
    return p99 is not None and p99 <= GOAL_OTHER_P99_MS


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="wall seconds per run")
    ap.add_argument("--hogs", type=int, default=2, help="busy-loop processes at nice 19")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--no-fifo", action="store_true", help="SCHED_OTHER only")
    g.add_argument("--both", action="store_true", help="FIFO, then SCHED_OTHER, side by side")
    ap.add_argument("--scenario", default="station-keep")
    ap.add_argument("--json", type=Path, help="write the runs' summaries here")
    a = ap.parse_args()
    if a.duration <= 0 or a.hogs < 0:
        ap.error("--duration must be > 0 and --hogs >= 0")
    signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGHUP, _terminate)
    print(f"bench pid {os.getpid()}; {a.hogs} CPU hogs at nice 19 (shared machine: a nice-0 "
          f"hog would starve the other jobs too); {a.duration:g} s of realtime at 8 Hz, "
          f"full stack, scenario {a.scenario}; {os.cpu_count()} CPUs; load average "
          f"{os.getloadavg()[0]:.2f}", flush=True)
    runs = []
    for fifo in ([True, False] if a.both else [not a.no_fifo]):
        print(f"{'SCHED_FIFO' if fifo else 'SCHED_OTHER'} run ...", flush=True)
        runs.append(one_run(a.duration, a.hogs, fifo, a.scenario))
    table = [rows(s) for s in runs]
    keys = list(dict.fromkeys(k for t in table for k in t))
    width = max(len(k) for k in keys)
    for k in keys:
        print(f"  {k:{width}s}  " + "  ".join(f"{t.get(k, ''):>36s}" for t in table))
    for s in runs:
        for note in s.get("realtime_notes") or []:
            print(f"  note ({'FIFO' if s['_bench']['fifo'] else 'OTHER'}): {note}")
        if s.get("exit_code") != 0:
            print("  stderr tail:", *s["_bench"]["stderr"], sep="\n    ")
    verdict = [ok(s) for s in runs]
    print(f"goals: FIFO 0 misses, SCHED_OTHER clock p99 <= {GOAL_OTHER_P99_MS} ms: "
          + ", ".join("OK" if v else "MISS" for v in verdict))
    if a.json:
        a.json.write_text(json.dumps(runs, indent=1, default=str))
    return 0 if all(verdict) else 1


if __name__ == "__main__":
    sys.exit(main())
