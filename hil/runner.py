"""The full HIL stack: plant process, device bridge, executive - started, run, stopped.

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
2. The runner sends ``tick k`` to the bridge (pipe; sent just before the step request of
   1., so the bridge is already waiting when the truth arrives); the bridge takes the
   truth of step k (published by the plant before its reply), polls every emulator at
   t_k, writes the bytes to the ptys unpaced and answers
   ``bytes k n_dvl n_adv n_tcm2 n_depth n_leak n_battery``.
3. The runner writes those counts to the bus field ``link_expect`` (stamped tick k) and
   releases executive tick k (:meth:`Executive.step`). The sensor tasks read exactly
   those counts (blocking, timeout), decode, write; navigation and the DCC run; the motor
   task waits for the status frames echoing command k-1, maps rpm -> volts and sends the
   CAN pair (with the heading hold also THRUSTER_CMD) with counter k mod 256 (bus
   ``motor_cmd_seq``; frames out so far: ``can_cmd_frames``); the logger takes the tick's
   snapshot (and encodes it while the next tick runs).
4. The runner reads ``can_cmd_frames`` and the commanded rpm for tick k, and the truth of
   step k for the metrics. Nothing depends on the wall clock: one seed -> the same bytes,
   commands and summary every run.

FAULTS: one :class:`hil.faults.FaultPlan` per run - the scenario TOML's ``[[faults]]``
tables, then ``RunConfig.faults`` (``--fault`` strings) - routed by target
(:func:`route_faults`): the plant applies the physical kinds (it reads the same TOML and
strings through the same :func:`hil.faults.load_scenario`), the device bridge the device and
plant-link kinds (the plan handed over as ``--fault`` strings, :func:`fault_arg`), each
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
import math
import os
import select
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import posix_ipc

from drivers.zenoh_config import lease_for
from firmware_sim.rt import GcWatch, fifo_privilege_hint, freeze_heap, load_scaled
from firmware_sim.tasks.serial_sensor import LINK_NAMES
from hil.scenario import Scenario, firmware_model_params

_PLANT_CHILD = ("import signal, sys; from firmware_sim import rt; "
                "rt.die_with_parent(signal.SIGTERM); from hil.cli import main; "
                "sys.exit(main(sys.argv[1:]))")
MODES = ("lockstep", "realtime")
SIM_KEYS = ("position_std_m", "position_mean_m", "position_rms_error_m",
            "ground_velocity_std_mps", "fluid_velocity_std_mps", "drr", "rpm_std_norm",
            "rpm_max_abs", "pct_time_saturated")
STARTUP_TIMEOUT_S = 60.0
EXEC_CLOCK_PRIORITY, EXEC_TASK_PRIORITY = 80, 60  # SCHED_FIFO, realtime runs (where permitted)
DCC_TASK = "firmware_sim.tasks.dcc:DccTask"
OPEN_LOOP_TASK = "firmware_sim.tasks.open_loop:OpenLoopTask"


def boost(pid: int, priority: int, what: str) -> str:
    """SCHED_FIFO ``priority`` for every thread of process ``pid`` (realtime runs; Zenoh's
    threads too: they hold the GIL in their callbacks, firmware_sim.rt.boost_threads);
    returns a note (what was set, or why not: not root / no CAP_SYS_NICE)."""
    from firmware_sim.rt import boost_threads

    try:
        n = boost_threads(priority, pid)
    except (PermissionError, OSError) as exc:
        return f"{what}: SCHED_FIFO not set ({exc}); SCHED_OTHER"
    return f"{what}: SCHED_FIFO {priority} on {n} threads"


class HilError(RuntimeError):
    """The stack could not start or broke down; the message names the part."""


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
    target (:func:`route_faults`): physical kinds to the plant this run starts, device
    kinds to the device bridge, ``task.<name>`` to that executive task (applied by the task
    itself, firmware_sim.task_faults), ``can`` to the motor task's CAN bus.
    ``override_at_s``: sim time (s) from which the runner - the operator - sets the safety
    task's drive-home override (bus field ``safety_override`` True; None: never).
    ``gc_freeze``: the executive's processes and the runner freeze their heaps after
    start-up (firmware_sim.rt.freeze_heap); False only to measure the stalls it prevents
    (bench/bench_gc.py).
    ``can``: the python-can bus of the motor task and of the plant this run starts
    (``can.Bus`` keywords, :func:`drivers.motor_can.parse_can_spec`; None: CAN over Zenoh
    on the plant's can/motor key). ``serial``: line name -> pyserial URL of a real
    instrument the sensor task reads instead of the bridge's emulator (realtime only).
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
    can: dict[str, Any] | None = None
    serial: dict[str, str] = field(default_factory=dict)


def load_run(cfg: RunConfig):
    """(Scenario, FaultPlan) of the run: the scenario (its ``[[faults]]`` tables taken out)
    with the overrides, and its faults followed by ``cfg.faults`` (numbered in that order,
    as the plant process numbers them). ValueError naming a bad scenario or fault."""
    from hil.faults import load_scenario as load_with_faults

    return load_with_faults(cfg.scenario, dict(cfg.overrides), cli=tuple(cfg.faults))


def load_scenario(cfg: RunConfig) -> Scenario:
    """The run's scenario (see :func:`load_run`)."""
    return load_run(cfg)[0]


def fault_arg(f: Any) -> str:
    """A FaultSpec as a ``--fault KIND:key=value,...`` string (hil.faults.parse_cli reads it
    back to the same spec): how the run's whole plan reaches the device bridge."""
    items = [f"target={f.target}", f"start_s={f.start_s!r}"]
    if f.duration_s is not None:
        items.append(f"duration_s={f.duration_s!r}")
    items += [f"{k}={_toml(v)}" for k, v in f.params.items()]
    return f"{f.kind}:{','.join(items)}"


