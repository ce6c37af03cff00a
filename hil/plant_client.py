"""Client of the plant process (firmware side / runner side), over Zenoh.

``PlantClient(endpoint)`` opens a loopback-only peer session that connects to the plant's
endpoint, waits for the plant's liveliness token (``phoenix/<vehicle>/alive``) and reads
its ``hello``; an endpoint where no plant answers raises :class:`PlantUnreachable` after
``timeout_s`` (default 3 s), naming the endpoint and the key it waited for.  A plant
speaking another payload version raises :class:`drivers.plant_link.WireVersionError` naming both.

Lockstep: :meth:`PlantClient.step` sends step ``k`` (default: the last acknowledged + 1)
with the number of CAN command frames the plant must have received first, and returns the
plant's ``step_reply`` (:meth:`PlantClient.request_step` sends it and returns a
:class:`PendingStep` at once, whose ``result()`` waits); a refused request (duplicate,
skipped number, barrier timeout, version) raises :class:`StepError` with the plant's
code, expected and received numbers; a reply for another step number also raises.  A
plant that dies while we wait raises :class:`PlantLost` (its liveliness token vanished).

Truth: :meth:`PlantClient.subscribe_truth` returns a :class:`TruthFeed` (decoded wire
``truth`` messages, in order); :func:`instrument_truth` turns one into
:class:`drivers.truth.InstrumentTruth` for the sensor devices.

Close the client (context manager or :meth:`close`): zenoh callback threads keep the
interpreter alive otherwise.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import zenoh

from drivers import plant_link as wire
from drivers.zenoh_config import DEFAULT_LEASE_MS, LOOPBACK_ENDPOINT, open_session
from plant.server import plant_keys


class PlantUnreachable(ConnectionError):
    """No plant answered at the endpoint within the timeout."""


class PlantLost(ConnectionError):
    """The plant's liveliness token vanished (process exited, crashed or hung)."""


class StepError(RuntimeError):
    """A lockstep step refused by the plant or answered inconsistently."""

    def __init__(self, message: str, code: str = "step", expected: int | None = None,
                 got: int | None = None):
        super().__init__(message)
        self.code, self.expected, self.got = code, expected, got


class TruthFeed:
    """Truth messages from the plant, in arrival order (an unbounded FIFO: read it every
    tick, or call :meth:`latest` to drop the backlog; ~0.28 kB per message)."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self._q: queue.SimpleQueue[bytes] = queue.SimpleQueue()
        self._sub = session.declare_subscriber(key, lambda s: self._q.put(s.payload.to_bytes()))

    def get(self, timeout: float | None = None) -> dict[str, Any] | None:
        """Next truth message (decoded, checked), or None after ``timeout`` s."""
        try:
            payload = self._q.get(timeout=timeout)
        except queue.Empty:
            return None
        return wire.decode(payload, "truth")

    def latest(self) -> dict[str, Any] | None:
        """Drop everything but the newest waiting message and return it (None if none)."""
        last = None
        while True:
            try:
                last = self._q.get_nowait()
            except queue.Empty:
                return None if last is None else wire.decode(last, "truth")

    def close(self) -> None:
        self._sub.undeclare()


def instrument_truth(msg: dict[str, Any]):
    """A :class:`drivers.truth.InstrumentTruth` from a decoded ``truth`` message."""
    from drivers.truth import InstrumentTruth

    names = ("t", "ground_velocity_body", "water_velocity_body", "altitude_m", "depth_m",
             "heading_deg", "pitch_deg", "roll_deg", "temperature_c", "salinity_ppt", "leak",
             "battery_v", "position_ned")
    return InstrumentTruth(**{n: msg[n] for n in names})


class PendingStep:
    """A step request in flight (:meth:`PlantClient.request_step`). ``done`` is set when
    the query has ended (its reply, or none: a timeout or a lost link); ``replied_ns``:
    time.perf_counter_ns() when the reply arrived (None before)."""

    def __init__(self, client: PlantClient, number: int) -> None:
        self.client, self.number = client, number
        self.done = threading.Event()
        self.reply: zenoh.Reply | None = None
        self.replied_ns: int | None = None

    def on_reply(self, reply: zenoh.Reply) -> None:
        """The query's reply callback (a zenoh thread)."""
        if self.reply is None:
            self.replied_ns = time.perf_counter_ns()
            self.reply = reply
        self.done.set()

    def refused(self) -> bool:
        """True once the request has ended in anything but an ok reply (an error reply,
        no reply, a lost plant): what waits for the step's effects should stop and call
        :meth:`result`, which raises."""
        return self.done.is_set() and (self.reply is None or self.reply.err is not None)

    def result(self) -> dict[str, Any]:
        """Wait for the reply (up to the client's ``step_timeout_s`` + 1 s) and return the
        ``step_reply`` fields; StepError for a refusal, a timeout or an answer for another
        step, PlantLost when the plant vanished meanwhile."""
        c, number = self.client, self.number
        try:
            self.done.wait(c.step_timeout_s + 1.0)
        finally:
            c._waiters.discard(self.done)
        reply = self.reply
        if reply is None:
            # a query ends without reply when the link drops; its close event follows
            if c._lost.wait(0.5) or not c._alive.is_set():
                raise PlantLost(f"plant {c.keys.vehicle!r} vanished while step {number} "
                                f"was pending")
            raise StepError(f"step {number}: no reply within {c.step_timeout_s:g} s",
                            "timeout", number, None)
        if reply.err is not None:
            raw = reply.err.payload.to_bytes()
            try:
                err = wire.decode(raw, "error")
            except wire.WireVersionError:
                raise
            except wire.WireError:  # zenoh's own error reply, e.g. b"Timeout"
                text = raw.decode(errors="replace")
                code = "timeout" if text == "Timeout" else "transport"
                raise StepError(f"step {number}: {text} (after {c.step_timeout_s:g} s)",
                                code, number, None) from None
            raise StepError(f"plant refused step {number}: {err['message']}", err["code"],
                            err["expected"], err["got"])
        ans = wire.decode(reply.ok.payload.to_bytes(), "step_reply")
        if ans["step"] != number:
            raise StepError(f"plant answered step {ans['step']} to a request for step {number}",
                            "step", number, ans["step"])
        c.last_step = number
        return ans


