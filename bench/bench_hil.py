"""Lockstep full HIL stack vs the in-process study, same scenario, same run; where the time
per tick goes.

    python bench/bench_hil.py [--duration S] [--scenario NAME]
                              [--processes firmware|computer|task|both]
                              [--cpu-hold on|off|both] [--runs N]

Runs ``phoenix-hil run --lockstep`` (plant process, device bridge on ptys, executive with
every Phoenix task and the MCAP logger, CAN over Zenoh) for S seconds of vehicle time
(default 300 s = 2400 ticks; the 1 h figure is extrapolated linearly from the ticking
phase, start-up excluded and reported apart), then the in-process ``sim`` of the same
scenario and duration (ideal and motor propulsion), and prints the ratios and the
breakdown per tick:

* runner phases (measured in the runner): plant step request -> its reply (Zenoh query +
  the plant's CAN barrier, step, truth out and reply), device bridge until its bytes line
  (the truth's way to the bridge + emulators + pty writes + pipe), executive tick (every
  writer's stage; the logger's snapshot overlaps what follows), runner bookkeeping;
* inside those: the plant's own compute (PlantCore.advance + truth + wire encoding, timed
  here in process), hence the Zenoh/transport share of the step; per task the execution
  time p50 from the executive's stats (serial = the sensor tasks, EKF = the dcc task,
  CAN = the motor task, logger), and one SurgeEKF step timed in process;
* CPU per tick of every process (user + system, all threads, from /proc while the run
  ticks): on a 2-core machine the sum over the processes, halved, bounds the wall time
  per tick from below whatever the hand-overs, hence the best speed-up the plumbing could
  reach as it stands (printed as "CPU bound").
``--processes both`` (the default) runs the HIL stack twice, alternating, with
``lockstep_processes`` "computer" (a computer's tasks share one process) and "firmware"
(every task of both computers in one process, the default; "task": a process per task),
prints both breakdowns and their ratio, and checks that both give the same commands digest
and the same log bytes.
``--cpu-hold both`` instead runs the chosen layout alternately without and with the
runner's hold on the CPUs' wake-up latency (firmware_sim.rt.CpuLatencyHold, on by default;
it needs write access to /dev/cpu_dma_latency, and the report says when it was refused).
``--runs N`` runs each variant N times (alternating with a 'both') and ends with each
variant's speed-ups, their median and range, and each run's wall time per CPU time
(:func:`wall_per_cpu`). Each CPU of this machine runs Python at one of two speeds and
switches between them within seconds to minutes, on its own (a pass of 1e6 pure-Python
additions, pinned to one CPU, took 21-28 ms or 42-55 ms, with nothing else running), and
a run's speed-up follows: take the median of several, and compare two trees by their
wall/CPU, which the host's speed moves far less.
Goal (issue 13): >= 50x real time, 100x (1.25 ms per tick; 1 h in 36 s) the aim.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import sys
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

from profile_hil import cpu_s  # bench/ is the script's directory


class CpuSampler(threading.Thread):
    """CPU seconds of every process of a run, from the moment its ``pids.json`` appears
    (the ticking phase) to each process's last reading before it exits."""

    def __init__(self, out: Path) -> None:
        super().__init__(daemon=True)
        self.out, self.stop = out, threading.Event()
        self.first: dict[str, float] = {}
        self.last: dict[str, float] = {}

    def run(self) -> None:
        path = self.out / "pids.json"
        while not path.exists() and not self.stop.is_set():
            time.sleep(0.05)
        if self.stop.is_set():
            return
        time.sleep(0.05)
        info = json.loads(path.read_text())
        procs = {"runner": info["runner"], "plant": info["plant"], "bridge": info["bridge"],
                 **{r: p for r, p in info["executive"].items() if r != "spawner"}}
        procs = {r: p for r, p in procs.items() if p is not None}
        while not self.stop.is_set():
            for r, p in procs.items():
                c = cpu_s(p) if p != os.getpid() else sum(os.times()[:2])
                if c is not None:
                    self.first.setdefault(r, c)
                    self.last[r] = c
            time.sleep(0.2)

    def per_tick_ms(self, ticks: int) -> dict[str, float]:
        return {r: 1e3 * (self.last[r] - self.first[r]) / max(ticks, 1) for r in self.first}