@dataclass(frozen=True)
class FaultRoutes:
    """Where each fault of a run goes (:func:`route_faults`): ``plant`` the kinds the plant
    applies, ``bridge`` everything else as ``--fault`` strings (the device bridge applies
    the device kinds and ignores the rest), ``tasks`` the ``task.<name>`` faults,
    ``can`` the ``can`` link's faults (the motor task's FaultyBus), ``operator`` the
    ``comms`` faults (lost_comms: the runner, playing the operator's station over the radio
    modem, cannot reach the vehicle while one is active)."""

    plant: tuple[Any, ...]
    bridge: tuple[str, ...]
    tasks: tuple[Any, ...]
    can: tuple[Any, ...]
    operator: tuple[Any, ...] = ()


def route_faults(fp: Any) -> FaultRoutes:
    """Split a FaultPlan by where it acts (:class:`FaultRoutes`)."""
    from firmware_sim.task_faults import TARGET_PREFIX
    from plant.faults import KINDS as PLANT_KINDS

    faults = tuple(fp)
    return FaultRoutes(
        plant=tuple(f for f in faults if f.kind in PLANT_KINDS),
        bridge=tuple(fault_arg(f) for f in faults if f.kind not in PLANT_KINDS
                     and not f.target.startswith(TARGET_PREFIX)
                     and f.target not in ("can", "comms")),
        tasks=tuple(f for f in faults if f.target.startswith(TARGET_PREFIX)),
        can=tuple(f for f in faults if f.target == "can"),
        operator=tuple(f for f in faults if f.target == "comms"))


def with_faults(config: Any, routes: FaultRoutes, seed: int, mode: str) -> Any:
    """The executive configuration with the run's task and CAN faults: ``task.<name>``
    faults on that TaskSpec (refused, naming the fault: a task that is not configured, e.g.
    the logger without a log; ``slow`` on a serial sensor task in lockstep, whose byte
    contract - exactly this tick's bytes - a skipped run would break for good); ``can``
    faults as the motor task's ``can_faults`` (FaultSpec dicts) with ``fault_seed`` = the
    run seed (its FaultyBus generator). Uses ``dataclasses.replace`` on the config."""
    import inspect

    from firmware_sim.computers import ConfigError, class_path, load_class
    from firmware_sim.tasks.serial_sensor import SerialSensorTask

    specs = {t.name: t for c in config.computers for t in c.tasks}
    for f in routes.tasks:
        name = f.target.split(".", 1)[1]
        spec = specs.get(name)
        if spec is not None and f.kind == "slow" and mode == "lockstep" and issubclass(
                load_class(class_path(spec.cls)), SerialSensorTask):
            raise HilError(f"fault {f.label()}: slow on the serial sensor task {name!r} is "
                           f"not representable in lockstep (it reads exactly each tick's "
                           f"bytes; a skipped run would leave them behind for good); run "
                           f"it in realtime")
    try:
        config = config.with_task_faults(routes.tasks)
    except ConfigError as exc:
        raise HilError(str(exc)) from None
    if routes.can:
        motor = specs.get("motor")
        if motor is None:
            raise HilError("can faults: the executive has no motor task")
        takes = inspect.signature(load_class(class_path(motor.cls))).parameters
        if "can_faults" not in takes:  # a motor task without a CAN fault layer: refused
            raise HilError(f"fault {routes.can[0].label()}: this motor task "
                           f"({class_path(motor.cls)}) takes no can_faults")
        config = config.with_task("motor", params={
            **motor.params, "can_faults": [f.as_dict() for f in routes.can],
            "fault_seed": int(seed)})
    return config


# ------------------------------------------------------------------ firmware parameters


def motor_maps(s: Scenario, step_v: float = 0.5) -> dict[str, dict[str, list[float]]]:
    """(voltage, steady shaft speed) pairs per shaft, "measured" on the plant's propulsion
    model (plant.propulsion.steady_shaft_speed) every ``step_v`` volts up to 24 V outside
    the breakaway band - the bench data the firmware fits its cubic maps to (the same
    grid as the study's motor plant, hil.study_plant)."""
    from hil.study_plant import surge_params
    from plant import propulsion, vehicle

    params = vehicle.VehicleParams(surge=surge_params(s))
    out = {}
    volts = np.arange(step_v, 24.0 + 1e-9, step_v)
    for name, shaft in zip(("port", "stbd"), params.shafts, strict=True):
        speeds = np.asarray(propulsion.steady_shaft_speed(volts, shaft))
        turning = speeds > 0
        out[name] = {"voltages": volts[turning].tolist(), "speeds": speeds[turning].tolist()}
    return out


def dcc_params(s: Scenario) -> dict[str, Any]:
    """DccTask parameters of the scenario: the AR model fitted to the design record (as the
    study does), the EKF noise settings and the SMC gains."""
    from hil.study_controllers import fit_disturbance_ar, smc_params

    if s.controller.name == "open-loop":  # the identification input (hil.excite)
        from hil.excite import firmware_params

        return firmware_params(s)
    if s.controller.name != "dcc":
        raise HilError(f"controller.name: the HIL firmware flies the DCC; scenario "
                       f"{s.name!r} asks for {s.controller.name!r}")
    e = s.controller.ekf
    ar = fit_disturbance_ar(s, e.ar_order)
    return {"ar": {"coeffs": np.asarray(ar.coeffs).tolist(),
                   "innovation_var": float(ar.innovation_var), "mean": float(ar.mean)},
            "smc": asdict(smc_params(s)), "model": asdict(firmware_model_params(s)),
            "r_nav": e.r_nav, "r_adv": e.r_adv,
            "r_dvl": e.r_dvl, "x0_m": s.run.initial_position_m, "setpoint_m": s.run.setpoint_m}


