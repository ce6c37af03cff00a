"""A python-can bus carried over Eclipse Zenoh: CAN frames between processes and hosts.

``can.Bus(interface="zenoh", channel="phoenix/auv/can/motor", connect=["tcp/127.0.0.1:7447"])``
(registered through the ``can.interface`` entry point in pyproject.toml) or
:class:`ZenohBus` directly.  Every frame sent is put on the zenoh key expression
``channel``; every bus on the same key expression in *another* zenoh session receives it
(subscriber ``allowed_origin=REMOTE``, publisher ``allowed_destination=REMOTE``: a node
does not hear itself, as on a real bus where a controller does not receive its own
transmissions unless ``receive_own_messages=True``).  :meth:`ZenohBus.wait_for_peers`
waits (event-driven) until a remote bus subscribes, before the first frames matter.
The publisher is reliable with congestion control ``BLOCK`` and ``express`` (no batching):
frames are delivered in order and never dropped while the link is up.  The session is
loopback-only unless endpoints say otherwise (:mod:`drivers.zenoh_config`).

With real hardware nothing in the code changes: configure ``interface="socketcan",
channel="can0"`` (see :func:`bus_from_config`).

Frame encoding on the wire (version :data:`CAN_WIRE_VERSION`, little endian, 16-byte
header then the data bytes)::

    offset size field
    0      1    version (1)
    1      1    flags: bit0 extended id, bit1 remote frame, bit2 error frame,
                bit3 CAN FD, bit4 bitrate switch, bit5 error state indicator
    2      1    data length in bytes (0..8; 0..64 for FD)
    3      1    reserved, 0
    4      4    arbitration id (uint32; 11 or 29 bits used)
    8      8    sender timestamp (float64, s, time.time())
    16     n    data

A frame of another version is refused on receive with :class:`can.CanOperationError`
naming both versions.
"""

from __future__ import annotations

import queue
import struct
import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any

import can
import zenoh

from drivers.zenoh_config import DEFAULT_LEASE_MS, open_session

CAN_WIRE_VERSION = 1
DEFAULT_CHANNEL = "phoenix/can/can0"
_HEADER = struct.Struct("<BBBBId")
_F_EXT, _F_RTR, _F_ERR, _F_FD, _F_BRS, _F_ESI = (1 << i for i in range(6))


def encode_frame(msg: can.Message) -> bytes:
    """Encode a :class:`can.Message` in the documented wire layout."""
    data = bytes(msg.data or b"")
    limit = 64 if msg.is_fd else 8
    if len(data) > limit:
        raise ValueError(f"data: {len(data)} bytes exceed the {limit}-byte limit of this frame")
    flags = (
        (_F_EXT if msg.is_extended_id else 0)
        | (_F_RTR if msg.is_remote_frame else 0)
        | (_F_ERR if msg.is_error_frame else 0)
        | (_F_FD if msg.is_fd else 0)
        | (_F_BRS if msg.bitrate_switch else 0)
        | (_F_ESI if msg.error_state_indicator else 0)
    )
    stamp = msg.timestamp if msg.timestamp else time.time()
    return _HEADER.pack(CAN_WIRE_VERSION, flags, len(data), 0, msg.arbitration_id, stamp) + data


def decode_frame(payload: bytes, channel: str | None = None) -> can.Message:
    """Decode a frame; ``ValueError`` for a malformed one, naming both versions if it differs."""
    if len(payload) < _HEADER.size:
        raise ValueError(f"CAN frame payload of {len(payload)} bytes is shorter than the header")
    version, flags, length, _, arb_id, stamp = _HEADER.unpack_from(payload)
    if version != CAN_WIRE_VERSION:
        raise ValueError(
            f"CAN-over-zenoh peer speaks frame version {version}, this side speaks version "
            f"{CAN_WIRE_VERSION}; frame refused"
        )
    data = payload[_HEADER.size :]
    if len(data) != length:
        raise ValueError(f"CAN frame declares {length} data bytes but carries {len(data)}")
    return can.Message(
        timestamp=stamp,
        arbitration_id=arb_id,
        is_extended_id=bool(flags & _F_EXT),
        is_remote_frame=bool(flags & _F_RTR),
        is_error_frame=bool(flags & _F_ERR),
        is_fd=bool(flags & _F_FD),
        bitrate_switch=bool(flags & _F_BRS),
        error_state_indicator=bool(flags & _F_ESI),
        dlc=length,
        data=data,
        channel=channel,
        is_rx=True,
    )


def _endpoints(value: str | Sequence[str] | None) -> list[str]:
    """Endpoints from a list or a comma-separated string (python-can config files)."""
    if value is None:
        return []
    if isinstance(value, str):
        return [e.strip() for e in value.split(",") if e.strip()]
    return list(value)