def plant_compute_ms(s, n: int = 400) -> float:
    from drivers import plant_link as wire
    from hil.world import world_from_scenario
    from plant.server import PlantCore

    core = PlantCore(world_from_scenario(s), 1.0 / s.run.control_rate_hz, s.run.plant_substeps)
    t = time.perf_counter()
    for _ in range(n):
        core.advance([5.0, 5.0])
        wire.encode("truth", core.truth())
    return (time.perf_counter() - t) / n * 1e3


def ekf_step_ms(s, n: int = 400) -> float:
    from firmware_sim.tasks.dcc import DccTask
    from hil.firmware_params import dcc_params

    task = DccTask(**dcc_params(s))
    t = time.perf_counter()
    for k in range(n):
        task.ekf.step(0.0, {"x": 0.0, "u_r": -0.1} if k % 4 else {"x": 0.0, "u_g": 0.0})
    return (time.perf_counter() - t) / n * 1e3


def overrides(a: argparse.Namespace) -> dict:
    """The scenario keys the bench sets: its duration (and a settling time within it)."""
    return {"run.duration_s": a.duration, "run.settle_s": min(60.0, a.duration / 4)}


def hil_run(a: argparse.Namespace, processes: str, hold: bool) -> dict:
    """One lockstep HIL run with ``lockstep_processes`` = ``processes`` and the CPU
    wake-up latency held (``hold``) or not: its summary plus wall times, log size and
    digest, and the CPU per tick of every process."""
    from hil.runner import RunConfig, run

    cfg = RunConfig(scenario=a.scenario, overrides=overrides(a), lockstep_processes=processes,
                    cpu_latency_hold=hold)
    with tempfile.TemporaryDirectory() as out:
        cfg.out_dir, cfg.plot = Path(out), False
        sampler = CpuSampler(Path(out))
        sampler.start()
        t0 = time.perf_counter()
        try:
            hil = run(cfg)
        finally:
            sampler.stop.set()
            sampler.join()
        hil["total_s"] = time.perf_counter() - t0
        hil["log_mb"] = (Path(out) / "run.mcap").stat().st_size / 1e6
        hil["log_sha"] = hashlib.sha256((Path(out) / "run.mcap").read_bytes()).hexdigest()
    hil["cpu"] = sampler.per_tick_ms(hil["ticks"])
    hil["processes"], hil["hold"] = processes, hold
    hil["variant"] = f"{processes}, CPU hold {'on' if hold else 'off'}"
    return hil


def cpu_per_tick_ms(hil: dict) -> float:
    """CPU per tick (ms, user + system, all threads) summed over the run's processes."""
    return sum(hil["cpu"].values())


def wall_per_cpu(hil: dict) -> float:
    """Wall time per tick over the CPU time per tick of every process: how well the
    plumbing overlaps and hands over, whatever the host's speed (a host running Python at
    half speed doubles both). 1/cores would be every core busy all the time; NaN when no
    CPU was sampled (a run too short for the sampler)."""
    cpu = cpu_per_tick_ms(hil)
    return hil["wall_s"] / max(hil["ticks"], 1) * 1e3 / cpu if cpu > 0 else float("nan")


LAYOUTS = {"firmware": "every task of both computers in one process",
           "computer": "a computer's tasks share a process", "task": "a process per task"}
"""The ``lockstep_processes`` layouts, as the report names them."""
BOTH = ("computer", "firmware")
"""What ``--processes both`` compares: the layout before issue 13's firmware process, and it."""


