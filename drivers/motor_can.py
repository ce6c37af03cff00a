"""Motor link frames (drivers/motor.dbc, read with cantools): commands out, status back.

Message ids (11-bit, signals little-endian; see the DBC for the bit layout):

===========  =====================  ======  =====================================================
id           name                   sender  signals
===========  =====================  ======  =====================================================
0x101 (257)  MOTOR_CMD_PORT         EXEC    Voltage V (int16, 1 mV, -30..30), Enable, Counter (u8)
0x102 (258)  MOTOR_CMD_STBD         EXEC    same, starboard shaft
0x103 (259)  THRUSTER_CMD           EXEC    BowVoltage, SternVoltage V (int16 each, 1 mV, -30..30;
                                            positive = thrust to starboard), Enable, Counter (u8:
                                            the tick's MOTOR_CMD counter)
0x104 (260)  VTHRUSTER_CMD          EXEC    the vertical tunnel thrusters, as THRUSTER_CMD
                                            (positive = thrust down)
0x105 (261)  FIN_CMD                EXEC    BowRudder, SternRudder, BowPlane, SternPlane rad
                                            (int12 each, 0.5 mrad, -1..1; positive yaws the bow
                                            to starboard / pitches it up), Enable, Counter (u8)
0x181 (385)  MOTOR_STATUS_PORT      motor   ShaftSpeed rev/s (int16, 1e-3), Current A (int16, 0.01),
                                            CmdCounter (u8, last command applied), Counter (u8),
                                            Fault (2 bit: none, stopped, freewheel, other)
0x182 (386)  MOTOR_STATUS_STBD      motor   same, starboard shaft
===========  =====================  ======  =====================================================

Counters advance by 1 mod 256 per frame; :class:`SequenceCheck` counts the frames lost
between two received ones (a repeated counter is a duplicate).  Values outside a
signal's range raise (cantools strict encoding): nothing is silently clipped.

Command frames (:meth:`MotorCodec.is_command_frame`): MOTOR_CMD_PORT, MOTOR_CMD_STBD,
THRUSTER_CMD, VTHRUSTER_CMD and FIN_CMD - every frame the execution side sends, recognised
by id alone (a frame whose data a bit flip corrupted is still a command frame). The HIL
lockstep barrier counts them.

Shafts are ordered ``("port", "stbd")`` everywhere (as in :mod:`plant.surge`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import cantools

DBC_PATH = Path(__file__).with_name("motor.dbc")
SHAFTS = ("port", "stbd")
FAULTS = ("none", "stopped", "freewheel", "other")
CMD_NAMES = {"port": "MOTOR_CMD_PORT", "stbd": "MOTOR_CMD_STBD"}
STATUS_NAMES = {"port": "MOTOR_STATUS_PORT", "stbd": "MOTOR_STATUS_STBD"}
THRUSTER_NAME = "THRUSTER_CMD"
THRUSTERS = ("bow", "stern")
"""The lateral tunnel thrusters, ordered [bow, stern] everywhere."""
THRUSTER_PAIRS = {"lateral": THRUSTER_NAME, "vertical": "VTHRUSTER_CMD"}
"""Tunnel-thruster pair -> its command frame (each pair ordered [bow, stern])."""
FIN_NAME = "FIN_CMD"
FINS = ("rudder_bow", "rudder_stern", "plane_bow", "plane_stern")
"""The control surfaces, in FIN_CMD's (and plant.sixdof's) order."""
_FIN_SIGNALS = ("BowRudder", "SternRudder", "BowPlane", "SternPlane")


@dataclass(frozen=True)
class MotorCommand:
    """A decoded command: shaft ("port"|"stbd"), voltage_v (V), enable, counter (0..255)."""

    shaft: str
    voltage_v: float
    enable: bool
    counter: int


@dataclass(frozen=True)
class ThrusterCommand:
    """A decoded tunnel-thruster command: voltages_v (V, [bow, stern], positive = thrust to
    starboard), enable, counter (0..255)."""

    voltages_v: tuple[float, float]
    enable: bool
    counter: int
    pair: str = "lateral"


@dataclass(frozen=True)
class FinCommand:
    """A decoded FIN_CMD: angles_rad [rudder_bow, rudder_stern, plane_bow, plane_stern]
    (rad, positive yaws the bow to starboard / pitches it up), enable, counter (0..255)."""

    angles_rad: tuple[float, float, float, float]
    enable: bool
    counter: int


@dataclass(frozen=True)
class MotorStatus:
    """A decoded status: shaft, speed_rps (rev/s), current_a (A), cmd_counter, counter, fault."""

    shaft: str
    speed_rps: float
    current_a: float
    cmd_counter: int
    counter: int
    fault: str


def _shaft(shaft: str) -> str:
    if shaft not in SHAFTS:
        raise ValueError(f"shaft: {shaft!r} is not one of {', '.join(SHAFTS)}")
    return shaft


class MotorCodec:
    """Encode/decode the motor frames with the DBC database (``dbc`` path optional)."""

    def __init__(self, dbc: Path | str = DBC_PATH) -> None:
        self.db = cantools.database.load_file(str(dbc))
        self._cmd = {s: self.db.get_message_by_name(n) for s, n in CMD_NAMES.items()}
        self._status = {s: self.db.get_message_by_name(n) for s, n in STATUS_NAMES.items()}
        self._thr = self.db.get_message_by_name(THRUSTER_NAME)
        self._pairs = {k: self.db.get_message_by_name(n) for k, n in THRUSTER_PAIRS.items()}
        self._pair_ids = {m.frame_id: k for k, m in self._pairs.items()}
        self._fin = self.db.get_message_by_name(FIN_NAME)
        self._cmd_ids = {m.frame_id: s for s, m in self._cmd.items()}
        self._status_ids = {m.frame_id: s for s, m in self._status.items()}
        self._command_frame_ids = (frozenset(self._cmd_ids) | frozenset(self._pair_ids)
                                   | {self._fin.frame_id})
        # per frame id, every signal's (name, lowest, highest) encodable value: the DBC's
        # range with cantools' own tolerance of 1e-6 of a step
        inf = float("inf")
        self._ranges = {m.frame_id: tuple(
            (g.name, -inf if g.minimum is None else g.minimum - abs(g.conversion.scale) * 1e-6,
             inf if g.maximum is None else g.maximum + abs(g.conversion.scale) * 1e-6)
            for g in m.signals) for m in self.db.messages}

    def _encode(self, m: cantools.database.Message, values: dict[str, float | int]) -> bytes:
        """``m``'s data for ``values`` (one value per signal of the frame); ValueError naming
        the frame and the signal outside its DBC range (or NaN). Checked here, then encoded
        by cantools unchecked: cantools' strict mode validates the same ranges but costs
        more than the encoding itself, for the frames sent every tick."""
        for name, lo, hi in self._ranges[m.frame_id]:
            v = values[name]
            if not lo <= v <= hi:
                g = m.get_signal_by_name(name)
                raise ValueError(f"{m.name}: signal {name!r} value {v} outside its range "
                                 f"[{g.minimum}, {g.maximum}]")
        return m.encode(values, strict=False)

    @property
    def command_ids(self) -> dict[int, str]:
        """Arbitration id -> shaft of the command frames."""
        return dict(self._cmd_ids)

    @property
    def command_frame_ids(self) -> frozenset[int]:
        """Arbitration ids of every command frame: both MOTOR_CMD_*, THRUSTER_CMD,
        VTHRUSTER_CMD and FIN_CMD."""
        return self._command_frame_ids

    def is_command_frame(self, msg: can.Message) -> bool:
        """True for a standard data frame with a command frame's id, whatever its data."""
        return (msg.arbitration_id in self._command_frame_ids and not msg.is_extended_id
                and not msg.is_remote_frame and not msg.is_error_frame)

    @property
    def status_ids(self) -> dict[int, str]:
        """Arbitration id -> shaft of the status frames."""
        return dict(self._status_ids)

    def encode_command(self, shaft: str, voltage_v: float, counter: int,
                       enable: bool = True) -> can.Message:
        """One command frame; ValueError naming the signal outside -30..30 V (or a counter
        outside 0..255)."""
        m = self._cmd[_shaft(shaft)]
        data = self._encode(m, {"Voltage": float(voltage_v), "Enable": int(bool(enable)),
                                "Counter": int(counter)})
        return can.Message(arbitration_id=m.frame_id, data=data, is_extended_id=False)

    def encode_status(self, shaft: str, speed_rps: float, current_a: float, cmd_counter: int,
                      counter: int, fault: str = "none") -> can.Message:
        """One status frame (fault one of :data:`FAULTS`)."""
        if fault not in FAULTS:
            raise ValueError(f"fault: {fault!r} is not one of {', '.join(FAULTS)}")
        m = self._status[_shaft(shaft)]
        data = self._encode(m, {"ShaftSpeed": float(speed_rps), "Current": float(current_a),
                                "CmdCounter": int(cmd_counter), "Counter": int(counter),
                                "Fault": FAULTS.index(fault)})
        return can.Message(arbitration_id=m.frame_id, data=data, is_extended_id=False)

    def decode_command(self, msg: can.Message) -> MotorCommand | None:
        """The command in ``msg``, or None when ``msg`` is not a motor command frame."""
        shaft = self._cmd_ids.get(msg.arbitration_id)
        if shaft is None or msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
            return None
        d = self._cmd[shaft].decode(bytes(msg.data), decode_choices=False)
        return MotorCommand(shaft, float(d["Voltage"]), bool(d["Enable"]), int(d["Counter"]))

    @property
    def thruster_id(self) -> int:
        """Arbitration id of the tunnel-thruster command frame."""
        return self._thr.frame_id

    def encode_thruster(self, voltages_v: tuple[float, float] | list[float], counter: int,
                        enable: bool = True, pair: str = "lateral") -> can.Message:
        """The tunnel-thruster frame of ``pair`` ("lateral": THRUSTER_CMD, "vertical":
        VTHRUSTER_CMD) for [bow, stern] volts; ValueError naming the signal outside
        -30..30 V (or a counter outside 0..255)."""
        if pair not in self._pairs:
            raise ValueError(f"pair: {pair!r} is not one of {', '.join(self._pairs)}")
        if len(voltages_v) != len(THRUSTERS):
            raise ValueError(f"voltages_v: need {len(THRUSTERS)} values [bow, stern], got "
                             f"{voltages_v!r}")
        m = self._pairs[pair]
        bow, stern = (float(v) for v in voltages_v)
        data = self._encode(m, {"BowVoltage": bow, "SternVoltage": stern,
                                "Enable": int(bool(enable)), "Counter": int(counter)})
        return can.Message(arbitration_id=m.frame_id, data=data, is_extended_id=False)

    def decode_thruster(self, msg: can.Message) -> ThrusterCommand | None:
        """The thruster command (either pair) in ``msg``, or None when ``msg`` is not one."""
        pair = self._pair_ids.get(msg.arbitration_id)
        if pair is None or msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
            return None
        d = self._pairs[pair].decode(bytes(msg.data), decode_choices=False)
        return ThrusterCommand((float(d["BowVoltage"]), float(d["SternVoltage"])),
                               bool(d["Enable"]), int(d["Counter"]), pair)

    @property
    def fin_id(self) -> int:
        """Arbitration id of the rudder/plane command frame."""
        return self._fin.frame_id

    def encode_fins(self, angles_rad, counter: int, enable: bool = True) -> can.Message:
        """FIN_CMD for [rudder_bow, rudder_stern, plane_bow, plane_stern] rad; ValueError
        naming the signal outside -1..1 rad (or a counter outside 0..255)."""
        if len(angles_rad) != len(FINS):
            raise ValueError(f"angles_rad: need {len(FINS)} values {list(FINS)}, got "
                             f"{angles_rad!r}")
        values = {sig: float(a) for sig, a in zip(_FIN_SIGNALS, angles_rad, strict=True)}
        data = self._encode(self._fin, {**values, "Enable": int(bool(enable)),
                                        "Counter": int(counter)})
        return can.Message(arbitration_id=self._fin.frame_id, data=data, is_extended_id=False)

    def decode_fins(self, msg: can.Message) -> FinCommand | None:
        """The FIN_CMD in ``msg``, or None when ``msg`` is not one."""
        if (msg.arbitration_id != self._fin.frame_id or msg.is_extended_id
                or msg.is_remote_frame or msg.is_error_frame):
            return None
        d = self._fin.decode(bytes(msg.data), decode_choices=False)
        return FinCommand(tuple(float(d[sig]) for sig in _FIN_SIGNALS), bool(d["Enable"]),
                          int(d["Counter"]))

    def decode_status(self, msg: can.Message) -> MotorStatus | None:
        """The status in ``msg``, or None when ``msg`` is not a motor status frame."""
        shaft = self._status_ids.get(msg.arbitration_id)
        if shaft is None or msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
            return None
        d = self._status[shaft].decode(bytes(msg.data), decode_choices=False)
        return MotorStatus(shaft, float(d["ShaftSpeed"]), float(d["Current"]),
                           int(d["CmdCounter"]), int(d["Counter"]), FAULTS[int(d["Fault"])])