def sensor_params(s: Scenario) -> dict[str, dict[str, Any]]:
    """Sensor task parameters (rates, ADV range) from the scenario's sensor spec."""
    sp = s.sensors
    return {"dvl": {"rate_hz": sp.dvl_rate_hz},
            "adv": {"rate_hz": sp.adv_rate_hz, "velocity_range_cm_s": int(sp.adv_range_cm_s)},
            "compass": {"rate_hz": s.run.control_rate_hz}, "aux": {}}


def device_settings(s: Scenario) -> dict[str, dict[str, Any]]:
    """Emulator settings that are properties of the units (not commands): the ADV's excess
    noise, the DVL's single-ping noise (the scenario's figure where given)."""
    sp = s.sensors
    out: dict[str, dict[str, Any]] = {"adv": {"excess_noise": float(sp.excess_noise)}}
    if sp.dvl_noise_mps >= 0:
        out["dvl"] = {"noise_std_m_s": float(sp.dvl_noise_mps)}
    if sp.adv_noise_mps >= 0:
        raise HilError("sensors.adv_noise_mps: the ADV emulator derives its noise from range "
                       "and rate (vendor formula x excess_noise); an explicit figure is not "
                       "supported in HIL runs")
    return out


# ------------------------------------------------------------------ child processes


STDERR_TAIL_LINES = 20


class Child:
    """A child process with line-based stdout (read with a timeout) and stdin. Its stderr
    goes to an anonymous file: :meth:`stderr_tail` gives the last lines (a run's summary
    carries them when it fails, and a child that dies names them in its error)."""

    def __init__(self, name: str, argv: list[str], stdin: bool = False) -> None:
        self.name = name
        self._err = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(argv, stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=self._err,
                                     start_new_session=True)
        self._buf = b""
        self.lines: list[str] = []

    def stderr_tail(self, lines: int = STDERR_TAIL_LINES) -> list[str]:
        """The last ``lines`` lines the child wrote to stderr (so far)."""
        try:
            size = os.fstat(self._err.fileno()).st_size
            data = os.pread(self._err.fileno(), min(size, 64 * 1024),
                            max(0, size - 64 * 1024))
        except (OSError, ValueError):  # closed
            return []
        return data.decode(errors="replace").splitlines()[-lines:]

    def readline(self, timeout: float) -> str | None:
        """Next stdout line (stripped) or None at timeout; HilError if the child ended."""
        end = time.monotonic() + timeout
        fd = self.proc.stdout.fileno()
        while b"\n" not in self._buf:
            left = end - time.monotonic()
            if left <= 0:
                return None
            r, _, _ = select.select([fd], [], [], left)
            if r:
                data = os.read(fd, 65536)
                if not data:
                    rc = self.proc.wait(5)
                    tail = "\n  ".join(self.stderr_tail(5))
                    raise HilError(f"{self.name} (pid {self.proc.pid}) exited with code {rc}"
                                   + (f"; its stderr ends:\n  {tail}" if tail else ""))
                self._buf += data
        line, self._buf = self._buf.split(b"\n", 1)
        text = line.decode(errors="replace").strip()
        self.lines.append(text)
        return text

    def expect(self, prefix: str, timeout: float) -> str:
        """Read lines until one starts with ``prefix``; returns its remainder."""
        end = time.monotonic() + timeout
        while True:
            line = self.readline(max(0.0, end - time.monotonic()))
            if line is None:
                raise HilError(f"{self.name}: no {prefix!r} line within {timeout:g} s")
            if line.startswith("error"):
                raise HilError(f"{self.name}: {line[6:]}")
            if line.startswith(prefix):
                return line[len(prefix):].strip()

    def send(self, text: str) -> None:
        self.proc.stdin.write((text + "\n").encode())
        self.proc.stdin.flush()

    def stop(self, sig: int = signal.SIGTERM, grace: float = 5.0) -> int | None:
        """Signal, wait, then SIGKILL the child's session; returns its exit code."""
        p = self.proc
        if p.poll() is None:
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                pass
            try:
                p.wait(grace)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait(5)
        for f in (p.stdin, p.stdout):
            if f is not None:
                try:
                    f.close()
                except OSError:
                    pass
        return p.returncode


def plant_argv(cfg: RunConfig, s: Scenario, listen: str, json_path: Path) -> list[str]:
    """``phoenix-hil plant`` for the scenario (same name/path and overrides)."""
    argv = [cfg.python, "-c", _PLANT_CHILD, "plant"]
    if cfg.scenario:
        argv.append(cfg.scenario)
    argv += ["--lockstep" if cfg.mode == "lockstep" else "--realtime", "--listen", listen,
             "--vehicle", cfg.vehicle, "--json", str(json_path)]
    for k, v in cfg.overrides.items():
        argv += ["--set", f"{k}={_toml(v)}"]
    for f in cfg.faults:
        argv += ["--fault", f]
    if cfg.can is not None:
        from drivers.motor_can import can_spec_text

        argv += ["--can", can_spec_text(cfg.can)]
    return argv


