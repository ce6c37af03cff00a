"""The Phoenix's executive configuration: the QNX mission side and the OS-9 execution side.

Mission computer (PC-104, QNX; dissertation VIII.Z, Fig. 8.1): the sensor processes
(``dvl``, ``adv``, ``compass``, ``aux``), the navigation filter (``navigation``), the safety
monitor (``safety``, firmware_sim.tasks.safety: its ``safety_use`` degrades the DCC's
channels, its ``safety_thrust_ok`` stops the motors), the DCC (``dcc``) and the logger.
Execution computer (GESPAC, OS-9): its clock drives the 8 Hz loop;
``motor`` turns the commanded propeller speed into shaft voltages and sends them to the motor
controllers (CAN here). Stages follow from the data flow (firmware_sim.computers): sensors
(parallel) -> navigation, safety -> dcc -> motor -> logger.

Every bus field below has a unit, a writer and a doc string; :func:`phoenix_config` builds
the :class:`~firmware_sim.computers.ExecutiveConfig` from plain parameters (the HIL runner
computes them from a scenario; the firmware never imports the plant).

Heading hold at hover (``phoenix_config(heading=...)``; None, the default, leaves the wiring
above unchanged): the mission computer adds ``heading_mission`` (the commanded-heading
schedule) and ``heading`` (firmware_sim.tasks.heading: compass -> gyro-offset correction ->
PD on the wrapped error -> yaw moment -> lateral tunnel-thruster volts ``thruster_cmd_v``),
and the execution computer's ``motor`` task sends them too (``thrusters=True``: THRUSTER_CMD
on its CAN bus, in the same transmission and with the same counter as the motor pair; 0 V
on an abort), with the fields of :data:`HEADING_FIELDS`.

``link_expect`` is the one field no firmware task writes: the HIL runner writes it before it
releases a lockstep tick (the number of bytes the device bridge put on each serial line for
that tick, order :data:`firmware_sim.tasks.serial_sensor.LINK_NAMES`, then ``sonar`` when
the sonar is wired); in realtime it stays invalid and the sensor tasks read whatever arrived.

Scanning sonar (``phoenix_config(sonar=...)``; None, the default, changes nothing): the
mission computer adds ``sonar`` (firmware_sim.tasks.sonar: the head's line -> pings ->
turns -> clusters -> centroids north/east, :data:`~firmware_sim.tasks.sonar.SONAR_FIELDS`)
on ``ports["sonar"]``, and ``link_expect`` gets a seventh element.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from firmware_sim.computers import ClockSpec, Computer, ExecutiveConfig, TaskSpec
from firmware_sim.schema import Field
from firmware_sim.tasks.motor import MotorOutputTask
from firmware_sim.tasks.safety import OVERRIDE, SAFETY_FIELDS
from firmware_sim.tasks.sensors import CAPACITY
from firmware_sim.tasks.serial_sensor import LINK_EXPECT, LINK_NAMES

_WRITER = {"dvl": "dvl", "adv": "adv", "tcm2": "compass", "depth": "aux", "leak": "aux",
           "battery": "aux"}


def _link_fields(name: str, capacity: int | None = None, writer: str | None = None
                 ) -> tuple[Field, ...]:
    w = writer or _WRITER[name]
    return (
        Field(f"{name}_raw", "u1", (capacity or CAPACITY[name],), "byte", w,
              f"raw bytes read from the {name} serial line this tick (zero-padded)"),
        Field(f"{name}_raw_n", "i4", (), "byte", w, f"number of valid bytes in {name}_raw"),
        Field(f"{name}_frames_ok", "i8", (), "frame", w, f"{name} frames decoded (cumulative)"),
        Field(f"{name}_frames_bad", "i8", (), "frame", w,
              f"{name} frames rejected (checksum/length; cumulative)"),
        Field(f"{name}_bytes", "i8", (), "byte", w, f"{name} bytes read (cumulative)"),
    )


def _link_expect(n: int) -> Field:
    return Field(LINK_EXPECT, "i4", (n,), "byte", "hil",
                 "lockstep only: bytes the device bridge wrote this tick per line "
                 f"({', '.join(LINK_NAMES[:n])}{', sonar' if n > len(LINK_NAMES) else ''}); "
                 "written by the HIL runner, not a firmware task")


PHOENIX_FIELDS: tuple[Field, ...] = (
    _link_expect(len(LINK_NAMES)),
    *_link_fields("dvl"),
    Field("dvl_vel_body", "f8", (3,), "m/s", "dvl",
          "DVL bottom track: vehicle over ground, body (fwd, stbd, down); NaN without lock"),
    Field("dvl_valid", "b1", (), "", "dvl", "DVL bottom lock"),
    Field("dvl_altitude_m", "f8", (), "m", "dvl", "DVL altitude above the seabed"),
    *_link_fields("adv"),
    Field("adv_vel_body", "f8", (3,), "m/s", "adv",
          "ADV: water relative to the probe, body (fwd, stbd, down); u_r = -x"),
    *_link_fields("tcm2"),
    Field("compass_heading_deg", "f8", (), "deg", "compass", "TCM2 heading (magnetic)"),
    Field("compass_pitch_deg", "f8", (), "deg", "compass", "TCM2 pitch, bow up positive"),
    Field("compass_roll_deg", "f8", (), "deg", "compass", "TCM2 roll, starboard down positive"),
    *_link_fields("depth"), *_link_fields("leak"), *_link_fields("battery"),
    Field("depth_m", "f8", (), "m", "aux", "depth cell, positive down (NaN over range)"),
    Field("leak", "b1", (), "", "aux", "leak detector wet"),
    Field("battery_v", "f8", (), "V", "aux", "battery bus voltage"),
    Field("nav_x", "f8", (), "m", "navigation",
          "dead-reckoned position along the station axis (DVL x compass), 8 Hz"),
    Field("nav_u_g", "f8", (), "m/s", "navigation", "held DVL velocity along the station axis"),
    Field("nav_dvl_ok", "b1", (), "", "navigation", "last DVL sample had bottom lock"),
    Field("n_cmd", "f8", (), "rev/s", "dcc", "commanded propeller speed (both shafts)"),
    Field("est_x", "f8", (), "m", "dcc", "EKF position X"),
    Field("est_u_r", "f8", (), "m/s", "dcc", "EKF relative velocity u_r"),
    Field("est_F", "f8", (), "m/s^2", "dcc", "EKF propulsion force per unit mass F"),
    Field("est_u_f", "f8", (), "m/s", "dcc", "EKF water-particle velocity u_f"),
    Field("dcc_fused", "i4", (), "", "dcc", "channels fused: bit0 nav, bit1 ADV, bit2 DVL"),
    Field("prop_voltage", "f8", (2,), "V", "motor", "shaft voltages sent [port, stbd]",
          safe=0.0),
    Field("volt_saturated", "b1", (2,), "", "motor", "voltage map hit the 24 V limit"),
    Field("motor_cmd_seq", "i4", (), "", "motor", "CAN command counter sent this tick"),
    Field("can_cmd_frames", "i8", (), "frame", "motor",
          "CAN command frames (MOTOR_CMD_*, THRUSTER_CMD) that left the CAN fault layer, "
          "cumulative (= can_sent without CAN faults): the plant's lockstep barrier waits "
          "until it has received this many"),
    Field("shaft_speed_rps", "f8", (2,), "rev/s", "motor", "motor status: shaft speed"),
    Field("shaft_current_a", "f8", (2,), "A", "motor", "motor status: armature current"),
    Field("can_sent", "i8", (), "frame", "motor",
          "CAN command frames sent (cumulative, before the CAN fault layer)"),
    Field("can_status_rx", "i8", (), "frame", "motor", "CAN status frames received"),
    Field("can_status_lost", "i8", (), "frame", "motor", "CAN status frames lost (gaps)"),
    *SAFETY_FIELDS,
    OVERRIDE,
)


HEADING_FIELDS: tuple[Field, ...] = (
    Field("heading_cmd_deg", "f8", (), "deg", "heading_mission",
          "commanded heading (true) from the mission's time schedule"),
    Field("heading_deg_corrected", "f8", (), "deg", "heading",
          "compass heading with the calibrated gyro offset applied, [0, 360)"),
    Field("heading_error_deg", "f8", (), "deg", "heading",
          "command - heading wrapped to (-180, 180]: positive = turn to starboard"),
    Field("heading_rate_deg_s", "f8", (), "deg/s", "heading",
          "yaw rate estimated from successive headings (low-passed)"),
    Field("yaw_moment_cmd_nm", "f8", (), "N m", "heading",
          "commanded yaw moment, positive bow to starboard"),
    Field("thruster_cmd_v", "f8", (2,), "V", "heading",
          "lateral tunnel thruster volts [bow, stern], positive = thrust to starboard"),
    Field("heading_saturated", "b1", (), "", "heading", "moment or thruster volts limited"),
    Field("thruster_voltage", "f8", (2,), "V", "motor",
          "THRUSTER_CMD volts sent [bow, stern] (counter = motor_cmd_seq)", safe=0.0),
)


MISSION_FIELDS: tuple[Field, ...] = (
    Field("nav_xy", "f8", (2,), "m", "navigation",
          "dead-reckoned position [x, y] in the mission's reference frame (x along the "
          "initialised reference heading, y to starboard of it)"),
    Field("nav_heading_deg", "f8", (), "deg", "navigation",
          "heading (true) with the directional-gyro offset applied, as navigation used it"),
    Field("mission_mode", "i4", (), "", "heading_mission",
          "mission mode: 0 idle, 1 time leg, 2 waypoint, 3 station, 4 done, 5 aborted"),
    Field("mission_leg", "i4", (), "", "heading_mission", "index of the leg being flown"),
    Field("mission_n_cmd", "f8", (), "rev/s",
          "heading_mission", "the leg's shaft speed (NaN in a station leg: the DCC's)"),
    Field("depth_cmd_m", "f8", (), "m", "heading_mission", "commanded depth, positive down"),
    Field("mission_target", "f8", (2,), "m", "heading_mission",
          "waypoint or station point [x, y], reference frame (NaN in a time leg)"),
    Field("mission_dist_m", "f8", (), "m", "heading_mission", "distance to mission_target"),
    Field("rudder_cmd_rad", "f8", (), "rad", "heading",
          "bow and stern rudders (deflected together), positive = bow to starboard",
          safe=0.0),
    Field("heading_on_rudders", "b1", (), "", "heading",
          "heading held on the rudders (at speed), not the tunnel thrusters"),
    Field("plane_cmd_rad", "f8", (), "rad", "depth",
          "bow and stern planes (deflected together), positive = bow up", safe=0.0),
    Field("vthruster_cmd_v", "f8", (2,), "V", "depth",
          "vertical tunnel thruster volts [bow, stern], positive = thrust down"),
    Field("depth_error_m", "f8", (), "m", "depth", "depth - commanded depth"),
    Field("pitch_cmd_deg", "f8", (), "deg", "depth",
          "pitch commanded by the depth loop on the planes (NaN on the thrusters)"),
    Field("depth_on_planes", "b1", (), "", "depth",
          "depth held on the planes (at speed), not the vertical thrusters"),
    Field("fin_angle_rad", "f8", (4,), "rad", "motor",
          "FIN_CMD sent [rudder_bow, rudder_stern, plane_bow, plane_stern]", safe=0.0),
    Field("vthruster_voltage", "f8", (2,), "V", "motor",
          "VTHRUSTER_CMD volts sent [bow, stern]", safe=0.0),
)
"""The fields of a mission (``phoenix_config(mission=...)``), besides HEADING_FIELDS."""

MOTOR_TASK = "firmware_sim.tasks.motor:MotorOutputTask"
HEADING_TASK = "firmware_sim.tasks.heading:HeadingTask"
"""The heading autopilot task class of :func:`phoenix_config` (``heading["autopilot"]``)."""


MISSION_TASK = "firmware_sim.tasks.mission:MissionTask"
MISSION_NAV_TASK = "firmware_sim.tasks.mission:MissionNavigationTask"
MISSION_DCC_TASK = "firmware_sim.tasks.mission:MissionDccTask"
SCRIPT_MANAGER_KEYS = ("legs", "reference_deg", "on_timeout", "model", "events_path")
DEPTH_TASK = "firmware_sim.tasks.depth:DepthTask"
SCRIPT_HEADING_KEYS = ("offset_deg", "offset_sign", "shortest_turn", "rudder", "smc",
                       "switch_speed_mps")


def _script_heading(script: Mapping[str, Any], heading: Mapping[str, Any]) -> dict[str, Any]:
    """The ``heading`` of :func:`_heading_tasks` for a mission ``script``: the mission
    manager in the heading_mission slot, the sliding-mode law, the script's gyro offset,
    shortest-turn switch, rudder data and reference."""
    known = set(SCRIPT_MANAGER_KEYS) | set(SCRIPT_HEADING_KEYS) | {"depth"}
    unknown = sorted(set(script) - known)
    if unknown:
        raise ValueError(f"script: unknown key(s) {unknown}; known: {sorted(known)}")
    for key in ("legs", "reference_deg", "rudder", "depth"):
        if key not in script:
            raise ValueError(f"script: {key!r} is required")
    return {**dict(heading), "law": "smc", "mission": MISSION_TASK,
            "mission_params": {k: script[k] for k in SCRIPT_MANAGER_KEYS if k in script},
            "reference_deg": float(script["reference_deg"]),
            **{k: script[k] for k in SCRIPT_HEADING_KEYS if k in script}}


def _heading_tasks(heading: Mapping[str, Any], motor: Mapping[str, Any]
                   ) -> tuple[list[TaskSpec], TaskSpec]:
    """The mission TaskSpecs of the heading hold and the motor task's TaskSpec with the
    thrusters (``motor``: its params). ``heading``: ``schedule``
    [[t_s, deg], ...] (required), ``design`` {inertia_kg_m2, damping_n_m_s} (required),
    optional ``thrusters`` {arms_m, force_ref_n, ref_v, limit_v}, ``wn_rad_s``, ``zeta``,
    ``offset_deg``, ``offset_sign``, ``rate_tau_s``, ``autopilot`` (the task class,
    default :data:`HEADING_TASK`), ``mission`` / ``mission_params`` (the class and keyword
    arguments of the ``heading_mission`` task that writes ``heading_cmd_deg``; default the
    time schedule, e.g. ``firmware_sim.tasks.seaway:SeawayHeadingTask`` to head into the
    waves); the thruster volts go out through the motor task (see :func:`phoenix_config`)."""
    known = {"schedule", "design", "thrusters", "wn_rad_s", "zeta", "offset_deg",
             "offset_sign", "rate_tau_s", "autopilot", "mission", "mission_params", "law",
             "smc", "rudder", "switch_speed_mps", "shortest_turn", "reference_deg"}
    unknown = sorted(set(heading) - known)
    if unknown:
        raise ValueError(f"heading: unknown key(s) {unknown}; known: {sorted(known)}")
    for key in ("schedule", "design"):
        if key not in heading:
            raise ValueError(f"heading: {key!r} is required")
    params = {k: v for k, v in heading.items()
              if k not in ("schedule", "autopilot", "mission", "mission_params")}
    th = dict(heading.get("thrusters") or {})
    schedule = {"schedule": [list(map(float, r)) for r in heading["schedule"]]}
    mission_spec = (TaskSpec("heading_mission", heading["mission"],
                             dict(heading.get("mission_params") or {}))
                    if heading.get("mission") else
                    TaskSpec("heading_mission", "firmware_sim.tasks.heading:HeadingMissionTask",
                             schedule))
    h_cls = heading.get("autopilot", HEADING_TASK)
    if heading.get("law") == "smc":
        from firmware_sim.tasks.heading import HeadingTask as H

        h_spec = TaskSpec("heading", h_cls, params, consumes=H.consumes + H.MISSION_CONSUMES,
                          produces=H.produces + H.MISSION_PRODUCES)
    else:
        h_spec = TaskSpec("heading", h_cls, params)
    mission = [mission_spec, h_spec]
    task = MotorOutputTask
    motor_spec = TaskSpec("motor", MOTOR_TASK,
                          {**dict(motor), "thrusters": True,
                           "thruster_limit_v": float(th.get("limit_v", 24.0))},
                          consumes=task.consumes + task.THRUSTER_CONSUMES,
                          produces=task.produces + task.THRUSTER_PRODUCES)
    return mission, motor_spec


def phoenix_config(*, mode: str, ports: Mapping[str, str], dcc: Mapping[str, Any],
                   motor: Mapping[str, Any], sensors: Mapping[str, Any] | None = None,
                   nav: Mapping[str, Any] | None = None, log: str | None = None,
                   safety: Mapping[str, Any] | None = None,
                   heading: Mapping[str, Any] | None = None,
                   sonar: Mapping[str, Any] | None = None,
                   script: Mapping[str, Any] | None = None,
                   dcc_task: str = "firmware_sim.tasks.dcc:DccTask",
                   configure: bool = True, period: float = 0.125,
                   clock_priority: int | None = None, task_priority: int | None = None,
                   lockstep_timeout: float = 10.0, start_timeout: float = 30.0
                   ) -> ExecutiveConfig:
    """The Phoenix wiring.

    ``ports``: pyserial URL per line name (:data:`LINK_NAMES`). ``sensors``: optional
    ``{"dvl": {...}, "adv": {...}, "compass": {...}, "aux": {...}}`` extra task params (rates,
    ranges). ``nav``: NavigationTask params; ``dcc``: DccTask params; ``motor``:
    MotorOutputTask params (``maps``, ``can``). ``log``: MCAP path (adds the logger).
    ``safety``: SafetyTask params (``policy``, ``events_path``). ``heading``: the heading
    hold at hover (see :func:`_heading_tasks`; None: not wired, fields not declared).
    ``sonar``: SonarTask params (range_m, step_deg, threshold, min_cells, max_cells,
    origin_ne, axis_heading_deg) with its line ``ports["sonar"]`` (None: not wired).
    ``script``: a mission (firmware_sim.tasks.mission; needs ``heading`` for the
    autopilot's design data, whose law becomes the sliding mode): {"legs": [...],
    "reference_deg", "on_timeout", "events_path", "model", "offset_deg", "offset_sign",
    "shortest_turn", "rudder", "smc", "switch_speed_mps", "depth"} (``depth``: the
    DepthTask's params, required): the navigation slot
    dead-reckons x, y (MissionNavigationTask); the heading_mission slot is the mission
    manager (MissionTask), listed before the dcc slot (MissionDccTask: the leg's shaft
    speed, or the DCC on station), the heading autopilot after it; fields
    :data:`MISSION_FIELDS` besides :data:`HEADING_FIELDS`; the depth autopilot after the
    heading's; the motor task also sends VTHRUSTER_CMD and FIN_CMD (``fins``).
    ``configure``: set the instruments up through their command mode (False for replay).
    ``dcc_task``: the controller task class in the ``dcc`` slot (the open-loop
    identification input is ``firmware_sim.tasks.open_loop:OpenLoopTask``).
    """
    missing = [n for n in LINK_NAMES if n not in ports]
    if missing:
        raise ValueError(f"ports: no serial URL for {missing}")
    sensors = dict(sensors or {})
    common = {"mode": mode, "configure": configure}
    mission = [
        TaskSpec("dvl", "firmware_sim.tasks.sensors:DvlTask",
                 {"url": ports["dvl"], **common, **sensors.get("dvl", {})}),
        TaskSpec("adv", "firmware_sim.tasks.sensors:AdvTask",
                 {"url": ports["adv"], **common, **sensors.get("adv", {})}),
        TaskSpec("compass", "firmware_sim.tasks.sensors:CompassTask",
                 {"url": ports["tcm2"], **common, **sensors.get("compass", {})}),
        TaskSpec("aux", "firmware_sim.tasks.sensors:AuxTask",
                 {"urls": {n: ports[n] for n in ("depth", "leak", "battery")}, **common,
                  **sensors.get("aux", {})}),
        TaskSpec("navigation", "firmware_sim.tasks.navigation:NavigationTask", dict(nav or {})),
        TaskSpec("safety", "firmware_sim.tasks.safety:SafetyTask", dict(safety or {})),
        TaskSpec("dcc", dcc_task, dict(dcc)),
    ]
    motor_params = {"mode": mode, **dict(motor)}
    execution = [TaskSpec("motor", MOTOR_TASK, motor_params)]
    fields = PHOENIX_FIELDS
    if script is not None:
        if heading is None:
            raise ValueError("script: a mission needs heading (the autopilot's design data)")
        heading = _script_heading(script, heading)
        mission[4] = TaskSpec("navigation", MISSION_NAV_TASK, {
            "reference_deg": float(script["reference_deg"]),
            **{k: script[k] for k in ("offset_deg", "offset_sign") if k in script}})
        mission[6] = TaskSpec("dcc", MISSION_DCC_TASK,
                              {**dict(dcc), "reference_deg": float(script["reference_deg"])})
    if heading is not None:
        h_mission, execution[0] = _heading_tasks(heading, motor_params)
        if script is not None:  # the manager before the dcc slot, the autopilots after it
            mission[6:6] = h_mission[:1]
            mission += [*h_mission[1:], TaskSpec("depth", DEPTH_TASK, dict(script["depth"]))]
            m = execution[0]
            task = MotorOutputTask
            execution[0] = replace(m, params={**m.params, "fins": True},
                                   consumes=m.consumes + task.FIN_CONSUMES,
                                   produces=m.produces + task.FIN_PRODUCES)
            fields = PHOENIX_FIELDS + HEADING_FIELDS + MISSION_FIELDS
        else:
            mission += h_mission
            fields = PHOENIX_FIELDS + HEADING_FIELDS
    if sonar is not None:
        from firmware_sim.tasks import sonar as sonar_task

        if "sonar" not in ports:
            raise ValueError("ports: no serial URL for ['sonar'] (the sonar is wired)")
        mission.append(TaskSpec("sonar", "firmware_sim.tasks.sonar:SonarTask",
                                {"url": ports["sonar"], **common, **dict(sonar)}))
        fields = tuple(_link_expect(len(LINK_NAMES) + 1) if f.name == LINK_EXPECT else f
                       for f in fields) + _link_fields("sonar", sonar_task.CAPACITY, "sonar") \
            + sonar_task.SONAR_FIELDS
    if log:
        mission.append(TaskSpec("logger", "firmware_sim.logger:McapLogger", {"path": log}))
    return ExecutiveConfig(
        fields=fields,
        computers=(Computer("mission", tuple(mission)), Computer("execution", tuple(execution))),
        clock=ClockSpec(period=period, computer="execution", priority=clock_priority),
        mode=mode, task_priority=task_priority, lockstep_timeout=lockstep_timeout,
        start_timeout=start_timeout,
    )