class ZenohBus(can.BusABC):
    """python-can bus over a zenoh key expression (see the module docstring).

    ``channel``: zenoh key expression of the bus (default ``phoenix/can/can0``).
    ``session``: an open :class:`zenoh.Session` to use (not closed by :meth:`shutdown`);
    otherwise the bus opens its own with ``connect``/``listen`` endpoints (lists or
    comma-separated strings) and closes it on shutdown; ``mode`` is the zenoh session mode
    (default ``client`` with only ``connect`` endpoints - reaching a peer or a router
    alike; a client fails at once if nothing listens - else ``peer``).
    ``receive_own_messages``: also deliver this bus's own frames to itself.
    ``lease_ms``: the link lease of the session it opens (drivers.zenoh_config.lease_for).
    """

    def __init__(
        self,
        channel: str | None = DEFAULT_CHANNEL,
        can_filters: can.typechecking.CanFilters | None = None,
        *,
        session: zenoh.Session | None = None,
        connect: str | Sequence[str] | None = None,
        listen: str | Sequence[str] | None = None,
        receive_own_messages: bool = False,
        fd: bool = False,
        mode: str | None = None,
        lease_ms: int = DEFAULT_LEASE_MS,
        **kwargs: Any,
    ) -> None:
        key = str(channel or DEFAULT_CHANNEL)
        try:
            zenoh.KeyExpr(key)
        except Exception as exc:  # zenoh raises ZError for a malformed key expression
            raise ValueError(f"channel: {key!r} is not a zenoh key expression: {exc}") from None
        self.channel_info = f"zenoh:{key}"
        self._key = key
        self._own_session = session is None
        if session is None:
            try:
                lst, con = _endpoints(listen), _endpoints(connect)
                mode = mode or ("client" if con and not lst else "peer")
                session = open_session(listen=lst, connect=con, mode=mode,
                                       lease_ms=int(lease_ms))
            except (OSError, ValueError) as exc:
                raise can.CanInitializationError(f"ZenohBus {key}: {exc}") from exc
        self._session = session
        self._queue: queue.SimpleQueue[bytes] = queue.SimpleQueue()
        self._receive_own = bool(receive_own_messages)
        self._can_protocol = can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20
        self.frames_sent = 0
        self.frames_received = 0
        self.frames_rejected = 0
        try:
            self._pub = session.declare_publisher(
                key,
                reliability=zenoh.Reliability.RELIABLE,
                congestion_control=zenoh.CongestionControl.BLOCK,
                express=True,
                allowed_destination=zenoh.Locality.REMOTE,
            )
            self._sub = session.declare_subscriber(
                key, self._on_sample, allowed_origin=zenoh.Locality.REMOTE
            )
        except BaseException:
            if self._own_session:
                session.close()
            raise
        super().__init__(channel=key, can_filters=can_filters, **kwargs)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._queue.put(sample.payload.to_bytes())

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        try:
            payload = self._queue.get(timeout=timeout) if timeout != 0 else self._queue.get_nowait()
        except queue.Empty:
            return None, False
        try:
            msg = decode_frame(payload, self._key)
        except ValueError as exc:
            self.frames_rejected += 1
            raise can.CanOperationError(f"ZenohBus {self._key}: {exc}") from None
        self.frames_received += 1
        return msg, False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Put one frame on the bus (blocks only while the link's queue is full)."""
        if self._is_shutdown:
            raise can.CanOperationError(f"ZenohBus {self._key} is shut down")
        payload = encode_frame(msg)
        self._pub.put(payload)
        self.frames_sent += 1
        if self._receive_own:
            self._queue.put(payload)

    def wait_for_peers(self, timeout: float) -> bool:
        """Wait until another session's bus subscribes to this channel; True if one does.

        Zenoh drops a frame put before any remote subscriber is known, so a node that must
        not lose its first frames waits here (event-driven, no polling) before sending.
        """
        matched = threading.Event()
        listener = self._pub.declare_matching_listener(
            lambda status: matched.set() if status.matching else None)
        try:
            return self._pub.matching_status.matching or matched.wait(timeout)
        finally:
            listener.undeclare()

    def counters(self) -> dict[str, int]:
        """Frames sent, received and rejected (malformed or another version) so far."""
        return {
            "frames_sent": self.frames_sent,
            "frames_received": self.frames_received,
            "frames_rejected": self.frames_rejected,
        }

    def shutdown(self) -> None:
        """Stop periodic tasks, undeclare, and close the session if this bus opened it."""
        if self._is_shutdown:
            return
        super().shutdown()
        for entity in (self._sub, self._pub):
            try:
                entity.undeclare()
            except Exception:  # already undeclared with a closed session
                pass
        if self._own_session:
            self._session.close()


def bus_from_config(config: Mapping[str, Any] | None = None, **overrides: Any) -> can.BusABC:
    """A python-can bus from a config table (e.g. a scenario's ``[can]``).

    Default ``{"interface": "zenoh", "channel": "phoenix/can/can0"}``; real hardware is
    ``{"interface": "socketcan", "channel": "can0"}`` with no code change.
    """
    cfg = {"interface": "zenoh", "channel": DEFAULT_CHANNEL, **(config or {}), **overrides}
    return can.Bus(**cfg)
