"""The full HIL stack: plant process, device bridge, executive - started, run, stopped.

One run, one room per job: :class:`hil.stack.Stack` starts, links and stops the processes
(:mod:`hil.children`: one child process), :class:`hil.ticks.TickLoop` steps the lockstep
protocol or the realtime loop, :mod:`hil.summary` collects the series and writes the
summary; the scenario's firmware parameters come from :mod:`hil.firmware_params`, the
fault plan's routes from :mod:`hil.fault_routes`. :class:`HilRun` puts them together.

Processes and links (all on loopback unless ``plant`` names another host)::

    plant (phoenix-hil plant)  --truth-->  device bridge (hil.device_bridge) --ptys-->
        ^       Zenoh tcp/127.0.0.1:P                                      sensor tasks
        |                                                                  (mission side)
        +-- CAN over Zenoh (MOTOR_CMD_*, THRUSTER_CMD, MOTOR_STATUS_*) <-- motor task
                                                                           (execution side)
    runner (this module, the executive's supervisor) <-> plant: steps (lockstep), truth

Start order: the plant (``phoenix-hil plant --lockstep|--realtime --listen
tcp/127.0.0.1:P``; or an external ``--plant ENDPOINT``, connected to first and refused
within 2 s if no liveliness token answers) and the device bridge are spawned together;
the runner fits the DCC's AR model meanwhile; the bridge prints its pty paths at once
(``ports``) and serves the instruments' command dialogue, then ``ready`` once linked to
the plant. Lockstep: the executive boots in parallel (every task reports ready: the sensor
tasks have configured their instruments through the ptys, the motor task sees the plant's
motor node on the CAN channel) while the plant builds its sea; realtime: the executive
starts only after plant and bridge are linked, since its clock ticks from then on. Stop
order (end, Ctrl-C, SIGTERM, any fault): executive (the motor task commands 0 V on CAN
first), device bridge, Zenoh sessions, plant (SIGINT; it writes its summary). Every child
is reaped; ptys close with the bridge; shared memory with the executive. ``DIR/pids.json``
lists every process, pty, the bus prefix and the endpoint of the run.

LOCKSTEP PROTOCOL (one control period T = 1/run.control_rate_hz, tick k at t_k = k T):

1. ``k >= 1``: the runner asks the plant for step k (:meth:`PlantClient.step`, wire
   ``step_request`` with ``command_frames`` = the cumulative number of CAN command frames
   that had left the motor task's CAN fault layer by tick k-1). The plant waits until its
   CAN node has received that many command frames, whatever their content (so a frame
   still in flight is never skipped, and a lost or bit-flipped one never blocks the
   step), integrates [t_{k-1}, t_k] with the newest command,
   publishes truth (step k), sends MOTOR_STATUS frames, and replies. A lost, duplicated
   or late step is refused by number (StepError), never absorbed.
2. The runner sends ``tick k`` to the bridge (pipe; sent just after the step request of
   1., long before the truth arrives), then records tick k-1's commands (4.) while the
   plant and the bridge work; the bridge takes the truth of step k (published by the
   plant before its reply), polls every emulator at t_k, answers
   ``bytes k n_dvl n_adv n_tcm2 n_depth n_leak n_battery`` and then writes the bytes to
   the ptys unpaced (the sensor tasks read the announced counts blocking).
3. The runner writes those counts to the bus field ``link_expect`` (stamped tick k) and
   releases executive tick k (:meth:`Executive.step`; while the tick runs it checks the
   plant's reply to step k and records the truth of step k). The sensor tasks read exactly
   those counts (blocking, timeout), decode, write; navigation and the DCC run; the motor
   task waits for the status frames echoing command k-1, maps rpm -> volts and sends the
   CAN pair (with the heading hold also THRUSTER_CMD) with counter k mod 256 (bus
   ``motor_cmd_seq``; frames out so far: ``can_cmd_frames``); the logger takes the tick's
   snapshot (and encodes it while the next tick runs).
4. The runner reads ``can_cmd_frames`` (the next step's barrier), and the commanded rpm
   for tick k once step k+1 is asked for (nothing writes the bus until executive tick
   k+1). Nothing depends on the wall clock: one seed -> the same bytes, commands and
   summary every run.

FAULTS: one :class:`hil.faults.FaultPlan` per run - the scenario TOML's ``[[faults]]``
tables, then ``RunConfig.faults`` (``--fault`` strings) - routed by target
(:func:`hil.fault_routes.route_faults`): the plant applies the physical kinds (it reads the
same TOML and strings through the same :func:`hil.faults.load_scenario`), the device bridge
the device and plant-link kinds (the plan handed over as ``--fault`` strings,
:func:`hil.fault_routes.fault_arg`), each
executive task its ``task.<name>`` faults (TaskSpec.faults, firmware_sim.task_faults) and
the motor task the ``can`` faults (its FaultyBus); the summary's ``faults`` lists them all.

REALTIME: the plant paces itself to the wall clock (absolute deadlines), the emulators pace
their bytes at the baud rate (DeviceRunner threads), the sensor tasks read non-blocking
whatever arrived, the executive's clock ticks at wall 8 Hz (SCHED_FIFO where permitted),
the motor task sends each tick and the plant applies the newest command. Statistics are
taken from the first executive tick on (the plant is stepping from its own start).

Agreement with the in-process study (``phoenix-hil sim``, same scenario and seed: same sea,
other noise draws) - the differences that remain, by design:

* navigation: dead reckoning of the DVL (firmware_sim.tasks.navigation) instead of truth
  plus 1 cm white noise: a random-walk navigation error (~1.5 mm per DVL ping);
* propulsion: the flown voltage chain (cubic map -> 24 V drive -> motor lag, tau 0.2 s,
  per-shaft friction) instead of shafts that follow the command instantly;
* quantisation: PD0 velocity 1 mm/s, ADV velocity by range (0.1 mm/s at +/-50 cm/s),
  CAN voltage 1 mV, TCM2 heading 0.1 deg;
* timing: a sensor sample carries the truth of the tick at which it is delivered (the study
  interpolates to the sample instant between ticks); the ADV/DVL/TCM2 emulators draw their
  own noise (the study's noise model is the same formula, another generator);
* the plant evaluates the waves exactly at the RK4 stages at the hull's position (the study
  interpolates a Hermite grid at the fixed scenario point).
"""