class PlantClient:
    """Connection to one plant (see the module docstring).

    ``endpoint``: where the plant (or a router) listens, one or several locators.
    ``vehicle``: the plant's vehicle name (key prefix ``phoenix/<vehicle>/``).
    ``timeout_s``: how long to wait for the plant's liveliness token on open.
    ``step_timeout_s``: how long one step may take before :class:`StepError`.
    ``session_mode``: ``client`` (default: works both directly against the plant's peer
    and through a zenoh router) or ``peer`` (direct links only; peers behind a router
    do not see each other without gossip).
    ``wire_version``: the payload version to speak (tests of the version refusal only).
    ``lease_ms``: this session's zenoh link lease (drivers.zenoh_config.lease_for: how long
    the plant waits for a silent client before dropping it).
    """

    def __init__(self, endpoint: str | Sequence[str] = LOOPBACK_ENDPOINT,
                 vehicle: str = "phoenix", *, timeout_s: float = 3.0,
                 step_timeout_s: float = 10.0, session_mode: str = "client",
                 wire_version: int = wire.WIRE_VERSION,
                 lease_ms: int = DEFAULT_LEASE_MS) -> None:
        self.endpoints = [endpoint] if isinstance(endpoint, str) else list(endpoint)
        self.keys = plant_keys(vehicle)
        self.timeout_s = float(timeout_s)
        self.step_timeout_s = float(step_timeout_s)
        self.session_mode = session_mode
        self.wire_version = wire_version
        self.lease_ms = int(lease_ms)
        self.session: zenoh.Session | None = None
        self.hello: dict[str, Any] = {}
        self.last_step = 0
        self._alive = threading.Event()
        self._lost = threading.Event()
        self._live_sub = None
        self._feeds: list[TruthFeed] = []
        self._waiters: set[threading.Event] = set()
        self._transports = None
        self._querier: zenoh.Querier | None = None  # of the step key (_step_querier)
        self._querier_timeout_s = 0.0  # the timeout it was declared with

    # ------------------------------------------------------------------ lifecycle
    def _open_session(self, deadline: float) -> zenoh.Session:
        """Open the session; a client retries (every 0.2 s) while nothing listens yet."""
        while True:
            try:
                return open_session(connect=self.endpoints, mode=self.session_mode,
                                    lease_ms=self.lease_ms)
            except OSError as exc:
                if self.session_mode != "client" or time.monotonic() + 0.2 > deadline:
                    raise PlantUnreachable(
                        f"no plant at {', '.join(self.endpoints)} within {self.timeout_s:g} s: "
                        f"{exc}") from None
                time.sleep(0.2)

    def open(self) -> PlantClient:
        deadline = time.monotonic() + self.timeout_s
        self.session = self._open_session(deadline)
        try:
            self._live_sub = self.session.liveliness().declare_subscriber(
                self.keys.alive, self._on_liveliness, history=True)
            if not self._alive.wait(max(0.0, deadline - time.monotonic())):
                raise PlantUnreachable(
                    f"no plant at {', '.join(self.endpoints)}: liveliness token "
                    f"{self.keys.alive!r} not seen within {self.timeout_s:g} s (is "
                    f"`phoenix-hil plant --listen ...` running there, vehicle "
                    f"{self.keys.vehicle!r}?)")
            self.hello = self._info()
            self.last_step = self.hello["step"]
            # the liveliness DELETE can be missed when a hung peer's link expires; the
            # transport close of the plant (or of the last link) is seen as well
            self._transports = self.session.info.declare_transport_events_listener(
                self._on_transport)
        except BaseException:
            self.close()
            raise
        return self

    def close(self) -> None:
        for f in self._feeds:
            try:
                f.close()
            except Exception:
                pass
        self._feeds.clear()
        for name in ("_querier", "_live_sub", "_transports"):
            entity = getattr(self, name)
            if entity is not None:
                try:
                    entity.undeclare()
                except Exception:
                    pass
                setattr(self, name, None)
        if self.session is not None:
            try:
                self.session.close()
            except zenoh.ZError as exc:  # e.g. a hung peer: closing times out
                print(f"phoenix-hil: plant client: zenoh close: {exc}", file=sys.stderr)
            self.session = None

    def __enter__(self) -> PlantClient:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _on_transport(self, event: zenoh.TransportEvent) -> None:
        if event.kind != zenoh.SampleKind.DELETE or self.session is None:
            return
        if str(event.transport.zid) == self.hello.get("zid") or not list(
                self.session.info.transports()):
            self._mark_lost()

    def _mark_lost(self) -> None:
        self._alive.clear()
        self._lost.set()
        for waiter in list(self._waiters):  # wake pending requests at once
            waiter.set()

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self._lost.clear()
            self._alive.set()
        else:
            self._mark_lost()

    @property
    def plant_alive(self) -> bool:
        return self._alive.is_set()

    def wait_lost(self, timeout: float) -> bool:
        """Wait until the plant's token vanishes; True if it did within ``timeout`` s."""
        return self._lost.wait(timeout)

    # ------------------------------------------------------------------ requests
    def _info(self) -> dict[str, Any]:
        assert self.session is not None
        deadline = time.monotonic() + self.timeout_s
        while time.monotonic() < deadline:
            for reply in self.session.get(self.keys.info, timeout=max(0.1, deadline -
                                                                       time.monotonic())):
                if reply.ok is not None:
                    return wire.decode(reply.ok.payload.to_bytes(), "hello")
            time.sleep(0.05)
        raise PlantUnreachable(f"plant {self.keys.vehicle!r} is alive but {self.keys.info!r} "
                               f"did not answer within {self.timeout_s:g} s")

    def info(self) -> dict[str, Any]:
        """A fresh ``hello`` from the plant (mode, step, t, ...)."""
        return self._info()

    def request_step(self, number: int | None = None,
                     command_frames: int | None = None) -> PendingStep:
        """Send step request ``number`` (default last + 1) and return at once: the
        :class:`PendingStep` whose :meth:`~PendingStep.result` waits for the reply.

        ``command_frames``: the cumulative number of CAN command frames the execution side
        has put on the bus (after its fault layer) before this step; the plant waits until
        its CAN node has received that many (None: no wait).  A lockstep runner waits for
        what the step causes (the truth, through the device bridge) and collects the reply
        afterwards: the reply is then off the tick's path."""
        assert self.session is not None, "PlantClient is not open"
        number = self.last_step + 1 if number is None else int(number)
        payload = wire.encode("step_request", {"step": number, "command_frames": command_frames},
                              version=self.wire_version)
        pending = PendingStep(self, number)
        self._waiters.add(pending.done)
        if self._lost.is_set():
            pending.done.set()
            return pending
        self._step_querier().get(zenoh.handlers.Callback(
            pending.on_reply, pending.done.set, indirect=False), payload=payload)
        return pending

    def _step_querier(self) -> zenoh.Querier:
        """The querier of ``phoenix/<vehicle>/step``, declared once (again when
        ``step_timeout_s`` changed): cheaper per request than ``session.get``.

        * consolidation NONE: the one plant's reply is handed over as it arrives. The
          default (latest per key) holds every reply until the query ends, and the plant
          ends it only after its status frames (1.2 ms later, measured here);
        * express: not held up to the batching time_limit (1 ms) of zenoh's tx queue."""
        if self._querier is None or self._querier_timeout_s != self.step_timeout_s:
            if self._querier is not None:
                self._querier.undeclare()
            assert self.session is not None
            self._querier_timeout_s = self.step_timeout_s
            self._querier = self.session.declare_querier(
                self.keys.step, timeout=self.step_timeout_s, express=True,
                consolidation=zenoh.ConsolidationMode.NONE)
        return self._querier

    def step(self, number: int | None = None,
             command_frames: int | None = None) -> dict[str, Any]:
        """Ask the plant (lockstep) to perform step ``number`` and wait for its reply
        (:meth:`request_step`, then :meth:`PendingStep.result`): the ``step_reply``
        fields."""
        return self.request_step(number, command_frames).result()

    def subscribe_truth(self) -> TruthFeed:
        """A new :class:`TruthFeed` on ``phoenix/<vehicle>/truth`` (closed with the client)."""
        assert self.session is not None, "PlantClient is not open"
        feed = TruthFeed(self.session, self.keys.truth)
        self._feeds.append(feed)
        return feed

    def send_voltages(self, voltages_v: Sequence[float], seq: int = 0) -> None:
        """Put shaft voltages [port, stbd] (V) on ``cmd/voltage`` (bypassing CAN)."""
        assert self.session is not None, "PlantClient is not open"
        self.session.put(self.keys.voltage, wire.encode(
            "voltage", {"voltage_v": list(voltages_v), "seq": seq}, version=self.wire_version))
