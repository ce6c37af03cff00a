"""Fault injection on the links: a device emulator or a CAN bus that misbehaves on schedule.

:class:`FaultyDevice` wraps any :class:`~drivers.device.DeviceEmulator` and keeps its
interface (``set_truth``, ``receive``, ``poll``, ``send_break``, every other attribute is
the wrapped emulator's), so a transport or the HIL device bridge uses it unchanged. The
fault kinds of :mod:`hil.faults` act at two levels:

* truth level (the instrument measures a wrong world, so its own encoder produces valid
  frames): ``wrong`` (primary value -> sign * scale * value + bias: dvl ground velocity,
  adv water velocity (m/s, body), compass heading (deg, wrapped to [0, 360)), depth (m)),
  ``dvl_bottom_lock_lost`` (altitude beyond any bottom-track range), ``adv_noise`` (the
  ADV's ``excess_noise`` setting multiplied by ``factor`` while active);
* byte level (what the host reads): ``stuck`` (the first frame inside the fault is sent
  again in place of every later one: a hung instrument repeating its output buffer - valid
  frames, frozen values and counters), ``off`` (nothing is sent and typed bytes are not
  answered), ``slow`` (only every ``factor``-th frame goes out), ``intermittent`` (each
  frame dropped with probability ``p``), ``garbage`` (each byte has one random bit
  flipped with probability ``rate``), ``delayed`` (output held back ``latency_s``).

A "frame" is one :meth:`poll` output that carried a new measurement (the emulator's frame
counter moved). Times are the run's sim time in s (the ``t`` of ``poll``/``receive`` and
``truth.t``), the same base as the faults' ``start_s``. All randomness comes from the
``rng`` given (one per wrapper, e.g. :meth:`hil.faults.FaultPlan.rng_for`): the same seed
and the same call sequence give the same bytes.

:class:`FaultyBus` is a python-can :class:`can.BusABC` around another bus (the CAN
motor link, target ``can``): ``off`` / ``intermittent`` / ``slow`` drop frames in both
directions, ``garbage`` flips one bit of a frame's data with probability ``rate`` (a
corrupt payload that passed the CRC - a faulty node), ``delayed`` holds frames for
``latency_s`` of the ``clock()`` given (they leave at the first send/recv after that).
With ``group`` the frames of one transmission (e.g. both shafts' commands of a control
period) share one off/slow/intermittent decision; ``on_receive`` / ``on_sent`` see the
frames before (rx) and after (tx) the faults - what a lockstep harness needs to wait only
for frames that really travel (firmware_sim.tasks.motor).

Faults are duck-typed (``kind``, ``target``, ``params``, ``active(t)``); :class:`FaultSpec`
is the one schedule type (hil.faults builds and validates them from TOML / ``--fault``;
:meth:`FaultSpec.from_dict` rebuilds one handed to another process as JSON, e.g. to an
executive task). Faults of other targets or kinds are ignored.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from drivers.device import DeviceEmulator
from drivers.truth import InstrumentTruth

TARGET_OF_DEVICE = {"dvl": "dvl", "adv": "adv", "tcm2": "compass", "depth": "depth"}
"""Emulator name -> fault target."""
BYTE_KINDS = ("stuck", "off", "slow", "intermittent", "garbage", "delayed")
TRUTH_KINDS = ("wrong", "dvl_bottom_lock_lost", "adv_noise")
LOST_LOCK_ALTITUDE_M = 1.0e4
"""Altitude (m) reported to the DVL while bottom lock is lost: beyond every range."""


_FAULT_STREAM = 0xFA17  # spawn-key word separating fault randomness from sea/sensor noise


@dataclass(frozen=True)
class FaultSpec:
    """One scheduled fault. ``start_s`` s of sim time since the run start (>= 0);
    ``duration_s`` s (> 0) or None for permanent; ``params`` the kind's parameters with
    defaults filled in; ``index`` its position in the run's fault list (seeds its rng)."""

    kind: str
    target: str
    start_s: float = 0.0
    duration_s: float | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    index: int = 0

    @property
    def end_s(self) -> float:
        """End time (s); inf when permanent."""
        return math.inf if self.duration_s is None else self.start_s + self.duration_s

    @property
    def permanent(self) -> bool:
        return self.duration_s is None

    def active(self, t: float) -> bool:
        """True while the fault acts: start_s <= t < end_s."""
        return self.start_s <= t < self.end_s

    def rng(self, seed: int) -> np.random.Generator:
        """This fault's own generator for run ``seed`` (independent of every other draw)."""
        return np.random.default_rng(
            np.random.SeedSequence(int(seed), spawn_key=(_FAULT_STREAM, self.index)))

    def __getitem__(self, key: str) -> Any:
        return self.params[key]

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], index: int = 0) -> FaultSpec:
        """Inverse of :meth:`as_dict` (a fault handed across a process boundary as JSON;
        validated where it was made, :func:`hil.faults.make`)."""
        dur = d.get("duration_s")
        return cls(str(d["kind"]), str(d["target"]), float(d.get("start_s", 0.0)),
                   None if dur is None else float(dur), dict(d.get("params", {})), index)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: kind, target, start_s, duration_s (None = permanent), params."""
        return {"kind": self.kind, "target": self.target, "start_s": self.start_s,
                "duration_s": self.duration_s, "params": dict(self.params)}

    def label(self) -> str:
        """Short text, e.g. ``shaft_stopped@shaft_stbd 50-inf s``."""
        extra = ",".join(f"{k}={v}" for k, v in self.params.items())
        end = "inf" if self.permanent else f"{self.end_s:g}"
        return f"{self.kind}@{self.target} {self.start_s:g}-{end} s" + (
            f" ({extra})" if extra else "")


def target_rng(target: str, seed: int) -> np.random.Generator:
    """The generator of ``target``'s fault wrapper in run ``seed`` (FaultyDevice, FaultyBus,
    a task's fault wrapper): independent of the sea and sensor-noise streams and of other
    targets, so the faulted run is deterministic per seed."""
    return np.random.default_rng(np.random.SeedSequence(
        int(seed), spawn_key=(_FAULT_STREAM, zlib.crc32(target.encode()))))


def flip_bits(data: bytes, rate: float, rng: np.random.Generator) -> tuple[bytes, int]:
    """Each byte has one random bit flipped with probability ``rate``; (new bytes, count).
    Always draws two numbers per byte, so the stream of draws depends on lengths only."""
    if not data:
        return data, 0
    arr = np.frombuffer(data, np.uint8).copy()
    hit = rng.random(arr.size) < rate
    bit = rng.integers(0, 8, arr.size, dtype=np.uint8)
    arr[hit] ^= (np.uint8(1) << bit[hit]).astype(np.uint8)
    return arr.tobytes(), int(hit.sum())


class _Schedule:
    """The faults of one target and the byte/frame-level decisions shared by both
    wrappers (one code path for devices and the CAN bus)."""

    def __init__(self, faults: Iterable[Any], target: str, rng: np.random.Generator):
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"{target}: rng must be a numpy.random.Generator")
        self.target = target
        self.faults = tuple(f for f in faults if f.target == target)
        self.rng = rng
        self.counters = {"frames_dropped": 0, "bits_flipped": 0, "frames_delayed": 0}
        self._frame_no = 0
        self._held: deque[tuple[float, Any]] = deque()
        self._group: tuple[Any, bool] | None = None  # (key, decision) of the last frame

    def active(self, t: float, kind: str) -> list[Any]:
        return [f for f in self.faults if f.kind == kind and f.active(t)]

    def keep_frame(self, t: float, group: Any = None) -> bool:
        """Decide whether a frame at ``t`` gets through off/slow/intermittent. A frame
        whose ``group`` key (not None) equals the previous frame's shares its decision
        (no new draw, no slow count): the frames of one transmission, e.g. both shafts'
        commands of one control period, are kept or dropped together."""
        if group is not None and self._group is not None and self._group[0] == group:
            keep = self._group[1]
        elif self.active(t, "off"):
            keep = False
        else:
            slow = self.active(t, "slow")
            self._frame_no += 1
            keep = all(self._frame_no % int(f.params["factor"]) == 0 for f in slow)
            for f in self.active(t, "intermittent"):  # one draw per active fault and frame
                keep &= bool(self.rng.random() >= float(f.params["p"]))
        self._group = None if group is None else (group, keep)
        if not keep:
            self.counters["frames_dropped"] += 1
        return keep

    def garbage_rate(self, t: float) -> float:
        """Combined flip probability of the active garbage faults."""
        keep = 1.0
        for f in self.active(t, "garbage"):
            keep *= 1.0 - float(f.params["rate"])
        return 1.0 - keep

    def delay(self, t: float, item: Any) -> list[Any]:
        """Queue ``item`` if a delayed fault acts at ``t``; return the items due at ``t``."""
        lat = max((float(f.params["latency_s"]) for f in self.active(t, "delayed")), default=0.0)
        if lat > 0.0 and item is not None:
            self._held.append((t + lat, item))
            self.counters["frames_delayed"] += 1
        elif item is not None and not self._held:
            return [item]
        elif item is not None:
            self._held.append((t, item))  # keep order behind earlier delayed items
        out = []
        while self._held and self._held[0][0] <= t + 1e-9:  # ns tolerance on float grids
            out.append(self._held.popleft()[1])
        return out


class FaultyDevice:
    """A :class:`DeviceEmulator` with faults (see the module docstring).

    ``inner``: the emulator; ``faults``: the run's faults (only those on ``target`` act;
    default target from the emulator's name, :data:`TARGET_OF_DEVICE`); ``rng``: this
    wrapper's generator. ``counters``: frames dropped, bits flipped, frames delayed.
    """

    def __init__(self, inner: DeviceEmulator, faults: Iterable[Any], rng: np.random.Generator,
                 target: str | None = None):
        if target is None:
            if inner.name not in TARGET_OF_DEVICE:
                raise ValueError(f"device {inner.name!r} has no fault target; give target= "
                                 f"(known: {', '.join(TARGET_OF_DEVICE.values())})")
            target = TARGET_OF_DEVICE[inner.name]
        self.inner = inner
        self._s = _Schedule(faults, target, rng)
        self._frozen: dict[int, bytes] = {}
        self._base_noise = inner.settings.get("excess_noise")

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    @property
    def target(self) -> str:
        return self._s.target

    @property
    def faults(self) -> tuple[Any, ...]:
        return self._s.faults

    @property
    def counters(self) -> dict[str, int]:
        return dict(self._s.counters)

    # -- truth level ------------------------------------------------------------------------
    def faulted_truth(self, truth: InstrumentTruth) -> InstrumentTruth:
        """The world this instrument measures under the faults active at ``truth.t``."""
        t = truth.t
        for f in self._s.active(t, "wrong"):
            truth = _wrong(truth, self.target, f.params)
        if self._s.active(t, "dvl_bottom_lock_lost"):
            truth = dataclasses.replace(truth, altitude_m=LOST_LOCK_ALTITUDE_M)
        return truth

    def set_truth(self, truth: InstrumentTruth) -> None:
        self.inner.set_truth(self.faulted_truth(truth))

    def _apply_noise(self, t: float) -> None:
        if self._base_noise is None:
            return
        factor = 1.0
        for f in self._s.active(t, "adv_noise"):
            factor *= float(f.params["factor"])
        self.inner.settings["excess_noise"] = float(self._base_noise) * factor

    # -- byte level -------------------------------------------------------------------------
    def _out(self, data: bytes, t: float, framed: bool) -> bytes:
        if data and (self._s.keep_frame(t) is False if framed else self._s.active(t, "off")):
            data = b""  # dropped; earlier delayed output still comes out when due
        for f in self.faults:
            if f.kind == "stuck" and not f.active(t):
                self._frozen.pop(id(f), None)
        if data and framed:
            for f in self._s.active(t, "stuck"):
                data = self._frozen.setdefault(id(f), data)
        rate = self._s.garbage_rate(t)
        if data and rate > 0.0:
            data, n = flip_bits(data, rate, self._s.rng)
            self._s.counters["bits_flipped"] += n
        return b"".join(self._s.delay(t, data if data else None))

    def receive(self, data: bytes, t: float) -> bytes:
        """Host bytes in; an ``off`` device neither hears nor answers."""
        if self._s.active(t, "off"):
            return b""
        return self._out(self.inner.receive(data, t), t, framed=False)

    def send_break(self, t: float) -> bytes:
        if self._s.active(t, "off"):
            return b""
        return self._out(self.inner.send_break(t), t, framed=False)

    def poll(self, t: float) -> bytes:
        """The wrapped emulator's output due at ``t`` after the active faults."""
        self._apply_noise(t)
        before = self.inner.frames
        out = self.inner.poll(t)
        return self._out(out, t, framed=self.inner.frames > before)