def _toml(v: Any) -> str:
    """A TOML literal of an override value (bool, number, list of those, or a string)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return json.dumps(str(v))


# ------------------------------------------------------------------ the run


@dataclass
class Series:
    """Per-tick records: truth (t, X, u_r, F, u_f, u_g) and (t, heading deg) by plant step,
    commands by tick."""

    truth: dict[int, tuple[float, ...]] = field(default_factory=dict)
    heading: dict[int, tuple[float, float]] = field(default_factory=dict)
    cmd: dict[int, float] = field(default_factory=dict)
    volts: dict[int, tuple[float, float]] = field(default_factory=dict)
    est: dict[int, tuple[float, ...]] = field(default_factory=dict)

    def add_truth(self, msg: dict[str, Any]) -> None:
        st = msg["state"]
        self.truth[msg["step"]] = (msg["t"], st[0], st[1], st[2], msg["u_f"],
                                   msg["ground_velocity_body"][0])
        self.heading[msg["step"]] = (msg["t"], msg["heading_deg"])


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
        self.period = 1.0 / self.s.run.control_rate_hz
        self.log_path = (Path(cfg.out_dir) / "run.mcap") if cfg.out_dir else None
        self._check_executive_faults()
        self.plant: Child | None = None
        self.bridge: Child | None = None
        self.client = None
        self.feed = None
        self.exe = None
        self.endpoint = cfg.plant
        self.series = Series()
        self.phase_ns = {"plant_step": 0, "bridge": 0, "executive": 0, "runner": 0}
        self.exit_reason = "end of run"
        self.fault = False
        self._signal: str | None = None
        self.t_start = self.t_ticking = self.t_end = 0.0
        self.ticks = 0
        self.bridge_stats: dict[str, Any] = {}
        self.plant_summary: dict[str, Any] = {}
        self.exe_summary: dict[str, Any] = {}
        self.motor_stats: dict[str, Any] = {}
        out = cfg.out_dir
        self._plant_json = None
        self._events_path = (Path(out) / "safety_events.jsonl") if out else Path(
            f"/tmp/.phoenix-safety-{os.getpid()}-{id(self)}.jsonl")
        self._motor_stats = (Path(out) / "motor_stats.json") if out else Path(
            f"/tmp/.phoenix-motor-{os.getpid()}-{id(self)}.json")
        self._last_fields: dict[str, int] = {}
        self.rt_notes: list[str] = []
        self._boot_error: BaseException | None = None
        self._override_sent = False
        self.override_sent_s: float | None = None
        self.operator_blocked_ticks = 0
        self.progress = None

    def _check_executive_faults(self) -> None:
        """Refuse (ValueError naming the fault) task and CAN faults this run's executive
        cannot apply, before any process starts: the same :func:`with_faults` on the wiring
        with placeholder ports and parameters."""
        from firmware_sim.phoenix import phoenix_config

        if not (self.routes.tasks or self.routes.can):
            return
        wiring = phoenix_config(mode=self.cfg.mode, ports=dict.fromkeys(LINK_NAMES, ""),
                                dcc={}, motor={}, log=str(self.log_path) if self.log_path
                                else None)
        try:
            with_faults(wiring, self.routes, self.s.run.seed, self.cfg.mode)
        except HilError as exc:
            raise ValueError(str(exc)) from None

    # -------------------------------------------------------------- start
    def start(self) -> None:
        from drivers.zenoh_config import loopback_endpoint
        from firmware_sim.phoenix import phoenix_config
        from firmware_sim.supervisor import Executive
        from hil.heading_hold import heading_params
        from plant.server import plant_keys

        cfg, s = self.cfg, self.s
        self.t_start = time.monotonic()
        if s.controller.name not in ("dcc", "open-loop"):  # refused before any process starts
            dcc_params(s)
        dev = device_settings(s)
        own = self.endpoint is None
        if cfg.out_dir:  # the safety events and motor stats go there (an external plant too)
            Path(cfg.out_dir).mkdir(parents=True, exist_ok=True)
        if not own:  # an external plant: fail fast (< 5 s) before starting anything
            self._connect()
        else:
            self.endpoint = loopback_endpoint()
            tmp = Path(cfg.out_dir) if cfg.out_dir else Path("/tmp")
            tmp.mkdir(parents=True, exist_ok=True)
            self._plant_json = tmp / f".plant-{os.getpid()}-{id(self)}.json"
            self.plant = Child("plant", plant_argv(cfg, s, self.endpoint, self._plant_json))
        # the bridge and the AR fit start while the plant builds its sea (zenoh peers that
        # dial before the listener exists link as soon as it appears)
        self.bridge = Child("device bridge", [
            cfg.python, "-m", "hil.device_bridge", "--connect", self.endpoint, "--vehicle",
            cfg.vehicle, "--mode", cfg.mode, "--seed", str(s.run.seed), "--period",
            repr(self.period), "--devices", json.dumps(dev),
            *[a for f in self.routes.bridge for a in ("--fault", f)]], stdin=True)
        dcc = dcc_params(s)
        # the executive boots (tasks configure their instruments through the ptys; the
        # motor task waits for the plant's motor node) while the plant finishes its start
        ports = json.loads(self.bridge.expect("ports", load_scaled(STARTUP_TIMEOUT_S)))
        rt = cfg.mode == "realtime"
        keys = plant_keys(cfg.vehicle)
        can_bus = cfg.can if cfg.can is not None else {
            "interface": "zenoh", "channel": keys.can_motor, "connect": [self.endpoint],
            "lease_ms": lease_for(cfg.mode)}
        config = phoenix_config(  # --serial: those sensor tasks read the real instruments
            mode=cfg.mode, ports={**ports, **cfg.serial}, dcc=dcc,
            dcc_task=OPEN_LOOP_TASK if s.controller.name == "open-loop" else DCC_TASK,
            motor={"maps": motor_maps(s), "can": can_bus,
                   "stats_path": str(self._motor_stats)},
            heading=heading_params(s),
            sensors=sensor_params(s),
            nav={"x0_m": s.run.initial_position_m, "axis_heading_deg": s.vehicle.heading_deg},
            log=str(self.log_path) if self.log_path else None, period=self.period,
            safety={"events_path": str(self._events_path)},
            clock_priority=EXEC_CLOCK_PRIORITY if rt else None,
            task_priority=EXEC_TASK_PRIORITY if rt else None)
        config = replace(with_faults(config, self.routes, s.run.seed, cfg.mode),
                         gc_freeze=cfg.gc_freeze)
        self.exe = Executive(config)
        if rt:  # the clock starts ticking at the end of exe.start(): everything linked first
            self._await_links(own)
            if self._boot_error is None:
                self.exe.start()
        else:  # lockstep: the executive boots meanwhile (ticks wait for step() anyway); in
            # the main thread, since the executive's children die with their forking thread
            waiter = threading.Thread(target=self._await_links, args=(own,), daemon=True)
            waiter.start()
            try:
                self.exe.start()
            finally:
                waiter.join()
        if self._boot_error is not None:
            raise self._boot_error
        if rt:  # the world and the wire keep time ahead of the firmware's tasks (60)
            if self.plant is not None:
                self.rt_notes.append(boost(self.plant.proc.pid, 70, "plant"))
            self.rt_notes.append(boost(self.bridge.proc.pid, 65, "device bridge"))
        self.t_ticking = time.monotonic()
        self._write_pids(ports)

    def _await_links(self, own: bool) -> None:
        """(While the executive boots) the plant ready and connected, the bridge linked."""
        try:
            if own:
                self.plant.expect("phoenix-hil plant: ready",
                                  load_scaled(STARTUP_TIMEOUT_S))
                self._connect()
            self.bridge.expect("ready", load_scaled(STARTUP_TIMEOUT_S))
        except BaseException as exc:  # re-raised in start()
            self._boot_error = exc

    def _write_pids(self, ports: dict[str, str]) -> None:
        """DIR/pids.json: every process, pty, bus prefix and the Zenoh endpoint of this run
        (for an operator, and for the tests that check nothing is left behind)."""
        if not self.cfg.out_dir:
            return
        info = {"runner": os.getpid(), "plant": self.plant.proc.pid if self.plant else None,
                "bridge": self.bridge.proc.pid, "endpoint": self.endpoint, "ptys": ports,
                "bus_prefix": self.exe.prefix,
                "executive": {c.role: c.proc.pid for c in self.exe.children}}
        out = Path(self.cfg.out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "pids.json").write_text(json.dumps(info, indent=1))

    def _connect(self) -> None:
        """Open the plant client (liveliness + hello), check mode and period, subscribe."""
        from hil.plant_client import PlantClient

        cfg = self.cfg
        self.client = PlantClient(self.endpoint, cfg.vehicle, timeout_s=cfg.plant_timeout_s,
                                  step_timeout_s=cfg.step_timeout_s,
                                  lease_ms=lease_for(cfg.mode))
        self.client.open()
        hello = self.client.hello
        if hello["mode"] != cfg.mode:
            raise HilError(f"--plant: the plant at {self.endpoint} runs in {hello['mode']} "
                           f"mode, this run is {cfg.mode}")
        if abs(hello["control_period_s"] - self.period) > 1e-12:
            raise HilError(f"--plant: plant period {hello['control_period_s']} s differs "
                           f"from the scenario's {self.period} s")
        self.feed = self.client.subscribe_truth()

    # -------------------------------------------------------------- running
    def _on_signal(self, signum: int, frame: object) -> None:
        self._signal = signal.Signals(signum).name

    def n_ticks(self) -> int:
        return int(round(self.s.run.duration_s / self.period))

    def _record_bus(self, k: int) -> int:
        """Record the command in force after tick ``k`` (lockstep; realtime: the tick the
        newest command was written at). A task that skipped a run (an injected ``slow``)
        leaves its last output in force."""
        b = self.exe.bus.read(("n_cmd", "prop_voltage", "can_cmd_frames", "est_x", "est_u_f"))
        if b["n_cmd"].valid:
            tick = k if self.cfg.mode == "lockstep" else b["n_cmd"].tick
            self.series.cmd[tick] = float(b["n_cmd"].value)
            self.series.volts[tick] = tuple(map(float, b["prop_voltage"].value))
            self.series.est[tick] = (float(b["est_x"].value), float(b["est_u_f"].value))
        return int(b["can_cmd_frames"].value)

    def run_lockstep(self) -> None:
        n = self.n_ticks()
        frames = None
        clock = time.perf_counter_ns
        for k in range(n):
            if self._signal:
                self.exit_reason = self._signal
                return
            t0 = clock()
            self.bridge.send(f"tick {k}")  # it waits for step k's truth meanwhile
            if k >= 1:
                self._step(k, frames)
            t1 = clock()
            got = self.bridge.expect(f"bytes {k}", 10.0).split()
            counts = [int(x) for x in got]
            if len(counts) != len(LINK_NAMES):
                raise HilError(f"device bridge reported {len(counts)} counts for tick {k}")
            t2 = clock()
            self.exe.bus.write({"link_expect": counts}, k, k * self.period)
            self._operator(k)
            try:
                self.exe.step()
            except posix_ipc.SignalError:  # Ctrl-C while waiting for the tick: stop here
                if not self._signal:
                    raise
                self.exit_reason = self._signal
                return
            t3 = clock()
            frames = self._record_bus(k)
            if k >= 1:
                self._truth_until(k)
            self.ticks = k + 1
            t4 = clock()
            for key, dt in (("plant_step", t1 - t0), ("bridge", t2 - t1),
                            ("executive", t3 - t2), ("runner", t4 - t3)):
                self.phase_ns[key] += dt
            self._status(k)

    def _step(self, k: int, frames: int | None) -> None:
        """Plant step k; a plant that vanished is named as such (not as a timeout)."""
        from hil.plant_client import PlantLost, StepError

        try:
            self.client.step(k, command_frames=frames)
        except (StepError, PlantLost) as exc:
            self._check_plant_process()
            if not self.client.plant_alive or self.client.wait_lost(1.0):
                raise HilError(f"plant at {self.endpoint} lost during step {k} (its "
                               f"liveliness token vanished): {exc}") from exc
            raise

    def _check_plant_process(self) -> None:
        """Our own plant process exited: say so (with its exit status)."""
        if self.plant is not None:
            try:
                rc = self.plant.proc.wait(0.5)
            except subprocess.TimeoutExpired:
                return
            raise HilError(f"plant process (pid {self.plant.proc.pid}) exited with code {rc}")

    def _truth_until(self, k: int) -> None:
        while k not in self.series.truth:
            msg = self.feed.get(timeout=5.0)
            if msg is None:
                raise HilError(f"plant truth of step {k} not received within 5 s")
            self.series.add_truth(msg)

    def run_realtime(self) -> None:
        end = time.monotonic() + self.s.run.duration_s
        while self.feed.get(timeout=0) is not None:  # the plant stepped before the firmware
            pass  # ran: statistics start with the executive's ticks
        # the runner reads the bus (its lock) each tick: at SCHED_OTHER on a loaded machine
        # it could sit preempted on the lock while the FIFO tasks wait (priority inversion)
        self.rt_notes.append(boost(os.getpid(), 50, "runner"))
        try:
            self._realtime_loop(end)
        finally:
            try:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass

    def _realtime_loop(self, end: float) -> None:
        step0 = None
        last_done = -2
        while True:
            if self._signal:
                self.exit_reason = self._signal
                return
            if time.monotonic() >= end:
                return
            reason = self.exe.check(0.02)
            if reason:
                raise HilError(f"executive: {reason}")
            if self.plant is not None and self.plant.proc.poll() is not None:
                self._check_plant_process()
            if not self.client.plant_alive:
                raise HilError(f"plant at {self.endpoint} lost (liveliness token gone)")
            while (msg := self.feed.get(timeout=0)) is not None:
                if step0 is None:
                    step0 = msg["step"]
                self.series.add_truth(msg)
            done = self.exe.bus.ticks_done
            if done != last_done:  # once per tick, not per poll
                last_done = done
                self._record_bus(0)
                self.ticks = max(0, done + 1)
                self._operator(self.ticks)
                self._status(self.ticks)

    def _operator(self, k: int) -> None:
        """The operator's drive-home override: ``safety_override`` True, written once at
        the first tick k with k * period >= ``cfg.override_at_s`` at which the operator's
        radio link is up (no ``lost_comms`` active; a deferred override is counted in
        ``operator_blocked_ticks``); the field keeps it."""
        from firmware_sim.tasks.safety import OVERRIDE_FIELD

        at, t = self.cfg.override_at_s, k * self.period
        if at is None or self._override_sent or t < at - 1e-9:
            return
        if any(f.active(t) for f in self.routes.operator):
            self.operator_blocked_ticks += 1
            return
        self.exe.bus.write({OVERRIDE_FIELD: True}, k, t)
        self._override_sent = True
        self.override_sent_s = t

    def _status(self, k: int) -> None:
        """Per-tick hook (lockstep: tick ``k`` done; realtime: ``k`` ticks done): the live
        progress line (hil.progress), with the station error, the commanded shaft speed and
        the deadline misses on a terminal; updated every 8th tick in lockstep."""
        done = k + 1 if self.cfg.mode == "lockstep" else k
        if self.progress is None or (done % 8 and self.cfg.mode == "lockstep"):
            return
        note = ""
        if self.progress.tty:
            last = max(self.series.truth) if self.series.truth else None
            x = self.series.truth[last][1] - self.s.run.setpoint_m if last is not None \
                else math.nan
            n = self.series.cmd[max(self.series.cmd)] * 60.0 if self.series.cmd else math.nan
            misses = self.exe.bus.stats("clock").get("missed")
            note = f"X err={x:+.3f} m  n={n:+5.0f} rpm  misses={misses}"
        self.progress.update(done * self.period, note)

    def run(self) -> dict[str, Any]:
        from hil.progress import Progress

        old = {sg: signal.signal(sg, self._on_signal) for sg in (signal.SIGINT, signal.SIGTERM)}
        if self.cfg.mode == "realtime":
            self._say_privilege()
        if self.cfg.status:
            self.progress = Progress(self.s.run.duration_s, f"{self.cfg.mode} {self.s.name}")
        try:
            try:
                self.start()
                if self.cfg.gc_freeze:
                    freeze_heap()  # start-up is over: a full collection would walk it
                self.gc_watch.install()
                if self.progress is not None:
                    self.progress.start()
                if self.cfg.mode == "lockstep":
                    self.run_lockstep()
                else:
                    self.run_realtime()
            except Exception as exc:
                self.fault = True
                self.exit_reason = f"{type(exc).__name__}: {exc}"
            finally:
                self.t_end = time.monotonic()
                self.gc_watch.remove()
                self.stop()
        finally:
            for sg, h in old.items():
                signal.signal(sg, h)
            if self.progress is not None:
                self.progress.close()
        return self.summary()

    def _say_privilege(self) -> None:
        """A realtime run says at start-up which real-time privilege it lacks, and how to
        grant it without root (the run goes on under SCHED_OTHER)."""
        hint = fifo_privilege_hint(EXEC_CLOCK_PRIORITY)
        if hint:
            note = f"realtime without SCHED_FIFO: {hint}"
            self.rt_notes.append(note)
            print(f"phoenix-hil: {note}", file=sys.stderr, flush=True)

    # -------------------------------------------------------------- stopping
    def stop(self) -> None:
        """Executive (motors to 0 first), bridge, Zenoh, plant; each step guarded."""
        if self.exe is not None:
            self._capture_last()
            try:
                self.exe_summary = self.exe.stop(self.exit_reason, fault=self.fault)
            except Exception as exc:
                self.exe_summary = {"error": repr(exc)}
            self.motor_stats = self._read_motor_stats()
        if self.bridge is not None:
            try:
                if self.bridge.proc.poll() is None:
                    self.bridge.send("stats")
                    self.bridge_stats = json.loads(self.bridge.expect("stats", 5.0))
                    self.bridge.send("stop")
                    self.bridge.proc.wait(5)
            except Exception:
                pass
            self.bridge.stop()
        if self.client is not None:
            self.client.close()
        if self.plant is not None:
            self.plant.stop(signal.SIGINT, grace=10.0)
            if self._plant_json is not None and self._plant_json.exists():
                try:
                    self.plant_summary = json.loads(self._plant_json.read_text())
                finally:
                    self._plant_json.unlink()

    def _capture_last(self) -> None:
        """The cumulative link and CAN counters as the executive stops."""
        names = [f"{n}_{k}" for n in LINK_NAMES for k in ("frames_ok", "frames_bad", "bytes")]
        names += ["can_sent", "can_status_rx", "can_status_lost"]
        try:
            if self.exe.bus is not None and self.exe.summary is None:
                self._last_fields = {k: (int(v.value) if v.valid else 0)
                                     for k, v in self.exe.bus.read(names).items()}
        except Exception:
            self._last_fields = {}

    # -------------------------------------------------------------- summary
    def result(self):
        """A :class:`hil.study.StudyResult` (one run) on the ticks with truth and command."""
        from hil.study import StudyResult

        ser = self.series
        steps = sorted(ser.truth)
        if not steps or not ser.cmd:
            return None
        tr = np.array([ser.truth[j] for j in steps])
        t = tr[:, 0]
        if self.cfg.mode == "lockstep":
            n = np.array([ser.cmd.get(j, np.nan) for j in steps])
            est_x = np.array([ser.est.get(j, (np.nan, np.nan))[0] for j in steps])
            est_uf = np.array([ser.est.get(j, (np.nan, np.nan))[1] for j in steps])
        else:  # executive ticks on their own clock: hold the newest command at each step
            ticks = np.array(sorted(ser.cmd))
            tk = (ticks - ticks[0]) * self.period + t[0]
            idx = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(ticks) - 1)
            n = np.array([ser.cmd[ticks[i]] for i in idx])
            est_x = np.array([ser.est[ticks[i]][0] for i in idx])
            est_uf = np.array([ser.est[ticks[i]][1] for i in idx])
            t = t - t[0]
        def row(a):
            return np.asarray(a, float)[None, :]

        return StudyResult(self.s, np.array([self.s.run.seed]), {}, t, row(tr[:, 1]),
                           row(tr[:, 2]), row(tr[:, 3]), row(tr[:, 4]), row(tr[:, 5]),
                           row(n), {"x": row(est_x), "u_f": row(est_uf)},
                           np.zeros(1, bool), {})

    def _serial(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.exe is None or not self.exe_summary:
            return out
        last = self._last_fields
        for n in LINK_NAMES:
            d = {k: last.get(f"{n}_{k}") for k in ("frames_ok", "frames_bad", "bytes")}
            d["bytes_written"] = None if n in self.cfg.serial else \
                self.bridge_stats.get(n, {}).get("bytes_out")  # --serial: not the bridge's
            if "faults" in self.bridge_stats.get(n, {}):
                d["faults"] = self.bridge_stats[n]["faults"]
            out[n] = d
        return out

    def summary(self) -> dict[str, Any]:
        """The run's JSON summary.

        ``sim`` keys (position_std_m, ground_velocity_std_mps, fluid_velocity_std_mps, drr,
        rpm_std_norm, rpm_max_abs, ...; hil.metrics via StudyResult.stats on the plant's
        truth and the commanded rpm, after ``settle_s``; None with ``stats_note`` if the run
        stopped too early); ``mode``; ``wall_s`` (ticking phase; ``startup_s`` apart),
        ``sim_s``, ``speedup`` = sim_s / wall_s; ``ticks``; ``deadline_misses`` (the
        executive clock's and the tasks' missed deadlines); ``lateness_*_ms`` of the
        executive clock (realtime: wake - deadline; lockstep: wake - step request);
        ``plant_timing`` (realtime: the plant process's own pacing over its whole life,
        start-up included); ``host_steal_ms``: CPU time the hypervisor took from this VM
        while the executive ran (firmware_sim.rt.host_steal_ns; None off Linux) - a miss
        that coincides with steal is the host's; ``serial`` per line: frames_ok, frames_bad,
        bytes (read by the tasks during the ticks) and bytes_written (by the bridge, set-up
        dialogue included), plus ``faults`` (the bridge's FaultyDevice counters:
        frames_dropped, bits_flipped, frames_delayed) on a line with device faults; ``can``:
        command frames sent, status frames received/lost, ``faults`` (the motor task's CAN
        fault layer: frames_dropped, bits_flipped, frames_delayed; None without CAN faults)
        and the plant's CAN counters; ``plant_link``: the device bridge's truth-feed
        counters (truth messages used; dropped/delayed by plant-link faults); ``operator``:
        when the drive-home override was asked for and sent, ticks it waited for lost comms;
        ``commands_digest`` (sha256 of every tick's rpm and volts); ``faults``: the plant's
        injected faults (as its summary lists them), then the run's other faults (device
        kinds given to the bridge, ``task.<name>`` faults applied by the executive's tasks,
        ``can``), in the plan's order; ``safety_events``: the safety monitor's events
        (firmware_sim.tasks.safety; JSON lines in DIR/safety_events.jsonl);
        ``exit_reason``/``exit_code``; ``phases_ms_per_tick`` (lockstep); ``plant_steps``:
        lockstep steps the plant served in its queryable callback and those it handed to
        its main loop (their command frames had not arrived yet; a race with the CAN
        frames, so it varies from run to run like the timings); ``task_timing`` per
        executive role.
        """
        s = self.s
        res = self.result()
        sim: dict[str, Any] = dict.fromkeys(SIM_KEYS)
        stats_note = "no ticks with truth" if res is None else None
        if res is not None:
            try:
                with np.errstate(invalid="ignore"):
                    sim = {k: float(v[0]) for k, v in res.stats().items()}
            except ValueError as exc:  # a run stopped before the settling time
                stats_note = str(exc)
        timing = self.exe_summary.get("timing", {}) if self.exe_summary else {}
        clock = timing.get("clock", {})
        wall = max(self.t_end - self.t_ticking, 1e-9) if self.t_ticking else 0.0
        sim_s = self.ticks * self.period
        plant_can = self.plant_summary.get("can", {})
        motor = self._last_fields
        out: dict[str, Any] = {
            **sim,
            "stats_note": stats_note,
            "scenario": s.name, "controller": s.controller.name, "seed": s.run.seed,
            "duration_s": float(s.run.duration_s), "settle_s": float(s.run.settle_s),
            "mode": self.cfg.mode, "plant_endpoint": self.endpoint,
            "serial_urls": dict(self.cfg.serial),
            "wall_s": wall, "startup_s": (self.t_ticking - self.t_start) if self.t_ticking
            else None, "sim_s": sim_s, "speedup": sim_s / wall if wall else 0.0,
            "ticks": self.ticks,
            "deadline_misses": int(clock.get("missed", 0) or 0) + sum(
                int(t.get("missed", 0) or 0) for r, t in timing.items() if r != "clock"),
            "deadline_misses_host": int(clock.get("missed_host", 0) or 0),
            "steal_in_missed_ms": clock.get("steal_in_missed_ms"),
            "gc_max_ms": max((float(t.get("gc_max_ms") or 0.0) for t in timing.values()),
                             default=0.0),
            "lateness_p50_ms": clock.get("late_p50_ms"),
            "lateness_p99_ms": clock.get("late_p99_ms"),
            "lateness_max_ms": clock.get("late_max_ms"),
            "plant_timing": {k: self.plant_summary.get(k) for k in (
                "deadline_misses", "lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms")}
            if self.cfg.mode == "realtime" else {},
            "realtime_notes": self.rt_notes,
            "host_steal_ms": self.exe_summary.get("host_steal_ms"),
            "serial": self._serial(),
            "can": {"frames_sent": motor.get("can_sent"),
                    "status_received": motor.get("can_status_rx"),
                    "status_lost": motor.get("can_status_lost"),
                    "faults": self.motor_stats.get("faults"),
                    "plant": plant_can},
            "plant_link": self.bridge_stats.get("plant_link"),
            "operator": {"override_at_s": self.cfg.override_at_s,
                         "override_sent_s": self.override_sent_s,
                         "blocked_ticks": self.operator_blocked_ticks},
            "commands_digest": self.commands_digest(),
            "faults": self._faults(),
            "safety_events": self._safety_events(),
            "exit_reason": self.exit_reason,
            "exit_code": 1 if self.fault else 0,
            "stderr_tail": {c.name: c.stderr_tail() for c in (self.plant, self.bridge)
                            if c is not None} if self.fault else {},
            "runner_gc": {"collections": self.gc_watch.count,
                          "max_ms": self.gc_watch.max_s * 1e3},
            "phases_ms_per_tick": {k: v / 1e6 / max(self.ticks, 1)
                                   for k, v in self.phase_ns.items()}
            if self.cfg.mode == "lockstep" else {},
            "plant_steps": {k: self.plant_summary.get(k)
                            for k in ("steps_in_callback", "steps_handed_over")},
            "task_timing": {r: {k: t.get(k) for k in ("runs", "missed", "late_p99_ms",
                                                      "exec_p50_ms", "exec_p99_ms",
                                                      "gc_collections", "gc_max_ms")}
                            for r, t in timing.items()},
            "leftover_names": self.exe_summary.get("leftover_names", []),
            "log": str(self.log_path) if self.log_path else None,
        }
        return out

    def _read_motor_stats(self) -> dict[str, Any]:
        """What the motor task wrote at its stop (CAN counters incl. its fault layer's), or
        {}; the temporary file of a run without an output folder is removed."""
        try:
            return json.loads(self._motor_stats.read_text())
        except (OSError, ValueError):
            return {}
        finally:
            if not self.cfg.out_dir:
                self._motor_stats.unlink(missing_ok=True)

    def _faults(self) -> list[dict[str, Any]]:
        """The plant's injected faults (its summary) then the run's others (device, task,
        can: the kinds the plant does not apply), in the plan's order."""
        from plant.faults import KINDS as PLANT_KINDS

        out = list(self.plant_summary.get("faults", []))
        return out + [f.as_dict() for f in self.fault_plan if f.kind not in PLANT_KINDS]

    def _safety_events(self) -> list[dict[str, Any]]:
        from firmware_sim.tasks.safety import read_events

        events = read_events(str(self._events_path))
        if not self.cfg.out_dir:
            self._events_path.unlink(missing_ok=True)
        return events

    def commands_digest(self) -> str:
        """sha256 of the per-tick commanded rpm and voltages (determinism checks)."""
        import hashlib

        h = hashlib.sha256()
        for k in sorted(self.series.cmd):
            h.update(np.array([k, self.series.cmd[k], *self.series.volts[k]]).tobytes())
        return h.hexdigest()[:16]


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
        (out / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True,
                                                     default=str))
    return summary