from __future__ import annotations

import json
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from firmware_sim.rt import CpuLatencyHold, GcWatch, fifo_privilege_hint, freeze_heap
from hil.fault_routes import route_faults
from hil.scenario import Scenario
from hil.stack import EXEC_CLOCK_PRIORITY, Stack
from hil.summary import Series, study_result, summary
from hil.ticks import TickLoop

MODES = ("lockstep", "realtime")


@dataclass
class RunConfig:
    """What ``phoenix-hil run`` was asked for.

    ``scenario``: name or path (None: default); ``overrides``: dotted scenario keys (as
    ``--set``); ``mode``; ``out_dir``: where the MCAP log, plot and JSON go (None: no
    files); ``plant``: external plant endpoint (None: start one on a free loopback port);
    ``status``: live progress line on stderr (hil.progress: a bar on a terminal, a line
    every 10 % on a pipe); ``python``: interpreter for the children;
    ``faults``: ``--fault`` specs (hil.faults syntax), added after the scenario TOML's
    ``[[faults]]`` tables - one :class:`hil.faults.FaultPlan` (:func:`load_run`) routed by
    target (:func:`hil.fault_routes.route_faults`): physical kinds to the plant this run
    starts, device kinds to the device bridge, ``task.<name>`` to that executive task
    (applied by the task itself, firmware_sim.task_faults), ``can`` to the motor task's CAN
    bus.
    ``override_at_s``: sim time (s) from which the runner - the operator - sets the safety
    task's drive-home override (bus field ``safety_override`` True; None: never).
    ``gc_freeze``: the executive's processes and the runner freeze their heaps after
    start-up (firmware_sim.rt.freeze_heap); False only to measure the stalls it prevents
    (bench/bench_gc.py).
    ``cpu_latency_hold``: the runner holds the CPUs' wake-up latency at 0 us for the run
    (:class:`firmware_sim.rt.CpuLatencyHold`: idle CPUs poll instead of halting, so the
    process woken next on the tick's path does not start cold; where the kernel refuses,
    the run goes on without it, the summary's ``cpu_latency_held`` is false and its
    ``realtime_notes`` say why and how to grant it); False: the host's own idle
    policy (bench/bench_hil.py ``--cpu-hold both`` compares the two).
    ``lockstep_processes``: "firmware" (lockstep: every task in one process, the logger
    apart), "computer" (a computer's tasks share one process) or "task" (a process per
    task); the values are the same (firmware_sim.computers), the speed is not
    (bench/bench_hil.py compares them).
    ``can``: the python-can bus of the motor task and of the plant this run starts
    (``can.Bus`` keywords, :func:`drivers.motor_can.parse_can_spec`; None: CAN over Zenoh
    on the plant's can/motor key). ``serial``: line name -> pyserial URL of a real
    instrument the sensor task reads instead of the bridge's emulator (realtime only).
    ``mission``: a :class:`hil.mission.Mission` the firmware flies (its mission manager,
    dead reckoning and sliding-mode autopilots, hil.heading_hold.mission_params); the
    summary gets a ``mission`` section (hil.mission_report) and DIR/track.png.
    """

    scenario: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    mode: str = "lockstep"
    out_dir: Path | None = None
    plant: str | None = None
    vehicle: str = "phoenix"
    status: bool = False
    plot: bool = True
    python: str = sys.executable
    plant_timeout_s: float = 2.0
    faults: tuple[str, ...] = ()
    step_timeout_s: float = 3.0
    override_at_s: float | None = None
    gc_freeze: bool = True
    cpu_latency_hold: bool = True
    lockstep_processes: str = "firmware"
    can: dict[str, Any] | None = None
    serial: dict[str, str] = field(default_factory=dict)
    mission: Any = None