def report(hil: dict, s, sims: dict, a: argparse.Namespace) -> None:
    """The breakdown of one run (see the module docstring)."""
    ticks = hil["ticks"]
    wall = hil["wall_s"]
    print(f"== lockstep_processes = {hil['processes']!r} ({LAYOUTS[hil['processes']]}), "
          f"CPU wake-up latency {'held at 0 us' if hil['hold'] else 'not held'}")
    if hil["hold"] and not hil["cpu_latency_held"]:
        print("  (" + next(n for n in hil["realtime_notes"] if n.startswith("CPU wake-up"))
              + ")")
    shared = hil["processes"] != "task"  # the sensor tasks run one after the other
    print(f"determinism: commands digest {hil['commands_digest'][:16]}, log sha256 "
          f"{hil['log_sha'][:16]} (one seed: both the same every run)")
    per_tick = wall / ticks * 1e3
    hour = 3600.0 * s.run.control_rate_hz * per_tick / 1e3
    print(f"scenario {s.name}, {a.duration:g} s of vehicle time = {ticks} ticks at "
          f"{s.run.control_rate_hz:g} Hz")
    print(f"HIL lockstep: ticking {wall:.2f} s ({per_tick:.2f} ms/tick, "
          f"{hil['speedup']:.1f}x real time), start-up {hil['startup_s']:.1f} s, "
          f"total {hil['total_s']:.1f} s, log {hil['log_mb']:.1f} MB")
    print(f"  extrapolated 1 h of vehicle time: {hour:.0f} s ticking "
          f"({3600 / hour:.1f}x real time; goal >= 100x, i.e. <= 36 s)")
    for prop, (t, res) in sims.items():
        print(f"in-process sim ({prop} propulsion): {t:.2f} s ({a.duration / t:.0f}x real "
              f"time); HIL / sim wall = {wall / t:.1f}")
        print(f"  position std: HIL {hil['position_std_m']:.4f} m, sim {res['position_std_m']:.4f}"
              f" m ({100 * (hil['position_std_m'] / res['position_std_m'] - 1):+.1f} %)")
    ph = hil["phases_ms_per_tick"]
    pc = plant_compute_ms(s)
    print("time per tick (ms):")
    print(f"  plant step request->reply {ph['plant_step']:.3f}  (plant compute {pc:.3f}, "
          f"Zenoh query + CAN barrier + truth out {ph['plant_step'] - pc:.3f})")
    print(f"  device bridge after the reply (emulators, pty writes, pipe) {ph['bridge']:.3f}")
    print(f"  executive tick, all stages {ph['executive']:.3f}")
    print(f"  runner bookkeeping (the CAN frame count, progress) {ph['runner']:.3f}")
    tt = hil["task_timing"]
    sensors = ("dvl", "adv", "compass", "aux")
    serial = sum(tt[r]["exec_p50_ms"] for r in sensors)
    print("  inside the executive (exec p50 per task, ms; stages run in sequence, the 4 "
          "sensor tasks " + ("one after the other" if shared else "in parallel") + "):")
    print(f"    serial tasks (sum of 4) {serial:.3f}: " + ", ".join(
        f"{r} {tt[r]['exec_p50_ms']:.3f}" for r in sensors))
    print(f"    navigation {tt['navigation']['exec_p50_ms']:.3f}, safety "
          f"{tt['safety']['exec_p50_ms']:.3f}, dcc (EKF + SMC + bus) "
          f"{tt['dcc']['exec_p50_ms']:.3f} (one SurgeEKF step in process "
          f"{ekf_step_ms(s):.3f}), motor (map + CAN send + status wait) "
          f"{tt['motor']['exec_p50_ms']:.3f}, logger {tt['logger']['exec_p50_ms']:.3f}")
    clock = tt["clock"]["exec_p50_ms"]
    first = serial if shared else max(tt[r]["exec_p50_ms"] for r in sensors)
    nav_safety = (sum if shared else max)(tt[r]["exec_p50_ms"] for r in ("navigation", "safety"))
    # the tick is done for the runner once the writers are: the logger's snapshot overlaps
    work = first + nav_safety + sum(tt[r]["exec_p50_ms"] for r in ("dcc", "motor"))
    print(f"    clock's tick (release -> every writer done) p50 {clock:.3f}; between the runs "
          f"(hand-overs, wake-ups, stats) ~{clock - work:.3f}")
    print("  (bus reads/writes are inside each task's exec time; see bench_executive.py)")
    ps = hil.get("plant_steps", {})
    print(f"  plant steps served {ps.get('steps_served')}, of which waited for command "
          f"frames still in flight {ps.get('steps_waited_for_frames')}")
    cpu = hil["cpu"]
    total = cpu_per_tick_ms(hil)
    cores = os.cpu_count() or 1
    print(f"CPU per tick (ms, user+system, all threads): total {total:.2f} = " + ", ".join(
        f"{r} {v:.2f}" for r, v in sorted(cpu.items(), key=lambda kv: -kv[1])))
    bound = total / cores
    print(f"  CPU bound on {cores} cores: >= {bound:.2f} ms/tick, i.e. <= "
          f"{1e3 / s.run.control_rate_hz / bound:.0f}x real time if every core ran this "
          f"run alone and nothing waited (100x needs a total <= {1.25 * cores:.1f} ms)")
    print(f"  load average during the run: {os.getloadavg()[0]:.1f} on {cores} cores")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--duration", type=float, default=300.0, help="vehicle seconds (300)")
    p.add_argument("--scenario", default="station-keep")
    p.add_argument("--processes", choices=(*LAYOUTS, "both"), default="both",
                   help="lockstep_processes of the HIL run: every task in one process "
                   "(firmware), a computer's tasks share one (computer), a process per task "
                   "(task), or computer and firmware side by side (both, the default)")
    p.add_argument("--cpu-hold", choices=("on", "off", "both"), default="on",
                   help="hold the CPUs' wake-up latency at 0 us for the run (on, the "
                   "runner's default: firmware_sim.rt.CpuLatencyHold), leave the host's idle "
                   "policy (off), or off and on side by side (both)")
    p.add_argument("--runs", "--pairs", type=int, default=1, metavar="N",
                   help="runs of each variant, alternating with a 'both' (default 1); the "
                   "report ends with their speed-ups, median and range")
    a = p.parse_args()
    if a.runs < 1:
        p.error(f"--runs: must be >= 1, got {a.runs}")
    if a.processes == "both" and a.cpu_hold == "both":
        p.error("compare one thing at a time: --processes both or --cpu-hold both")
    from hil import study
    from hil.runner import RunConfig, load_scenario

    s = load_scenario(RunConfig(scenario=a.scenario, overrides=overrides(a)))
    holds = {"on": (True,), "off": (False,), "both": (False, True)}[a.cpu_hold]
    modes = [(m, h) for m in (BOTH if a.processes == "both" else (a.processes,))
             for h in holds]
    runs = [hil_run(a, m, h) for _ in range(a.runs) for m, h in modes]
    for hil in runs:
        if hil["exit_code"]:
            print(f"HIL run ({hil['variant']}) failed: {hil['exit_reason']}")
            return 1
    sims = {}
    for prop in ("ideal", "motor"):
        sp = replace(s, vehicle=replace(s.vehicle, propulsion=prop))
        t = time.perf_counter()
        res = study.run_summary(sp, study.simulate(sp))
        sims[prop] = (time.perf_counter() - t, res)
    for hil in runs[-len(modes):]:
        report(hil, s, sims, a)
    by = {m: [h for h in runs if (h["processes"], h["hold"]) == m] for m in modes}
    if len(runs) > 1:
        print("== every run (" + ("alternating, " if len(modes) == 2 else "")
              + "this machine, this load):")
        for mine in by.values():
            speed = [h["speedup"] for h in mine]
            print(f"  {mine[0]['variant']:24s}: "
                  + ", ".join(f"{x:.1f}x" for x in speed)
                  + f"; median {statistics.median(speed):.1f}x ({min(speed):.1f}-"
                  f"{max(speed):.1f}); CPU per tick "
                  + ", ".join(f"{cpu_per_tick_ms(h):.2f}" for h in mine) + " ms; wall/CPU "
                  + ", ".join(f"{wall_per_cpu(h):.2f}" for h in mine))
        if len(modes) == 2:
            old, new = by.values()
            ratio = sum(h["speedup"] for h in new) / sum(h["speedup"] for h in old)
            print(f"  ({new[0]['variant']}) / ({old[0]['variant']}) speed-up: {ratio:.2f}")
        same = {(h["commands_digest"], h["log_sha"]) for h in runs}
        print("  commands digest and log sha256 "
              + ("identical in every run" if len(same) == 1 else f"DIFFER: {sorted(same)}"))
        if len(same) != 1:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