class SequenceCheck:
    """Tracks one 8-bit frame counter: counts received, lost (gaps) and duplicated frames."""

    def __init__(self, modulo: int = 256) -> None:
        self.modulo = modulo
        self.last: int | None = None
        self.received = 0
        self.lost = 0
        self.duplicates = 0

    def update(self, counter: int) -> int:
        """Register ``counter``; return the number of frames lost just before it (0 if none)."""
        self.received += 1
        if self.last is None:
            self.last = counter
            return 0
        gap = (counter - self.last - 1) % self.modulo
        if gap == self.modulo - 1:  # same counter again
            self.duplicates += 1
            return 0
        self.lost += gap
        self.last = counter
        return gap

    def counters(self) -> dict[str, int]:
        return {"received": self.received, "lost": self.lost, "duplicates": self.duplicates}


def open_can_bus(cfg: Mapping[str, Any], peer_timeout_s: float) -> can.BusABC:
    """A python-can bus from ``cfg`` (``can.Bus(**cfg)``); on a bus with ``wait_for_peers``
    (CAN over Zenoh) wait up to ``peer_timeout_s`` (s) for a subscriber - a frame nobody
    hears yet is dropped - dialling afresh each second rather than waiting out the growing
    retry period of a dial made before the peer listened. TimeoutError (naming ``cfg``)
    when nobody subscribes in time."""
    deadline = time.monotonic() + peer_timeout_s
    while True:
        try:
            bus = can.Bus(**cfg)
        except can.CanInitializationError:  # e.g. a client session with nobody there
            if time.monotonic() >= deadline:
                raise
            time.sleep(0.2)
            continue
        wait = getattr(bus, "wait_for_peers", None)
        if wait is None or wait(min(1.0, max(0.0, deadline - time.monotonic()))):
            return bus
        bus.shutdown()
        if time.monotonic() >= deadline:
            raise TimeoutError(f"no node subscribed to the CAN channel within "
                               f"{peer_timeout_s} s ({dict(cfg)})")