def _wrong(truth: InstrumentTruth, target: str, params: Any) -> InstrumentTruth:
    sign = -1.0 if params["sign"] else 1.0
    scale, bias = float(params["scale"]), float(params["bias"])

    def f(v):
        return sign * scale * np.asarray(v, float) + bias

    if target == "dvl":
        return dataclasses.replace(truth, ground_velocity_body=f(truth.ground_velocity_body))
    if target == "adv":
        return dataclasses.replace(truth, water_velocity_body=f(truth.water_velocity_body))
    if target == "compass":
        return dataclasses.replace(truth, heading_deg=float(f(truth.heading_deg)) % 360.0)
    if target == "depth":
        return dataclasses.replace(truth, depth_m=float(f(truth.depth_m)))
    raise ValueError(f"wrong: no primary value for target {target!r}")


class FaultyBus(can.BusABC):
    """A python-can bus with the ``can`` target's faults (see the module docstring).

    ``inner``: the real bus (shut down with this one); ``clock()``: sim time in s;
    ``rng``: this wrapper's generator. ``counters`` as :class:`FaultyDevice` (both
    directions together). ``group(msg)``: optional key of a frame's transmission -
    consecutive frames of one direction with the same key (not None) share one
    off/slow/intermittent decision (:meth:`_Schedule.keep_frame`); garbage stays per frame.
    ``on_receive(msg)``: called with every frame the inner bus delivers, before the faults
    (what reached the transceiver - a lockstep harness counts arrivals with it);
    ``on_sent(msg)``: called with every frame handed to the inner bus, after the faults
    (what actually left). Frames still held by ``delayed`` at shutdown are lost.
    """

    def __init__(self, inner: can.BusABC, faults: Iterable[Any], rng: np.random.Generator,
                 clock: Callable[[], float], target: str = "can",
                 group: Callable[[can.Message], Any] | None = None,
                 on_receive: Callable[[can.Message], None] | None = None,
                 on_sent: Callable[[can.Message], None] | None = None, **kwargs: Any):
        self.inner = inner
        self.clock = clock
        self.group = group
        self.on_receive = on_receive
        self.on_sent = on_sent
        self._tx = _Schedule(faults, target, rng)
        self._rx = _Schedule(self._tx.faults, target, rng)
        self._rx.counters = self._tx.counters  # one set of counters for both directions
        self._rx_ready: deque[can.Message] = deque()
        self.channel_info = f"faulty:{getattr(inner, 'channel_info', '?')}"
        super().__init__(channel=getattr(inner, "channel", None), **kwargs)

    @property
    def counters(self) -> dict[str, int]:
        return dict(self._tx.counters)

    @property
    def faults(self) -> tuple[Any, ...]:
        return self._tx.faults

    def _filter(self, s: _Schedule, msg: can.Message | None, t: float) -> list[can.Message]:
        if msg is not None:
            if not s.keep_frame(t, None if self.group is None else self.group(msg)):
                msg = None
            else:
                rate = s.garbage_rate(t)
                if rate > 0.0 and msg.data and s.rng.random() < rate:
                    data = bytearray(msg.data)
                    data[int(s.rng.integers(0, len(data)))] ^= 1 << int(s.rng.integers(0, 8))
                    s.counters["bits_flipped"] += 1
                    msg = can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id,
                                      is_extended_id=msg.is_extended_id, data=data,
                                      is_rx=msg.is_rx, channel=msg.channel)
        return s.delay(t, msg)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        for m in self._filter(self._tx, msg, self.clock()):
            self.inner.send(m, timeout)
            if self.on_sent is not None:
                self.on_sent(m)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next frame after the faults, or None at timeout - or as soon as a frame
        that arrived within ``timeout`` was dropped or held back, so a caller waiting on
        arrivals (``on_receive``) re-checks at once instead of sleeping out the timeout."""
        msg, _ = self._recv_internal(timeout)
        return msg if msg is not None and self._matches_filters(msg) else None

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._rx_ready:
            return self._rx_ready.popleft(), False
        msg = self.inner.recv(timeout)
        while True:
            if msg is not None and self.on_receive is not None:
                self.on_receive(msg)
            out = self._filter(self._rx, msg, self.clock())
            if out:
                self._rx_ready.extend(out[1:])
                return out[0], False
            if msg is None:
                return None, False
            msg = self.inner.recv(0.0)  # dropped: the next frame already waiting, if any

    def shutdown(self) -> None:
        if self._is_shutdown:
            return
        super().shutdown()
        self.inner.shutdown()
