"""The motor-output task (OS-9 execution side): commanded propeller speed -> per-shaft motor
voltage (cubic :class:`firmware_sim.control.voltage_map.VoltageMap`) -> CAN frames; with the
heading hold also the lateral tunnel thrusters' volts -> THRUSTER_CMD (the execution
computer's one CAN node drives every actuator, as the GESPAC did).

The maps are fitted in ``__init__`` from (voltage, shaft speed) pairs handed in through the
configuration (``maps = {"port": {"voltages": [...], "speeds": [...]}, "stbd": ...}``; the
firmware never imports the plant - the HIL side measures the pairs), as the dissertation
fitted them with polyfit from bench data (IV.E). Each tick the task sends one
``MOTOR_CMD_PORT``/``MOTOR_CMD_STBD`` pair (drivers/motor.dbc, :class:`MotorCommander`,
one shared 8-bit counter, +1 per tick) and, with ``thrusters=True``, one ``THRUSTER_CMD``
([bow, stern] V from the heading autopilot's ``thruster_cmd_v``, same counter) on a
python-can bus built from ``can`` (default the CAN-over-Zenoh interface ``zenoh``;
``{"interface": "socketcan", "channel": "can0"}`` drives real hardware; on the Zenoh bus
``setup`` waits up to ``peer_timeout_s`` until the motor controllers subscribe, since a
frame nobody hears yet is dropped: :func:`drivers.motor_can.open_can_bus`). It then reads
the motor controllers' status frames: in ``lockstep`` it waits (``status_timeout_s``) until
both shafts' status frames of the plant step that just ended have arrived (one per shaft
per step; the step used the previous tick's command), so the status fields are the same in
every run; in ``realtime`` it takes what has arrived.

An abort of the safety monitor (``safety_thrust_ok`` False) commands 0 V on both shafts and
both thrusters; so does a thruster command that is not there (invalid, NaN); a thruster
command beyond ``thruster_limit_v`` is an error of the autopilot (ValueError), not clipped.
On stop the task sends 0 V on every actuator. With ``fins=True`` (a mission on the 6-DOF
vehicle) it also sends VTHRUSTER_CMD (the vertical tunnel thrusters, ``vthruster_cmd_v``
of the depth autopilot) and FIN_CMD (both rudders at ``rudder_cmd_rad``, both planes at
``plane_cmd_rad``) in the same transmission; 0 on an abort or stop.

Link faults (target ``can``, :mod:`hil.faults`): ``can_faults`` (``FaultSpec.as_dict()``
dicts) wrap the task's bus in :class:`drivers.fault_injection.FaultyBus` with the generator
``target_rng("can", fault_seed)`` and the tick's sim time (s) as its clock: commands out and
status frames in are both faulted, deterministically per seed. All command frames of one
period (same counter: the motor pair and the thruster frame) are one transmission - kept,
dropped or delayed together; ``garbage`` flips bits per frame. Lockstep stays
deadlock-free because the plant's barrier counts frames, not counters:

* ``can_cmd_frames`` is the cumulative number of command frames that LEFT the fault layer
  (handed to the real bus; a delayed frame counts when it is released, a dropped one never).
  The runner sends it with the step request; the plant waits until its CAN node has
  received that many command frames, whatever their content - a bit flip in a Counter or
  Voltage byte leaves the count intact (the plant applies the corrupted command as it came,
  and its counter statistics show the damage);
* the status wait counts the status frames that ARRIVED at the transceiver (before the
  faults), so it never waits for frames its own fault layer dropped or holds back, nor for
  an echo of a command that never went out.

Bus: ``prop_voltage`` V [port, stbd] (safe value 0: on stop the task commands 0 V on the
wire too), ``volt_saturated`` [2] (the 24 V limit clipped), ``motor_cmd_seq`` (the counter
this tick's commands carry), ``can_cmd_frames`` (above), ``shaft_speed_rps`` /
``shaft_current_a`` [2] from the status frames, ``can_sent`` (command frames the task sent,
before the faults), ``can_status_rx`` (status frames received after the faults),
``can_status_lost`` (counter gaps); with thrusters ``thruster_voltage`` [bow, stern] V sent
(safe 0). :meth:`stats` (also written as JSON to ``stats_path`` at stop, for the run
summary) adds the fault layer's counters.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

from firmware_sim.bus import Sample
from firmware_sim.safety import gate_thrust
from firmware_sim.task import Task, Tick

SHAFTS = ("port", "stbd")
MODES = ("realtime", "lockstep")
CAN_KINDS = ("off", "garbage", "slow", "delayed", "intermittent")
"""Fault kinds the motor task applies to its CAN link (drivers.fault_injection.FaultyBus)."""


class MotorOutputTask(Task):
    """rpm -> volts -> CAN (module docstring)."""

    consumes = ("n_cmd", "safety_thrust_ok")
    produces = ("prop_voltage", "volt_saturated", "motor_cmd_seq", "can_cmd_frames",
                "shaft_speed_rps", "shaft_current_a", "can_sent", "can_status_rx",
                "can_status_lost")
    THRUSTER_CONSUMES = ("thruster_cmd_v",)
    """What a task with ``thrusters=True`` reads besides :attr:`consumes`."""
    THRUSTER_PRODUCES = ("thruster_voltage",)
    """What a task with ``thrusters=True`` writes besides :attr:`produces`."""
    FIN_CONSUMES = ("rudder_cmd_rad", "plane_cmd_rad", "vthruster_cmd_v")
    """What a task with ``fins=True`` (a mission on the 6-DOF vehicle) reads besides."""
    FIN_PRODUCES = ("fin_angle_rad", "vthruster_voltage")
    """What a task with ``fins=True`` writes besides."""

    def __init__(self, maps: Mapping[str, Mapping[str, Any]], can: Mapping[str, Any] | None = None,
                 mode: str = "realtime", degree: int = 3, v_limit: float = 24.0,
                 status_timeout_s: float = 2.0, peer_timeout_s: float = 60.0,
                 can_faults: Sequence[Mapping[str, Any]] = (), fault_seed: int = 0,
                 stats_path: str | None = None, thrusters: bool = False,
                 thruster_limit_v: float = 24.0, fins: bool = False,
                 fin_limit_rad: float = 0.4) -> None:
        from drivers.fault_injection import FaultSpec
        from firmware_sim.control.voltage_map import VoltageMap

        if mode not in MODES:
            raise ValueError(f"mode: {mode!r} is not one of {MODES}")
        missing = [s for s in SHAFTS if s not in maps]
        if missing:
            raise ValueError(f"maps: no (voltage, speed) data for shaft(s) {missing}")
        self.maps = {s: VoltageMap.fit(maps[s]["voltages"], maps[s]["speeds"], degree, v_limit)
                     for s in SHAFTS}
        self.can_cfg = dict(can or {"interface": "zenoh"})
        self.mode = mode
        self.status_timeout_s = float(status_timeout_s)
        self.peer_timeout_s = float(peer_timeout_s)
        self.faults = tuple(FaultSpec.from_dict(d, i) for i, d in enumerate(can_faults))
        for f in self.faults:
            if f.target != "can" or f.kind not in CAN_KINDS:
                raise ValueError(f"can_faults: {f.label()} is not a CAN link fault (target "
                                 f"can, kinds {', '.join(CAN_KINDS)})")
        self.fault_seed = int(fault_seed)
        self.stats_path = stats_path
        if not isinstance(thrusters, bool):
            raise ValueError(f"thrusters: true or false, got {thrusters!r}")
        if not (math.isfinite(thruster_limit_v) and 0 < thruster_limit_v <= 30.0):
            raise ValueError(f"thruster_limit_v: must be in (0, 30] V (the frame's range), "
                             f"got {thruster_limit_v!r}")
        self.thrusters = thrusters
        self.thruster_limit_v = float(thruster_limit_v)
        if not isinstance(fins, bool) or (fins and not thrusters):
            raise ValueError(f"fins: true (with thrusters) or false, got {fins!r}")
        if not (math.isfinite(fin_limit_rad) and 0 < fin_limit_rad <= 1.0):
            raise ValueError(f"fin_limit_rad: must be in (0, 1] rad (the frame's range), "
                             f"got {fin_limit_rad!r}")
        self.fins, self.fin_limit_rad = fins, float(fin_limit_rad)
        self.bus_can = None
        self.faulty = None
        self.cmd = None
        self.sent_seq: int | None = None
        self.frames_sent = 0  # command frames handed to the fault layer (or the bus)
        self.frames_out = 0  # command frames that left the fault layer (the barrier's count)
        self._t = 0.0  # sim time of the current tick (s): the fault layer's clock
        self._arrived = dict.fromkeys(SHAFTS, 0)  # status frames at the transceiver
        self._steps = 0  # lockstep: plant steps that ended before this tick

    def setup(self) -> None:
        from drivers.motor_can import MotorCommander, open_can_bus

        self.bus_can = open_can_bus(self.can_cfg, self.peer_timeout_s)
        self.cmd = MotorCommander(self.bus_can)
        # acceptance filter: this node hears the motor controllers' status frames only (not
        # any other node's frames on the same bus), so the fault layer's decisions depend
        # on the status stream alone (deterministic per seed)
        self.bus_can.set_filters([{"can_id": i, "can_mask": 0x7FF, "extended": False}
                                  for i in self.cmd.codec.status_ids])
        if self.faults:
            from drivers.fault_injection import FaultyBus, target_rng

            self.faulty = FaultyBus(self.bus_can, self.faults,
                                    target_rng("can", self.fault_seed), clock=lambda: self._t,
                                    group=self._transmission, on_receive=self._arrival,
                                    on_sent=self._left_layer)
            self.bus_can = self.faulty
            self.cmd.bus = self.faulty

    # -- what crossed the fault layer ---------------------------------------------------------
    def _transmission(self, msg) -> tuple[str, int] | None:
        """The command frames of one period share a counter: one transmission (so do both
        shafts' status frames of one plant step)."""
        c = self.cmd.codec
        if c.is_command_frame(msg):
            cmd = c.decode_command(msg) or c.decode_thruster(msg) or c.decode_fins(msg)
            return ("cmd", cmd.counter)
        st = c.decode_status(msg) if msg.arbitration_id in c.status_ids else None
        return ("status", st.counter) if st is not None else None

    def _arrival(self, msg) -> None:
        shaft = self.cmd.codec.status_ids.get(msg.arbitration_id)
        if shaft is not None:
            self._arrived[shaft] += 1

    def _left_layer(self, msg) -> None:
        if self.cmd.codec.is_command_frame(msg):
            self.frames_out += 1

    # -- status ------------------------------------------------------------------------------
    def _drain(self, wait_steps: int | None) -> None:
        """Read status frames; with ``wait_steps`` block until that many status frames per
        shaft have arrived (before the faults) since the start."""
        deadline = time.monotonic() + self.status_timeout_s
        while True:
            msg = self.bus_can.recv(0.0)
            if msg is not None:
                self._on_status(msg)
                continue
            if wait_steps is None or all(n >= wait_steps for n in self._arrived.values()):
                return
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(
                    f"motor status for command {self.sent_seq} (plant step {wait_steps}) "
                    f"not received within {self.status_timeout_s} s (status frames "
                    f"arrived per shaft: {self._arrived})")
            msg = self.bus_can.recv(min(left, 0.05))
            if msg is not None:
                self._on_status(msg)

    def _on_status(self, msg) -> None:
        if self.faulty is None:  # no fault layer: every frame arrived as it is
            self._arrival(msg)
        self.cmd.on_message(msg)

    def volts(self, n_rps: float) -> tuple[list[float], list[bool]]:
        v, sat = [], []
        for s in SHAFTS:
            vv, ss = self.maps[s].voltage_of(n_rps)
            v.append(vv)
            sat.append(ss)
        return v, sat

    def thruster_volts(self, cmd: Sample, ok: Sample | None) -> list[float]:
        """The [bow, stern] volts to send: 0 V on an abort or without a finite command;
        a command beyond ``thruster_limit_v`` is an error of the autopilot (ValueError)."""
        if (ok is not None and ok.valid and not ok.value) or not cmd.valid:
            return [0.0, 0.0]
        v = [float(x) for x in cmd.value]
        if not all(math.isfinite(x) for x in v):
            return [0.0, 0.0]
        if any(abs(x) > self.thruster_limit_v + 1e-9 for x in v):
            raise ValueError(f"thruster_cmd_v {v} V beyond the +/-{self.thruster_limit_v:g} V "
                             f"limit")
        return v

    def fin_commands(self, inputs: Mapping[str, Sample], ok: Sample | None
                     ) -> tuple[list[float], list[float]]:
        """([rudder_bow, rudder_stern, plane_bow, plane_stern] rad, vertical thrusters
        [bow, stern] V) to send: 0 on an abort or without a finite command; beyond the
        limits an error of the autopilots (ValueError), not clipped."""
        abort = ok is not None and ok.valid and not ok.value
        vals = []
        for name, limit in (("rudder_cmd_rad", self.fin_limit_rad),
                            ("plane_cmd_rad", self.fin_limit_rad)):
            x = inputs[name]
            v = float(x.value) if x.valid and not abort else 0.0
            v = v if math.isfinite(v) else 0.0
            if abs(v) > limit + 1e-9:
                raise ValueError(f"{name} {v} rad beyond the +/-{limit:g} rad travel")
            vals.append(v)
        return [vals[0], vals[0], vals[1], vals[1]], self.thruster_volts(
            inputs["vthruster_cmd_v"], ok)

    def _send(self, volts: list[float], thruster_v: list[float] | None,
              fins: tuple[list[float], list[float]] | None = None) -> None:
        """One transmission: the motor pair, then (with thrusters) THRUSTER_CMD and (with
        fins) VTHRUSTER_CMD and FIN_CMD, one counter."""
        self.sent_seq = self.cmd.send(volts)
        n = len(SHAFTS)
        if thruster_v is not None:
            self.cmd.send_thrusters(thruster_v)
            n += 1
        if fins is not None:
            self.cmd.send_thrusters(fins[1], pair="vertical")
            self.cmd.send_fins(fins[0])
            n += 2
        self.frames_sent += n
        if self.faulty is None:  # nothing between the task and the bus
            self.frames_out += n

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> dict[str, Any]:
        self._t = float(tick.time)
        lockstep = self.mode == "lockstep"
        self._drain(self._steps if lockstep and self._steps > 0 else None)
        n = inputs["n_cmd"]
        ok = inputs.get("safety_thrust_ok")
        thrust_ok = bool(ok.value) if ok is not None and ok.valid else None
        v, sat = self.volts(float(n.value) if n.valid and math.isfinite(n.value) else 0.0)
        v = [float(x) for x in gate_thrust(v, thrust_ok)]  # the safety monitor's abort: 0 V
        sat = [bool(s) for s in gate_thrust(sat, thrust_ok)]
        tv = self.thruster_volts(inputs["thruster_cmd_v"], ok) if self.thrusters else None
        fins = self.fin_commands(inputs, ok) if self.fins else None
        self._send(v, tv, fins)
        self._steps += 1
        out = {"prop_voltage": v, "volt_saturated": sat, "motor_cmd_seq": self.sent_seq,
               "can_cmd_frames": self.frames_out, **self._status()}
        if tv is not None:
            out["thruster_voltage"] = tv
        if fins is not None:
            out["fin_angle_rad"], out["vthruster_voltage"] = fins
        return out

    def _status(self) -> dict[str, Any]:
        st = self.cmd.last_status
        nan = float("nan")
        return {
            "shaft_speed_rps": [st[s].speed_rps if s in st else nan for s in SHAFTS],
            "shaft_current_a": [st[s].current_a if s in st else nan for s in SHAFTS],
            "can_sent": self.frames_sent,
            "can_status_rx": sum(c.received for c in self.cmd.status_seq.values()),
            "can_status_lost": sum(c.lost for c in self.cmd.status_seq.values()),
        }

    def stats(self) -> dict[str, Any]:
        """Cumulative CAN counters: command frames sent (before the faults) and out (after),
        status frames arrived (before) and received/lost (after), and the fault layer's
        counters (``faults``: frames_dropped, bits_flipped, frames_delayed; both
        directions)."""
        out: dict[str, Any] = {"frames_sent": self.frames_sent,
                               "command_frames_out": self.frames_out,
                               "status_arrived": sum(self._arrived.values())}
        if self.cmd is not None:
            st = self._status()
            out.update(status_received=st["can_status_rx"], status_lost=st["can_status_lost"])
        if self.faulty is not None:
            out["faults"] = self.faulty.counters
        return out

    def on_stop(self) -> dict[str, Any]:
        if self.cmd is not None:
            self._send([0.0, 0.0], [0.0, 0.0] if self.thrusters else None,
                       ([0.0] * 4, [0.0, 0.0]) if self.fins else None)
        if self.stats_path:
            with open(self.stats_path, "w") as f:
                json.dump(self.stats(), f)
        out = {"prop_voltage": [0.0, 0.0]}
        if self.thrusters:
            out["thruster_voltage"] = [0.0, 0.0]
        if self.fins:
            out["fin_angle_rad"], out["vthruster_voltage"] = [0.0] * 4, [0.0, 0.0]
        return out

    def teardown(self) -> None:
        if self.bus_can is not None:
            self.bus_can.shutdown()
            self.bus_can = None