class MotorCommander:
    """Execution-side actuator driver: sends both shafts' voltages with one shared counter
    (+1 per :meth:`send`) and, with the heading hold, the tunnel thrusters' frame of the
    same period with that counter (:meth:`send_thrusters`)."""

    def __init__(self, bus: can.BusABC, codec: MotorCodec | None = None) -> None:
        self.bus = bus
        self.codec = codec or MotorCodec()
        self.counter = -1
        self.status_seq = {s: SequenceCheck() for s in SHAFTS}
        self.last_status: dict[str, MotorStatus] = {}

    def send(self, voltages_v: tuple[float, float] | list[float], enable: bool = True) -> int:
        """Send [port, stbd] voltages (V); return the counter used (0..255)."""
        if len(voltages_v) != len(SHAFTS):
            raise ValueError(f"voltages_v: need {len(SHAFTS)} values [port, stbd], "
                             f"got {voltages_v!r}")
        self.counter = (self.counter + 1) % 256
        for shaft, v in zip(SHAFTS, voltages_v, strict=True):
            self.bus.send(self.codec.encode_command(shaft, v, self.counter, enable))
        return self.counter

    def send_thrusters(self, voltages_v: tuple[float, float] | list[float],
                       enable: bool = True, pair: str = "lateral") -> int:
        """Send THRUSTER_CMD (``pair`` "lateral") or VTHRUSTER_CMD ("vertical") [bow,
        stern] (V) with the counter of the last :meth:`send` (the same period's motor
        pair; 0 before any); return that counter."""
        counter = max(self.counter, 0)
        self.bus.send(self.codec.encode_thruster(voltages_v, counter, enable, pair))
        return counter

    def send_fins(self, angles_rad, enable: bool = True) -> int:
        """Send FIN_CMD [rudder_bow, rudder_stern, plane_bow, plane_stern] (rad) with the
        counter of the last :meth:`send`; return that counter."""
        counter = max(self.counter, 0)
        self.bus.send(self.codec.encode_fins(angles_rad, counter, enable))
        return counter

    def on_message(self, msg: can.Message) -> MotorStatus | None:
        """Feed a received frame (e.g. from a Notifier); returns the status if it was one."""
        st = self.codec.decode_status(msg)
        if st is not None:
            self.status_seq[st.shaft].update(st.counter)
            self.last_status[st.shaft] = st
        return st


