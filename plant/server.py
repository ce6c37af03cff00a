"""The plant process: vehicle + seaway integrated at a fixed rate, linked over Zenoh.

The server owns the vehicle state [X, u_r, F, n_port, n_stbd] (plant.vehicle) and the
water around it; it integrates one control period T (1/run.control_rate_hz of the
scenario, 0.125 s) at a time with plant.vehicle.step (RK4, T/substeps internal steps,
voltages held over the period), publishes the truth after every period, takes the shaft
voltages from its motor controller node (:mod:`plant.motor_node`, CAN over Zenoh), and
answers over Zenoh.  Payloads are :mod:`drivers.plant_link` messages (versioned binary), CAN frames
the :mod:`drivers.can_zenoh` layout.

Key expressions (all under ``phoenix/<vehicle>/``, ``<vehicle>`` default ``phoenix``):

=============================  ===========  ==============================================
key                            entity       payload / meaning
=============================  ===========  ==============================================
``phoenix/<v>/alive``          liveliness   declared once everything below is ready; it
                               token        vanishes on exit or crash (ms) or when the
                                            process hangs (after the lease:
                                            1 s realtime, 10 s lockstep)
``phoenix/<v>/info``           queryable    reply: wire ``hello`` (mode, period, step, t)
``phoenix/<v>/step``           queryable    lockstep only: request wire ``step_request``,
                                            reply ``step_reply`` or an ``error`` reply
``phoenix/<v>/truth``          publisher    wire ``truth`` after every period (and once at
                                            start, step 0)
``phoenix/<v>/cmd/voltage``    subscriber   wire ``voltage``: shaft voltages without CAN
``phoenix/<v>/can/motor``      CAN bus      drivers/motor.dbc frames: MOTOR_CMD_* in,
                                            MOTOR_STATUS_* out after every period (or
                                            any python-can bus: ``can_bus``, ``--can``)
=============================  ===========  ==============================================

Time modes:

* ``realtime``: period k ends at the absolute deadline t0 + k*T on the monotonic clock;
  the server sleeps to each deadline (no accumulated drift), steps, publishes, and counts
  lateness (wake - deadline) and deadline misses (a step finished after the next deadline).
* ``lockstep``: the server advances exactly one period per ``step_request``, publishes the
  period's truth, replies, then sends its status frames (a requester waits for those on
  their own channels: the device bridge and the runner for the truth, the motor task for
  the status frames).  Requests are numbered: step k must follow step k-1.  A
  repeated number (duplicate) or a jump (a lost request) is refused with an ``error`` reply of code
  ``step`` naming the expected and received numbers; the plant does not move.  A request
  carrying ``command_frames`` waits (up to ``barrier_timeout_s``) until the CAN node has
  received at least that many command frames (MOTOR_CMD_*, THRUSTER_CMD; cumulative, any
  content: :meth:`plant.motor_node.MotorNode.has_received`), so a CAN frame in flight is
  never skipped, while a frame the link lost (not counted by the sender) or one a bit flip
  corrupted (counted on both sides) never blocks the step.

Yaw (optional, ``World.yaw``; off by default, and then nothing below changes): the plant
also integrates the heading (psi, r) of :func:`plant.yaw.thruster_step` - the lateral tunnel
thrusters' moment (``THRUSTER_CMD`` on the same CAN bus, :mod:`plant.thruster_node`) at the
period's starting surge speed u_r, held over the period. Truth ``heading_deg`` is the
scenario heading + psi in [0, 360); the body-frame velocities of the truth (DVL ground
velocity, ADV water velocity) are rotated into the yawed hull. ASSUMPTION (stated): the
surge model stays on the station axis (X, u_r, F and the disturbance u_f along the
scenario heading; the propellers' thrust is taken along that axis, cos(psi) = 1): valid for
small heading changes (a 20 deg turn: cos = 0.94); no sway. THRUSTER_CMD frames are
command frames: the lockstep barrier's count covers them. The summary's ``yaw``
gives the final true heading, the range of the unwrapped heading over the run (deg) and the
last thruster volts (the per-step heading is in the truth messages).

6-DOF (optional, ``World.sixdof``; off by default, and then nothing above changes): the
plant steps the 6-DOF model (:mod:`plant.sixdof`, inside :mod:`plant.sixdof_plant`) instead
of the surge model, with the motor volts, both tunnel-thruster pairs (``THRUSTER_CMD``,
``VTHRUSTER_CMD``) and the rudders and planes (``FIN_CMD``, :mod:`plant.fin_node`) on the
same CAN bus, all command frames of the barrier; ``World.yaw`` is not used (the 6-DOF
model has the yaw). The truth's position, attitude, body velocities and rates are the
6-DOF vehicle's, its ``state`` the surge view of it (:meth:`SixDofPlant.surge_view`);
the summary's ``sixdof`` gives the final position and attitude and the heading range.

Water during a period: the world's water field is asked at every RK4 stage time for the
hull's position at the start of the period (the scenario seas of :mod:`hil.world`
answer for the fixed scenario point, as the in-process study does).
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np
import zenoh

from drivers import plant_link as wire
from drivers.can_zenoh import ZenohBus
from drivers.motor_can import can_spec_text, open_can_spec
from drivers.zenoh_config import lease_for, open_session
from plant import faults as plant_faults
from plant import vehicle
from plant import yaw as plant_yaw
from plant.fin_node import FinNode
from plant.motor_node import MotorNode
from plant.thruster_node import ThrusterNode
from plant.vehicle import VehicleParams
from plant.world import World

KEY_PREFIX = "phoenix"
MODES = ("realtime", "lockstep")

@dataclass(frozen=True)
class PlantKeys:
    """The key expressions of one vehicle (see the module docstring)."""

    vehicle: str

    def _k(self, suffix: str) -> str:
        return f"{KEY_PREFIX}/{self.vehicle}/{suffix}"

    @property
    def alive(self) -> str:
        return self._k("alive")

    @property
    def info(self) -> str:
        return self._k("info")

    @property
    def step(self) -> str:
        return self._k("step")

    @property
    def truth(self) -> str:
        return self._k("truth")

    @property
    def voltage(self) -> str:
        return self._k("cmd/voltage")

    @property
    def can_motor(self) -> str:
        return self._k("can/motor")


def plant_keys(vehicle_name: str) -> PlantKeys:
    """Keys for ``vehicle_name`` (a single zenoh chunk: no ``/``, ``*``, ``$``, ``#``, ``?``)."""
    if (not isinstance(vehicle_name, str) or not vehicle_name
            or any(c in vehicle_name for c in "/*$#? ")):
        raise ValueError(f"vehicle: {vehicle_name!r} must be a non-empty name without "
                         f"'/', '*', '$', '#', '?' or spaces")
    return PlantKeys(vehicle_name)


class PlantCore:
    """The plant's state machine without any transport: step, and truth as wire fields."""

    def __init__(self, world: World, control_period_s: float = 0.125, substeps: int = 10):
        if not (math.isfinite(control_period_s) and control_period_s > 0):
            raise ValueError(f"control_period_s: must be > 0, got {control_period_s!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ValueError(f"substeps: must be an integer >= 1, got {substeps!r}")
        self.world = world
        self.period = float(control_period_s)
        self.substeps = substeps
        self.state = np.array(world.initial_state, dtype=float)
        self.voltage = np.zeros(2)
        self.step_count = 0
        h = math.radians(world.heading_deg)
        self._cos, self._sin = math.cos(h), math.sin(h)
        self.yaw_state = np.zeros(2)  # (psi rad from heading_deg, unwrapped; r rad/s)
        self.thruster_voltage = np.zeros(2)
        h0 = float(world.heading_deg)
        self.heading_range_deg = (h0, h0)  # (min, max) of the unwrapped true heading
        self.six = None
        if world.sixdof is not None:
            from plant.sixdof_plant import SixDofPlant

            self.six = SixDofPlant(world, self.period, substeps)
        self.fin_angles = np.zeros(4)
        self.vertical_voltage = np.zeros(2)
        if self.six is not None:
            self.state = np.array(self.six.surge_view(self.six.water_ned(0.0)[0])[0])
        else:  # compile (or load from numba's cache) the integrator now, at start-up, not
            # in the first period (a realtime deadline, a lockstep client's timeout)
            vehicle.step(self.state, np.zeros(2), 0.0, self.period, substeps=self.substeps)

    @property
    def yaw_enabled(self) -> bool:
        return self.world.yaw is not None

    @property
    def sixdof_enabled(self) -> bool:
        return self.six is not None

    def heading_deg(self) -> float:
        """True heading (deg, NOT wrapped): the scenario heading + psi (6-DOF: psi)."""
        if self.six is not None:
            return self.six.heading_deg()
        return self.world.heading_deg + math.degrees(float(self.yaw_state[0]))

    @property
    def t(self) -> float:
        """Simulated time (s): step_count * period (no accumulated rounding)."""
        return self.step_count * self.period

    def position_ned(self) -> np.ndarray:
        if self.six is not None:
            return self.six.state[:3].copy()
        x = float(self.state[vehicle.X])
        w = self.world
        return np.array([w.north_m + x * self._cos, w.east_m + x * self._sin, w.depth_m])

    def _along_hull(self, v_ned: np.ndarray) -> float:
        return float(v_ned[0] * self._cos + v_ned[1] * self._sin)

    def faults_at(self, t: float) -> plant_faults.PlantFaults:
        """The physical faults in force at ``t`` (s)."""
        return plant_faults.at(t, self.world.faults)

    def params_at(self, t: float) -> VehicleParams:
        """Vehicle parameters with the faults at ``t`` applied (buoyancy, battery limit)."""
        return self.faults_at(t).vehicle_params(self.world.params)

    def advance(self, voltages_v, thruster_v=None, vertical_v=None, fins_rad=None
                ) -> np.ndarray:
        """Integrate one control period with ``voltages_v`` [port, stbd] (V) held, and with
        yaw the lateral ``thruster_v`` [bow, stern] (V; None = 0 V); the 6-DOF vehicle
        also takes the vertical pair ``vertical_v`` (V) and ``fins_rad`` [rudder_bow,
        rudder_stern, plane_bow, plane_stern] (rad; None = 0)."""
        v = np.asarray(voltages_v, dtype=float)
        if self.six is not None:
            return self._advance_sixdof(v, thruster_v, vertical_v, fins_rad)
        if self.world.yaw is not None:
            tv = np.zeros(2) if thruster_v is None else np.asarray(thruster_v, float)
            self.yaw_state = plant_yaw.thruster_step(
                self.yaw_state, tv, float(self.state[vehicle.U_R]), self.period,
                self.world.yaw, substeps=self.substeps)
            self.thruster_voltage = tv.copy()
        pos = self.position_ned()
        water = self.world.water

        def disturbance(tt: float) -> tuple[float, float]:
            vel, acc = water(tt, pos[0], pos[1], pos[2])
            return self._along_hull(vel), self._along_hull(acc)

        kwargs = self.faults_at(self.t).step_kwargs(self.world.params)
        self.state = vehicle.step(self.state, v, self.t, self.period,
                                  plant_faults.disturbance(disturbance, self.world.faults),
                                  substeps=self.substeps, **kwargs)
        self.voltage = v.copy()
        self.step_count += 1
        if self.world.yaw is not None:
            h, (lo, hi) = self.heading_deg(), self.heading_range_deg
            self.heading_range_deg = (min(lo, h), max(hi, h))
        return self.state

    def _advance_sixdof(self, v, thruster_v, vertical_v, fins_rad) -> np.ndarray:
        zeros = np.zeros(2)
        self.thruster_voltage = zeros if thruster_v is None else np.array(thruster_v, float)
        self.vertical_voltage = zeros if vertical_v is None else np.array(vertical_v, float)
        self.fin_angles = np.zeros(4) if fins_rad is None else np.array(fins_rad, float)
        act = np.concatenate([v, self.thruster_voltage, self.vertical_voltage,
                              self.fin_angles])
        self.six.advance(self.t, act, self.faults_at(self.t))
        self.voltage = v.copy()
        self.step_count += 1
        self.state = np.array(self.six.surge_view(self.six.water_ned(self.t)[0])[0])
        h, (lo, hi) = self.heading_deg(), self.heading_range_deg
        self.heading_range_deg = (min(lo, h), max(hi, h))
        return self.state

    def _to_hull(self, v_axis: np.ndarray) -> np.ndarray:
        """A (fwd, stbd, down) vector of the station-axis frame in the yawed hull's body
        axes (rotation by psi; the identity without yaw)."""
        if self.world.yaw is None:
            return v_axis
        c, s = math.cos(float(self.yaw_state[0])), math.sin(float(self.yaw_state[0]))
        return np.array([c * v_axis[0] + s * v_axis[1], -s * v_axis[0] + c * v_axis[1],
                         v_axis[2]])

    def truth(self, shaft_current_a=(0.0, 0.0)) -> dict[str, Any]:
        """The wire ``truth`` fields at the current time."""
        w = self.world
        pos = self.position_ned()
        vel, _ = w.water(self.t, pos[0], pos[1], pos[2])
        pf = self.faults_at(self.t)
        vel = np.asarray(vel, dtype=float) + pf.current_offset_mps * np.array(
            [self._cos, self._sin, 0.0])
        if self.six is not None:
            return self._truth(pf, vel, shaft_current_a,
                               self.six.truth_fields(vel, w.water_depth_m))
        u_f = self._along_hull(vel)
        u_g = float(vehicle.ground_velocity(self.state, u_f))
        particle_body = self._to_hull(
            np.array([u_f, -vel[0] * self._sin + vel[1] * self._cos, vel[2]]))
        ground_body = self._to_hull(np.array([u_g, 0.0, 0.0]))
        r = float(self.yaw_state[1]) if self.world.yaw is not None else 0.0
        return self._truth(pf, vel, shaft_current_a, {
            "state": self.state.tolist(),
            "position_ned": pos.tolist(),
            "heading_deg": self.heading_deg() % 360.0,
            "pitch_deg": 0.0,
            "roll_deg": 0.0,
            "u_f": u_f,
            "ground_velocity_body": ground_body.tolist(),
            "water_velocity_body": (particle_body - ground_body).tolist(),
            "depth_m": w.depth_m,
            "altitude_m": w.water_depth_m - w.depth_m,
            "rates_body": [0.0, 0.0, r],
        })

    def _truth(self, pf, vel: np.ndarray, shaft_current_a, kinematics: dict[str, Any]
               ) -> dict[str, Any]:
        """The truth fields: the vehicle model's ``kinematics`` and the rest of the world."""
        w = self.world
        return {
            "t": self.t,
            "step": self.step_count,
            **kinematics,
            "voltage_v": self.voltage.tolist(),
            "shaft_current_a": list(map(float, shaft_current_a)),
            "shaft_failure": [f.value for f in pf.failures],
            "water_particle_velocity_ned": vel.tolist(),
            "temperature_c": w.temperature_c,
            "salinity_ppt": w.salinity_ppt,
            "battery_v": w.battery_v if pf.battery_v is None else pf.battery_v,
            "leak": pf.leak,
        }


@dataclass
class TimingStats:
    """Realtime pacing statistics (ms)."""

    lateness_ms: list[float] = field(default_factory=list)
    deadline_misses: int = 0

    def summary(self) -> dict[str, float | int]:
        lat = np.asarray(self.lateness_ms) if self.lateness_ms else np.zeros(1)
        return {"ticks": len(self.lateness_ms), "deadline_misses": self.deadline_misses,
                "lateness_p50_ms": float(np.percentile(lat, 50)),
                "lateness_p99_ms": float(np.percentile(lat, 99)),
                "lateness_max_ms": float(lat.max())}


class StepRefused(Exception):
    """A step request the plant refuses; carries the wire ``error`` fields."""

    def __init__(self, code: str, message: str, expected: int | None = None,
                 got: int | None = None):
        super().__init__(message)
        self.fields = {"code": code, "message": message, "expected": expected, "got": got}


class PlantServer:
    """A :class:`PlantCore` served over one Zenoh session (see the module docstring).

    Use as a context manager (opens the session and declares everything, then the
    liveliness token) and call :meth:`serve` with a stop event; :meth:`close` undeclares
    the token first and closes the session last.
    """

    def __init__(self, core: PlantCore, *, mode: str = "lockstep", vehicle_name: str = "phoenix",
                 listen: tuple[str, ...] = (), connect: tuple[str, ...] = (),
                 session_mode: str = "peer", lease_ms: int | None = None,
                 barrier_timeout_s: float = 2.0, scenario: str = "", seed: int = 0,
                 can_bus: Mapping[str, Any] | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"mode: {mode!r} is not one of {', '.join(MODES)}")
        self.core = core
        self.mode = mode
        self.keys = plant_keys(vehicle_name)
        self.listen, self.connect = tuple(listen), tuple(connect)
        self.session_mode = session_mode
        self.lease_ms = lease_for(mode) if lease_ms is None else int(lease_ms)
        self.barrier_timeout_s = barrier_timeout_s
        self.scenario, self.seed = scenario, int(seed)
        # the motor controllers' bus: ``can.Bus(**can_bus)`` (drivers.motor_can
        # parse_can_spec, e.g. socketcan can0); None: CAN over Zenoh on can/motor
        self.can_bus = None if can_bus is None else dict(can_bus)
        self.timing = TimingStats()
        self.step_errors: list[dict[str, Any]] = []
        self.session: zenoh.Session | None = None
        self._entities: list[Any] = []
        self._step_lock = threading.Lock()
        self._closing = threading.Event()  # set by close(): a waiting step gives up
        self._direct_voltage: tuple[int, np.ndarray] | None = None
        self._voltage_lock = threading.Lock()
        self.bus: can.BusABC | None = None
        self.motor: MotorNode | None = None
        self._token = None
        self._truth_pub = None
        self._can_counters: dict[str, Any] = {}
        self.steps_served = self.steps_waited_for_frames = 0

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> PlantServer:
        self.session = open_session(listen=self.listen, connect=self.connect,
                                    mode=self.session_mode, lease_ms=self.lease_ms)
        try:
            s, k = self.session, self.keys
            self._truth_pub = s.declare_publisher(
                k.truth, reliability=zenoh.Reliability.RELIABLE,
                congestion_control=zenoh.CongestionControl.BLOCK, express=True)
            self._entities.append(self._truth_pub)
            self._entities.append(s.declare_queryable(k.info, self._on_info))
            self._entities.append(s.declare_queryable(k.step, self._on_step))
            self._entities.append(s.declare_subscriber(k.voltage, self._on_voltage))
            self.bus = ZenohBus(k.can_motor, session=s) if self.can_bus is None else \
                open_can_spec(self.can_bus)
            clock = self._sim_time  # the drives' command watchdogs run on sim time
            six = self.core.sixdof_enabled
            self.motor = MotorNode(self.bus, self.core.world.params.shafts,
                                   thrusters=ThrusterNode(clock=clock)
                                   if self.core.yaw_enabled or six else None,
                                   fins=FinNode(clock=clock) if six else None, clock=clock)
            self._publish_truth()
            self._token = s.liveliness().declare_token(k.alive)
        except BaseException:
            self.close()
            raise
        return self

    @property
    def can_bus_text(self) -> str:
        """The motor controllers' bus as ``INTERFACE:CHANNEL[,key=value...]``."""
        return f"zenoh:{self.keys.can_motor}" if self.can_bus is None else \
            can_spec_text(self.can_bus)

    def _sim_time(self) -> float:
        return self.core.t

    def close(self) -> None:
        """Undeclare the token, then everything else, then close the session."""
        self._closing.set()  # a step waiting for its command frames gives up at once
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        for e in reversed(self._entities):  # (not under the lock: a callback may hold it)
            try:
                e.undeclare()
            except Exception:
                pass
        self._entities.clear()
        with self._step_lock:  # a step being served finishes before its bus goes
            if self.bus is not None:
                self._can_counters = self._can_summary()
                self.bus.shutdown()
                self.bus = None
        if self.session is not None:
            try:
                self.session.close()
            except zenoh.ZError as exc:  # e.g. a hung peer: closing times out
                print(f"phoenix-hil plant: zenoh close: {exc}", flush=True)
            self.session = None

    def __enter__(self) -> PlantServer:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ callbacks
    def hello(self) -> dict[str, Any]:
        return {"vehicle": self.keys.vehicle, "mode": self.mode, "pid": os.getpid(),
                "control_period_s": self.core.period,
                "internal_dt_s": self.core.period / self.core.substeps,
                "step": self.core.step_count, "t": self.core.t,
                "can_channel": self.keys.can_motor, "scenario": self.scenario,
                "seed": self.seed, "zid": str(self.session.zid()) if self.session else ""}

    def _on_info(self, query: zenoh.Query) -> None:
        query.reply(self.keys.info, wire.encode("hello", self.hello()))

    def _on_step(self, query: zenoh.Query) -> None:
        """Serve the step in the queryable's callback thread, waiting there for command
        frames still in flight. That thread is zenoh-python's own Python thread of this
        queryable (``indirect`` callback), not a network thread: the CAN frames it waits
        for keep arriving through the bus subscriber's thread meanwhile. (A hand-over to
        the main loop cost two more thread wake-ups per such step.)"""
        if self.mode != "lockstep":  # refused at once (the reply depends on no state)
            self.handle_step(query, threading.Event())
            return
        with self._step_lock:
            self.steps_served += 1
            self.handle_step(query, self._closing)

    def _on_voltage(self, sample: zenoh.Sample) -> None:
        try:
            msg = wire.decode(sample.payload.to_bytes(), "voltage")
        except wire.WireError as exc:
            print(f"phoenix-hil plant: refused voltage message: {exc}", flush=True)
            return
        with self._voltage_lock:
            self._direct_voltage = (msg["seq"], np.array(msg["voltage_v"]))

    # ------------------------------------------------------------------ one period
    def _voltages(self) -> np.ndarray:
        """Latest commanded voltages: CAN commands, or a direct ``voltage`` message if newer."""
        assert self.motor is not None
        self.motor.poll(0.0)
        with self._voltage_lock:
            direct, self._direct_voltage = self._direct_voltage, None
        if direct is not None:
            self.motor.set_voltages(direct[1])
        return self.motor.voltages()

    def _publish_truth(self, currents=(0.0, 0.0)) -> None:
        self._truth_pub.put(wire.encode("truth", self.core.truth(currents)))

    def period_step(self, advanced: Callable[[], None] | None = None) -> None:
        """Advance one control period with the latest voltages; publish truth and status.

        ``advanced`` (lockstep: the step reply) is called once the truth is out, before
        the status frames. The truth goes first: the device bridge, which turns it into
        the sensors' bytes, is next on a lockstep tick's path; the runner checks the
        reply while the executive's tick runs, and the motor task reads the status frames
        two stages later."""
        assert self.motor is not None
        volts = self._voltages()
        thr, fins = self.motor.thrusters, self.motor.fins
        self.core.advance(volts, None if thr is None else thr.voltages(),
                          None if thr is None else thr.vertical_voltages(),
                          None if fins is None else fins.angles())
        n = self.core.state[vehicle.N_PORT:]
        t_prev = self.core.t - self.core.period  # the faults that acted during the period
        pf = self.core.faults_at(t_prev)
        shafts = self.core.params_at(t_prev).shafts
        currents = self.motor.currents(n, shafts)
        self._publish_truth(currents)
        if advanced is not None:
            advanced()
        self.motor.report(n, [f.value for f in pf.failures], shafts, currents)

    # ------------------------------------------------------------------ lockstep
    def _check_request(self, query: zenoh.Query) -> dict[str, Any]:
        payload = query.payload
        if payload is None:
            raise StepRefused("schema", "step request without payload (a wire step_request)")
        try:
            req = wire.decode(payload.to_bytes(), "step_request")
        except wire.WireVersionError as exc:
            raise StepRefused("version", str(exc), wire.WIRE_VERSION, None) from None
        except wire.WireError as exc:
            raise StepRefused("schema", str(exc)) from None
        if self.mode != "lockstep":
            raise StepRefused("state", "plant runs in realtime mode; step requests need "
                              "--lockstep")
        expected, got = self.core.step_count + 1, req["step"]
        if got <= self.core.step_count:
            raise StepRefused("step", f"duplicate step {got}: the plant already completed step "
                              f"{self.core.step_count} and expects step {expected}",
                              expected, got)
        if got > expected:
            lost = f"step {expected}" if got == expected + 1 else f"steps {expected}..{got - 1}"
            raise StepRefused("step", f"step {got} skips ahead: the plant expects step "
                              f"{expected} ({lost} lost?)", expected, got)
        if req["command_frames"] is not None and req["command_frames"] < 0:
            raise StepRefused("schema", f"step_request.command_frames: must be >= 0 (a "
                              f"count of CAN frames), got {req['command_frames']}")
        return req

    def _await_command(self, frames: int, stop: threading.Event) -> None:
        """Wait until the CAN node has received ``frames`` command frames (StepRefused
        ``timeout`` after ``barrier_timeout_s``, naming both counts)."""
        assert self.motor is not None
        self.motor.poll(0.0)
        if self.motor.has_received(frames):
            return
        self.steps_waited_for_frames += 1
        deadline = time.monotonic() + self.barrier_timeout_s
        while not self.motor.has_received(frames):
            left = deadline - time.monotonic()
            if left <= 0 or stop.is_set():
                m = self.motor
                thr = "" if m.thrusters is None else f", thrusters {m.thrusters.cmd_counter}"
                raise StepRefused("timeout", f"command frame {frames} did not arrive on "
                                  f"{self.keys.can_motor} within {self.barrier_timeout_s} s "
                                  f"({m.command_frames} command frames received; last "
                                  f"counters: {m.cmd_counter}{thr})",
                                  frames, m.command_frames)
            self.motor.poll(min(left, 0.05))

    def handle_step(self, query: zenoh.Query, stop: threading.Event) -> None:
        """Serve one step request (reply or error reply; never raises for a bad request)."""
        try:
            req = self._check_request(query)
            if req["command_frames"] is not None:
                self._await_command(req["command_frames"], stop)
            self.period_step(lambda: self._reply_step(query))
        except StepRefused as exc:
            self.step_errors.append(exc.fields)
            print(f"phoenix-hil plant: refused step: {exc}", flush=True)
            query.reply_err(wire.encode("error", exc.fields))
        finally:
            query.drop()  # finalise the query now: the requester's get completes at once

    def _reply_step(self, query: zenoh.Query) -> None:
        """The ``step_reply`` of the step just advanced."""
        assert self.motor is not None
        reply = {"step": self.core.step_count, "t": self.core.t,
                 "command_frames": self.motor.command_frames,
                 "command_seq": self.motor.last_command_counter()}
        # express: zenoh's tx queue holds a non-express message up to its batching
        # time_limit (1 ms) for company; the runner waits on this reply
        query.reply(self.keys.step, wire.encode("step_reply", reply), express=True)

    def serve_lockstep(self, stop: threading.Event) -> None:
        """Steps are served in the queryable's callback (:meth:`_on_step`): wait for
        ``stop`` (checked every second too: a signal handler sets it)."""
        while not stop.wait(1.0):
            pass

    # ------------------------------------------------------------------ realtime
    def serve_realtime(self, stop: threading.Event, duration_s: float | None = None) -> None:
        """Period k ends at t0 + k*T (CLOCK_MONOTONIC, absolute: no drift); sleep to it with
        clock_nanosleep (:func:`firmware_sim.rt.sleep_until`), step, publish."""
        from firmware_sim.rt import sleep_until

        period_ns = round(self.core.period * 1e9)
        t0 = time.monotonic_ns()
        k = 0
        while not stop.is_set():
            k += 1
            deadline = t0 + k * period_ns
            woke = sleep_until(deadline) if deadline > time.monotonic_ns() else \
                time.monotonic_ns()
            if stop.is_set():
                break
            self.timing.lateness_ms.append((woke - deadline) / 1e6)
            self.period_step()
            if time.monotonic_ns() > deadline + period_ns:
                self.timing.deadline_misses += 1
            if duration_s is not None and self.core.t >= duration_s - 1e-9:
                break

    def serve(self, stop: threading.Event, duration_s: float | None = None) -> None:
        """Run until ``stop`` is set (or, realtime, until ``duration_s`` of sim time)."""
        from firmware_sim.rt import freeze_heap

        freeze_heap()  # start-up is over: a full collection would walk it for ~100 ms
        if self.mode == "lockstep":
            self.serve_lockstep(stop)
        else:
            self.serve_realtime(stop, duration_s)

    def summary(self) -> dict[str, Any]:
        """Counters for the run's summary (steps, refused steps, CAN, timing; ``yaw`` with
        yaw on)."""
        out: dict[str, Any] = {"mode": self.mode, "steps": self.core.step_count,
                               "t": self.core.t, "step_errors": len(self.step_errors),
                               "steps_served": self.steps_served,
                               "steps_waited_for_frames": self.steps_waited_for_frames}
        if self.mode == "realtime":
            out.update(self.timing.summary())
        out["can"] = self._can_summary() if self.bus is not None else self._can_counters
        out["can_bus"] = self.can_bus_text
        if self.core.sixdof_enabled:
            lo, hi = self.core.heading_range_deg
            y = self.core.six.state
            out["sixdof"] = {"position_ned": y[:3].tolist(),
                             "attitude_deg": np.degrees(y[3:6]).tolist(),
                             "heading_min_deg": lo, "heading_max_deg": hi,
                             "thruster_v": self.core.thruster_voltage.tolist(),
                             "vertical_v": self.core.vertical_voltage.tolist(),
                             "fins_rad": self.core.fin_angles.tolist()}
        if self.core.yaw_enabled:
            lo, hi = self.core.heading_range_deg
            out["yaw"] = {"heading_deg": self.core.heading_deg() % 360.0,
                          "heading_min_deg": lo, "heading_max_deg": hi,
                          "thruster_v": self.core.thruster_voltage.tolist()}
        return out

    def _can_summary(self) -> dict[str, Any]:
        assert self.bus is not None and self.motor is not None
        counters = getattr(self.bus, "counters", None)  # ZenohBus counts its frames
        return {**(counters() if counters else {}), **self.motor.counters()}
