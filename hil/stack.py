"""The stack's processes started, linked and stopped: plant process (or an external plant),
device bridge, the plant client and the executive (see :mod:`hil.runner` for the start and
stop order). :class:`Stack` owns them and what they report as they stop."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from drivers.zenoh_config import lease_for
from firmware_sim.rt import load_scaled
from firmware_sim.tasks.serial_sensor import LINK_NAMES
from hil.children import STARTUP_TIMEOUT_S, Child, HilError, boost, plant_argv
from hil.fault_routes import FaultRoutes, with_faults
from hil.firmware_params import (
    DCC_TASK,
    OPEN_LOOP_TASK,
    dcc_params,
    device_settings,
    motor_maps,
    sensor_params,
    sonar_params,
)
from hil.scenario import Scenario

if TYPE_CHECKING:
    from hil.runner import RunConfig

EXEC_CLOCK_PRIORITY, EXEC_TASK_PRIORITY = 80, 60  # SCHED_FIFO, realtime runs (where permitted)


class Stack:
    """The processes of one run of scenario ``s`` as ``cfg`` asks (``routes``: where its
    faults go). :meth:`start` brings them up and links them, :meth:`stop` takes them down
    and keeps what they report (``exe_summary``, ``bridge_stats``, ``plant_summary``,
    ``motor_stats``, ``last_fields``: the cumulative link and CAN counters)."""

    def __init__(self, cfg: RunConfig, s: Scenario, routes: FaultRoutes) -> None:
        self.cfg, self.s, self.routes = cfg, s, routes
        self.period = 1.0 / s.run.control_rate_hz
        self.log_path = (Path(cfg.out_dir) / "run.mcap") if cfg.out_dir else None
        self.plant: Child | None = None
        self.bridge: Child | None = None
        self.client = None
        self.feed = None
        self.exe = None
        self.endpoint = cfg.plant
        self.t_start = self.t_ticking = 0.0
        self.bridge_stats: dict[str, Any] = {}
        self.plant_summary: dict[str, Any] = {}
        self.exe_summary: dict[str, Any] = {}
        self.motor_stats: dict[str, Any] = {}
        out = cfg.out_dir
        self._plant_json: Path | None = None
        self._events_path = (Path(out) / "safety_events.jsonl") if out else Path(
            f"/tmp/.phoenix-safety-{os.getpid()}-{id(self)}.jsonl")
        self._motor_stats = (Path(out) / "motor_stats.json") if out else Path(
            f"/tmp/.phoenix-motor-{os.getpid()}-{id(self)}.json")
        self.mission_events = (Path(out) / "mission_events.jsonl") if out else Path(
            f"/tmp/.phoenix-mission-{os.getpid()}-{id(self)}.jsonl")
        self.last_fields: dict[str, int] = {}
        self.rt_notes: list[str] = []
        self._boot_error: BaseException | None = None

    def lines(self) -> tuple[str, ...]:
        """The run's serial lines: :data:`LINK_NAMES`, then the sonar's if it is on."""
        return LINK_NAMES + (("sonar",) if self.s.devices.sonar.enabled else ())

    def check_executive_faults(self) -> None:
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

    def start(self) -> None:
        """Plant (ours, or connect to the external one), device bridge and executive, linked
        (lockstep: the executive boots while the plant builds its sea); HilError naming the
        part that did not come up."""
        from drivers.zenoh_config import loopback_endpoint
        from firmware_sim.phoenix import phoenix_config
        from firmware_sim.supervisor import Executive
        from hil.heading_hold import heading_params, mission_params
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
        heading, script = heading_params(s), None
        if cfg.mission is not None:
            self.mission_events.unlink(missing_ok=True)
            heading, script = mission_params(s, cfg.mission, str(self.mission_events))
        config = phoenix_config(  # --serial: those sensor tasks read the real instruments
            mode=cfg.mode, ports={**ports, **cfg.serial}, dcc=dcc,
            dcc_task=OPEN_LOOP_TASK if s.controller.name == "open-loop" else DCC_TASK,
            motor={"maps": motor_maps(s), "can": can_bus,
                   "stats_path": str(self._motor_stats)},
            heading=heading, script=script,
            sensors=sensor_params(s), sonar=sonar_params(s),
            nav={"x0_m": s.run.initial_position_m, "axis_heading_deg": s.vehicle.heading_deg},
            log=str(self.log_path) if self.log_path else None, period=self.period,
            safety={"events_path": str(self._events_path)},
            clock_priority=EXEC_CLOCK_PRIORITY if rt else None,
            task_priority=EXEC_TASK_PRIORITY if rt else None)
        config = replace(with_faults(config, self.routes, s.run.seed, cfg.mode),
                         gc_freeze=cfg.gc_freeze, lockstep_processes=cfg.lockstep_processes)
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

    def stop(self, exit_reason: str, fault: bool) -> None:
        """Executive (motors to 0 first; ``exit_reason``, ``fault`` go into its summary),
        bridge, Zenoh, plant; each step guarded."""
        if self.exe is not None:
            self._capture_last()
            try:
                self.exe_summary = self.exe.stop(exit_reason, fault=fault)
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
        names = [f"{n}_{k}" for n in self.lines() for k in ("frames_ok", "frames_bad", "bytes")]
        names += ["can_sent", "can_status_rx", "can_status_lost"]
        try:
            if self.exe.bus is not None and self.exe.summary is None:
                self.last_fields = {k: (int(v.value) if v.valid else 0)
                                    for k, v in self.exe.bus.read(names).items()}
        except Exception:
            self.last_fields = {}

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

    def safety_events(self) -> list[dict[str, Any]]:
        """The safety monitor's events of the run (its temporary file removed without an
        output folder)."""
        from firmware_sim.tasks.safety import read_events

        events = read_events(str(self._events_path))
        if not self.cfg.out_dir:
            self._events_path.unlink(missing_ok=True)
        return events

    def check_plant_process(self) -> None:
        """Our own plant process exited: say so (with its exit status)."""
        if self.plant is not None:
            try:
                rc = self.plant.proc.wait(0.5)
            except subprocess.TimeoutExpired:
                return
            raise HilError(f"plant process (pid {self.plant.proc.pid}) exited with code {rc}")