class CanSpecError(ValueError):
    """A CAN bus specification that is malformed, names an unknown interface, or cannot be
    opened; the message names the specification."""


def _spec_value(text: str) -> Any:
    """A ``key=value`` value of a CAN spec: int, float, true/false, else the string."""
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_can_spec(spec: str) -> dict[str, Any]:
    """``INTERFACE:CHANNEL[,key=value,...]`` -> the keyword arguments of ``can.Bus``.

    python-can's own names: ``socketcan:can0``, ``pcan:PCAN_USBBUS1,bitrate=500000``,
    ``virtual:bench``, ``zenoh:phoenix/phoenix/can/motor,connect=tcp/127.0.0.1:7447``
    (a key given twice becomes a list, e.g. two ``connect`` endpoints). The interface must
    be one python-can knows (``can.interfaces.VALID_INTERFACES``, entry points included);
    :class:`CanSpecError` naming the spec otherwise."""
    interface, sep, rest = spec.partition(":")
    interface = interface.strip()
    if not sep or not interface:
        raise CanSpecError(f"--can {spec!r}: expected INTERFACE:CHANNEL[,key=value...], e.g. "
                           f"socketcan:can0")
    known = sorted(can.interfaces.VALID_INTERFACES)
    if interface not in known:
        raise CanSpecError(f"--can {spec!r}: unknown CAN interface {interface!r}; python-can "
                           f"knows: {', '.join(known)}")
    channel, *items = rest.split(",")
    cfg: dict[str, Any] = {"interface": interface}
    if channel.strip():
        cfg["channel"] = channel.strip()
    for item in items:
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key or key in ("interface", "channel"):
            raise CanSpecError(f"--can {spec!r}: {item!r} is not a key=value option")
        v = _spec_value(value.strip())
        if key in cfg:
            cfg[key] = [*(cfg[key] if isinstance(cfg[key], list) else [cfg[key]]), v]
        else:
            cfg[key] = v
    return cfg


def can_spec_text(cfg: Mapping[str, Any]) -> str:
    """The ``INTERFACE:CHANNEL[,key=value...]`` text of a :func:`parse_can_spec` result."""
    items = [f"{cfg['interface']}:{cfg.get('channel', '')}"]
    for k, v in cfg.items():
        if k not in ("interface", "channel"):
            for x in (v if isinstance(v, list) else [v]):
                items.append(f"{k}={str(x).lower() if isinstance(x, bool) else x}")
    return ",".join(items)


def open_can_spec(cfg: Mapping[str, Any]) -> can.BusABC:
    """``can.Bus(**cfg)``; :class:`CanSpecError` naming the bus when it cannot be opened
    (no such device, a missing vendor library, ...)."""
    try:
        return can.Bus(**cfg)
    except (can.CanError, OSError, ImportError, ValueError, TypeError) as exc:
        raise CanSpecError(f"--can {can_spec_text(cfg)}: cannot open the bus: "
                           f"{type(exc).__name__}: {exc}") from None