def load_run(cfg: RunConfig):
    """(Scenario, FaultPlan) of the run: the scenario (its ``[[faults]]`` tables taken out)
    with the overrides, and its faults followed by ``cfg.faults`` (numbered in that order,
    as the plant process numbers them). ValueError naming a bad scenario or fault."""
    from hil.faults import load_scenario as load_with_faults

    return load_with_faults(cfg.scenario, dict(cfg.overrides), cli=tuple(cfg.faults))


def load_scenario(cfg: RunConfig) -> Scenario:
    """The run's scenario (see :func:`load_run`)."""
    return load_run(cfg)[0]


class HilRun:
    """One run of the stack (see module docstring). ``run()`` returns the summary dict."""

    def __init__(self, cfg: RunConfig) -> None:
        if cfg.mode not in MODES:
            raise ValueError(f"mode: {cfg.mode!r} is not one of {MODES}")
        self.cfg = cfg
        self.gc_watch = GcWatch()  # the runner's own collections, installed once started
        self.s, self.fault_plan = load_run(cfg)
        self.routes = route_faults(self.fault_plan)
        if cfg.serial and cfg.mode != "realtime":
            raise ValueError(f"--serial {sorted(cfg.serial)[0]}: a real instrument works in "
                             f"realtime only (lockstep reads exactly the bytes the device "
                             f"bridge reports writing); add --realtime")
        if self.routes.plant and cfg.plant:
            raise ValueError(f"faults: an external plant (--plant) takes its own --fault "
                             f"({self.routes.plant[0].label()})")
        self.stack = Stack(cfg, self.s, self.routes)
        self.stack.check_executive_faults()
        self.series = Series()
        self.loop = TickLoop(cfg, self.s, self.routes, self.stack, self.series)
        self.exit_reason = "end of run"
        self.fault = False
        self.t_end = 0.0
        self.cpu_latency_held: bool | None = None
        """Whether the kernel took the run's CPU wake-up latency hold (None: not asked)."""

    def _on_signal(self, signum: int, frame: object) -> None:
        self.loop.signal = signal.Signals(signum).name

    def run(self) -> dict[str, Any]:
        """Start the stack, run every tick, stop it (whatever happened); the summary."""
        from hil.progress import Progress

        old = {sg: signal.signal(sg, self._on_signal) for sg in (signal.SIGINT, signal.SIGTERM)}
        if self.cfg.mode == "realtime":
            self._say_privilege()
        if self.cfg.status:
            self.loop.progress = Progress(self.s.run.duration_s,
                                          f"{self.cfg.mode} {self.s.name}")
        progress = self.loop.progress
        hold = CpuLatencyHold() if self.cfg.cpu_latency_hold else None
        if hold is not None:
            self.cpu_latency_held = hold.held
            self.stack.rt_notes.append(hold.note)
        try:
            try:
                self.stack.start()
                if self.cfg.gc_freeze:
                    freeze_heap()  # start-up is over: a full collection would walk it
                self.gc_watch.install()
                if progress is not None:
                    progress.start()
                self.loop.run()
                if self.loop.exit_reason:  # a signal stopped the ticks
                    self.exit_reason = self.loop.exit_reason
            except Exception as exc:
                self.fault = True
                self.exit_reason = f"{type(exc).__name__}: {exc}"
            finally:
                self.t_end = time.monotonic()
                self.gc_watch.remove()
                self.stack.stop(self.exit_reason, self.fault)
        finally:
            if hold is not None:
                hold.release()
            for sg, h in old.items():
                signal.signal(sg, h)
            if progress is not None:
                progress.close()
        return self.summary()

    def _say_privilege(self) -> None:
        """A realtime run says at start-up which real-time privilege it lacks, and how to
        grant it without root (the run goes on under SCHED_OTHER)."""
        hint = fifo_privilege_hint(EXEC_CLOCK_PRIORITY)
        if hint:
            note = f"realtime without SCHED_FIFO: {hint}"
            self.stack.rt_notes.append(note)
            print(f"phoenix-hil: {note}", file=sys.stderr, flush=True)

    def result(self):
        """The run as a :class:`hil.study.StudyResult` (:func:`hil.summary.study_result`)."""
        return study_result(self.s, self.series, self.cfg.mode)

    def summary(self) -> dict[str, Any]:
        """The run's JSON summary (:func:`hil.summary.summary`)."""
        return summary(self)


def run(cfg: RunConfig, hil_run: HilRun | None = None) -> dict[str, Any]:
    """Run the stack once (``hil_run``: an already configured :class:`HilRun` of ``cfg``);
    write the JSON summary, plot and log into ``cfg.out_dir``."""
    r = hil_run or HilRun(cfg)
    summary = r.run()
    if cfg.out_dir:
        out = Path(cfg.out_dir)
        out.mkdir(parents=True, exist_ok=True)
        res = r.result()
        if cfg.plot and res is not None and res.t.size >= 2:
            from hil import plots

            plots.plot_run(res, out / "run.png", title=f"HIL {cfg.mode}: {r.s.name}")
            summary["plot"] = str(out / "run.png")
        if cfg.plot and cfg.mission is not None:
            from hil.mission_report import plot_track, run_track

            ref, t, x, y, xn, yn = run_track(r)
            if t.size >= 2:
                summary["track_plot"] = str(plot_track(
                    cfg.mission, ref, x, y, xn, yn, out / "track.png",
                    f"HIL {cfg.mode}: {cfg.mission.name} ({r.s.name})"))
        (out / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True,
                                                     default=str))
    return summary

