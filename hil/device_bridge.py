"""The device bridge process: the plant's truth over Zenoh -> instrument emulators on ptys
or real serial ports.

It runs on the firmware's host (the ptys must be local to the sensor tasks; the plant may be
elsewhere). It opens a Zenoh session connecting to the plant's endpoint, subscribes to
``phoenix/<vehicle>/truth``, turns each message into :class:`drivers.truth.InstrumentTruth`
(:func:`hil.plant_client.instrument_truth`) and runs the six emulators of
:mod:`drivers.catalog` (``dvl``, ``adv``, ``tcm2``, ``depth``, ``leak``, ``battery``), each on
    children = seeds.stream(seed, seeds.DEVICES).spawn(len(known))

Real ports (``--port DEVICE=URL``, realtime only; ``phoenix-hil bridge``): the named
devices run on a :class:`drivers.serial_link.SerialPort` - a serial port or any pyserial
URL, at the device's baud rate and framing, reopened after a loss - instead of a pty,
through the same :class:`drivers.pty.DeviceRunner` (:func:`open_ports`); a port that cannot
be opened is a :class:`PortError` before anything else starts (exit 2). Standalone
(``control=False``) the bridge reads no stdin: SIGINT/SIGTERM stop it and it prints a last
``stats`` line. In realtime the plant's ``hello`` must say realtime too.

Device faults (``--fault KIND:key=value,...``, repeatable, :mod:`hil.faults` syntax - the
same strings the runner hands the plant): each emulator with a fault target
(:data:`drivers.fault_injection.TARGET_OF_DEVICE`: dvl, adv, tcm2 -> compass, depth) that
has faults scheduled runs wrapped as ``FaultyDevice(emu, plan, plan.rng_for(target,
seed))``; its counters (frames_dropped, bits_flipped, frames_delayed) are reported under
``faults`` in its ``stats`` entry. Kinds for other targets (plant, links, tasks) are
ignored here. In lockstep the wrapper is polled at t_K = K * period like the emulator, so
the faulted bytes are deterministic per seed.

Plant-link faults (target ``plant_link``: off, slow, intermittent, delayed) act on the truth
feed, i.e. on what the instruments sense of the world (:class:`TruthLink`, the shared
decisions of :class:`drivers.fault_injection._Schedule`, generator
``target_rng("plant_link", seed)``, time = the truth message's sim time): ``off`` - no truth
reaches the emulators and they put NO bytes on the lines (they keep their ping schedule,
output discarded, so they resume without a burst; the bridge cannot make up a world);
``slow`` - only every ``factor``-th truth message is used; ``intermittent`` - each dropped
with probability ``p``; in both the emulators re-sample the held truth; ``delayed`` - the
emulators see the truth of t - ``latency_s``. Its counters (frames_dropped = truth messages
not used, frames_delayed, truth_messages) are the ``plant_link`` entry of ``stats``. In
lockstep every ``tick K`` is still answered (zero counts while silent).

Control protocol (text lines; the runner starts this process with pipes)::

    bridge -> runner   ports {"dvl": "/dev/pts/7", ...}      ptys up (clients may open them)
    bridge -> runner   ready {"dvl": "/dev/pts/7", ...}      truth subscribed and the
                                                            plant's liveliness token seen
    runner -> bridge   tick K                               (lockstep only)
    bridge -> runner   bytes K n_dvl n_adv n_tcm2 n_depth n_leak n_battery [n_sonar]
    runner -> bridge   stats           bridge -> runner  stats {json counters}
    runner -> bridge   stop (or EOF, or SIGTERM): close ptys and session, exit 0
    bridge -> runner   error MESSAGE   (then exit 1)

Time modes:

* ``lockstep``: sim time is frozen at the last tick's t_K = K * period (0 before the
  first). Command-mode dialogue from the sensor tasks (their set-up) is answered at once at
  that time, unpaced. ``tick K``: wait for the truth of plant step K (K >= 1; the runner
  sends the step request, then the tick), give it to every emulator, poll each at t_K,
  report the byte counts, then write all the output to the ptys (unpaced: the sensor
  tasks read exactly the reported counts, blocking, so the writes go on while the runner
  releases the tick) - from zenoh's callback thread when the truth comes after the tick
  (:class:`TickAnswer`). The emulators' first frames fall one ping period after their
  start command at t = 0, so tick 0 needs no truth.
* ``realtime``: one :class:`drivers.pty.DeviceRunner` thread per device paces bytes at the
  device's baud rate on the wall clock, fed the newest truth received.

Run: ``python -m hil.device_bridge --connect tcp/127.0.0.1:7447 --mode lockstep``.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import select
import signal
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from hil.children import write_line

DEVICES = ("dvl", "adv", "tcm2", "depth", "leak", "battery")
OPTIONAL_DEVICES = ("sonar",)
"""Run only when ``--devices`` has settings for them (a scenario's ``[devices.sonar]``)."""
TRUTH_TIMEOUT_S = 5.0
WRITE_TIMEOUT_S = 5.0
REDIAL_S = 1.0
"""s without the plant's token before the bridge closes its session and dials again."""


class BridgeError(RuntimeError):
    """A broken contract (truth missing, pty stuck)."""


class PortError(ValueError):
    """A device's port could not be opened (absent, busy, a URL pyserial cannot open);
    the message names the device and the port."""


def parse_port_specs(specs: Sequence[str]) -> dict[str, str]:
    """``["dvl=/dev/ttyUSB0", "adv=tcplisten://127.0.0.1:4001"]`` -> {device: URL};
    ValueError naming the bad item (no ``=``, unknown or repeated device, empty URL)."""
    out: dict[str, str] = {}
    for spec in specs:
        name, sep, url = spec.partition("=")
        name, url = name.strip(), url.strip()
        if not sep or not url:
            raise ValueError(f"--port {spec!r}: expected DEVICE=URL, e.g. dvl=/dev/ttyUSB0")
        if name not in DEVICES:
            raise ValueError(f"--port {spec!r}: unknown device {name!r}; known: "
                             f"{', '.join(DEVICES)}")
        if name in out:
            raise ValueError(f"--port {spec!r}: device {name!r} given twice")
        out[name] = url
    return out


def open_ports(devices: Mapping[str, Any], urls: Mapping[str, str],
               log: Any = None) -> dict[str, Any]:
    """One port per device, in ``devices`` order: a :class:`drivers.serial_link.SerialPort`
    at the device's baud rate and framing for those named in ``urls``, a
    :class:`drivers.pty.PtyPort` for the others. :class:`PortError` naming the device and
    the port if one cannot be opened (the ports opened before it are closed again)."""
    import serial

    from drivers.pty import PtyPort
    from drivers.serial_link import SerialPort

    ports: dict[str, Any] = {}
    try:
        for n, dev in devices.items():
            url = urls.get(n)
            if url is None:
                ports[n] = PtyPort()
                continue
            try:
                ports[n] = SerialPort(url, dev.baud, dev.settings["framing"],
                                      log=None if log is None else
                                      (lambda text, n=n: log(f"{n}: {text}")))
            except (serial.SerialException, OSError, ValueError) as exc:
                raise PortError(f"--port {n}={url}: cannot open {url!r}: {exc}") from None
    except BaseException:
        for p in ports.values():
            p.close()
        raise
    return ports


def make_devices(settings: Mapping[str, Mapping[str, Any]], seed: int,
                 faults: Sequence[str] = (), keep_emitted: bool = True) -> dict[str, Any]:
    """The emulators, in :data:`DEVICES` order then the :data:`OPTIONAL_DEVICES` named in
    ``settings``, with their seeded generators; those with faults on their target
    (``faults``: ``--fault`` strings) wrapped in FaultyDevice. ``keep_emitted`` False: the
    emulators keep no frame records (:attr:`drivers.device.DeviceEmulator.keep_emitted`;
    the bridge never reads them)."""
    from drivers.catalog import emulator_class
    from drivers.fault_injection import TARGET_OF_DEVICE, FaultyDevice
    from hil import seeds
    from hil.faults import plan

    known = DEVICES + OPTIONAL_DEVICES
    unknown = sorted(set(settings) - set(known))
    if unknown:
        raise ValueError(f"devices: unknown device(s) {unknown}; known: {', '.join(known)}")
    fp = plan(cli=list(faults))
    children = seeds.stream(seed, seeds.DEVICES).spawn(len(known))
    out: dict[str, Any] = {}
    for n, ss in zip(known, children, strict=True):
        if n in OPTIONAL_DEVICES and n not in settings:
            continue
        emu = emulator_class(n)(dict(settings.get(n, {})), np.random.default_rng(ss))
        emu.keep_emitted = keep_emitted
        target = TARGET_OF_DEVICE.get(n)
        if target is not None and fp.for_target(target):
            emu = FaultyDevice(emu, fp, fp.rng_for(target, seed), target)
        out[n] = emu
    return out


def device_stats(dev: Any, **counts: Any) -> dict[str, Any]:
    """One device's ``stats`` entry: the given byte counts, its frames and (wrapped in
    FaultyDevice) its fault counters."""
    from drivers.fault_injection import FaultyDevice

    if isinstance(dev, LinkGate):
        dev = dev.inner
    d = {**counts, "frames": dev.frames}
    if isinstance(dev, FaultyDevice):
        d["faults"] = dev.counters
    return d


class TruthLink:
    """The ``plant_link`` faults on the truth feed (module docstring).

    ``faults``: FaultSpecs (or anything with kind/target/params/active; other targets are
    ignored); ``seed``: the run seed. :meth:`feed` takes each truth message in turn;
    :attr:`truth` is the world the emulators may measure now (None before the first one
    got through), :attr:`silent` whether an ``off`` fault acted at the newest message."""

    KINDS = ("off", "slow", "intermittent", "delayed")

    def __init__(self, faults: Sequence[Any], seed: int) -> None:
        from drivers.fault_injection import _Schedule, target_rng

        self._s = _Schedule(faults, "plant_link", target_rng("plant_link", seed))
        bad = [f for f in self._s.faults if f.kind not in self.KINDS]
        if bad:
            raise ValueError(f"plant_link: kind {bad[0].kind!r} does not act on the plant "
                             f"link; known: {', '.join(self.KINDS)}")
        self.truth: Any = None
        self.silent = False
        self.messages = 0

    @property
    def counters(self) -> dict[str, int]:
        return {**self._s.counters, "truth_messages": self.messages}

    def feed(self, t: float, truth: Any) -> Any:
        """One truth message at sim time ``t`` (s); returns :attr:`truth` after it."""
        self.messages += 1
        self.silent = bool(self._s.active(t, "off"))
        keep = self._s.keep_frame(t)
        due = self._s.delay(t, truth if keep else None)
        if due:
            self.truth = due[-1]
        return self.truth


class LinkGate:
    """An emulator (or FaultyDevice) behind the plant link: ``poll`` output is discarded
    while the link is silent (``off``); ``set_truth(None)`` (no world yet) is ignored;
    every other attribute is the wrapped device's."""

    def __init__(self, inner: Any, link: TruthLink) -> None:
        self.inner = inner
        self.link = link

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def set_truth(self, truth: Any) -> None:
        if truth is not None:
            self.inner.set_truth(truth)

    def poll(self, t: float) -> bytes:
        out = self.inner.poll(t)
        return b"" if self.link.silent else out


def write_all(port: Any, data: bytes, timeout: float = WRITE_TIMEOUT_S) -> None:
    """Write every byte to the pty master (waiting while the client's buffer is full)."""
    n = port.write(data)
    if n == len(data):  # the usual case: one write, no copy
        return
    view = memoryview(data)[n:]
    end = time.monotonic() + timeout
    while view:
        n = port.write(bytes(view))
        view = view[n:]
        if view:
            if time.monotonic() > end:
                raise BridgeError(f"pty {port.path}: {len(view)} bytes not taken within "
                                  f"{timeout} s (client not reading)")
            port.wait(0.01, write=True)


class LockstepPump:
    """Single-threaded lockstep service of the emulators (see module docstring)."""

    def __init__(self, devices: Mapping[str, Any], ports: Mapping[str, Any], period: float,
                 truths: queue.SimpleQueue, link: TruthLink | None = None) -> None:
        self.devices, self.ports, self.period = dict(devices), dict(ports), period
        self.truths = truths
        self._held: dict[str, Any] | None = None  # taken from ``truths`` by ready()
        self.link = link if link is not None else TruthLink((), 0)
        self.t = 0.0
        self._out: list[tuple[str, bytes]] = []  # polled, not yet written (poll, flush)
        self.bytes_out = {n: 0 for n in devices}
        self.bytes_in = {n: 0 for n in devices}
        # ports with a file descriptor are read only when select says so (one syscall a
        # tick for all of them); others (test doubles) are read every tick
        self._fds = {p.fileno(): n for n, p in self.ports.items() if hasattr(p, "fileno")}
        self._unselectable = [n for n, p in self.ports.items() if not hasattr(p, "fileno")]

    def serve_input(self, name: str) -> None:
        """Answer what the client typed (command dialogue), at the frozen sim time."""
        port, dev = self.ports[name], self.devices[name]
        data = port.read()
        if data:
            self.bytes_in[name] += len(data)
            out = dev.receive(data, self.t) + dev.poll(self.t)
            if out:
                write_all(port, out)
                self.bytes_out[name] += len(out)

    def ready(self, k: int) -> bool:
        """True once a truth of step >= ``k`` has arrived (older ones are dropped); does
        not wait."""
        while self._held is None or self._held["step"] < k:
            try:
                self._held = self.truths.get_nowait()
            except queue.Empty:
                return False
        return True

    def truth_for(self, k: int):
        from hil.plant_client import instrument_truth

        end = time.monotonic() + TRUTH_TIMEOUT_S
        while True:
            msg, self._held = self._held, None
            try:
                if msg is None:
                    msg = self.truths.get(timeout=max(0.0, end - time.monotonic()))
            except queue.Empty:
                raise BridgeError(f"truth of plant step {k} not received within "
                                  f"{TRUTH_TIMEOUT_S} s") from None
            if msg["step"] == k:
                return instrument_truth(msg)
            if msg["step"] > k:
                raise BridgeError(f"truth of step {msg['step']} arrived while waiting for "
                                  f"step {k} (tick/step mismatch)")

    def serve_waiting(self) -> None:
        """:meth:`serve_input` for every device whose client typed something."""
        if self._fds:
            ready, _, _ = select.select(list(self._fds), [], [], 0.0)
            for fd in ready:
                self.serve_input(self._fds[fd])
        for name in self._unselectable:
            self.serve_input(name)

    def tick(self, k: int) -> list[int]:
        """Tick ``k``: :meth:`poll`, then :meth:`flush`; returns the byte counts."""
        counts = self.poll(k)
        self.flush()
        return counts

    def poll(self, k: int) -> list[int]:
        """Tick ``k``'s output: answer the typed input, give the truth of step k to every
        emulator and poll each at t_K; returns the byte counts (devices' order). The bytes
        are held for :meth:`flush`."""
        self.t = t = k * self.period
        truth = self.link.feed(t, self.truth_for(k)) if k >= 1 else None
        self.serve_waiting()
        counts = []
        held = self._out
        for name, dev in self.devices.items():
            if truth is not None:
                dev.set_truth(truth)
            out = dev.poll(t)
            if out:
                held.append((name, out))
            counts.append(len(out))
        return counts

    def flush(self) -> None:
        """Write the output :meth:`poll` held to the ptys."""
        ports, bytes_out = self.ports, self.bytes_out
        held, self._out = self._out, []
        for name, out in held:
            write_all(ports[name], out)
            bytes_out[name] += len(out)

    def stats(self) -> dict[str, Any]:
        return {**{n: device_stats(self.devices[n], bytes_out=self.bytes_out[n],
                                   bytes_in=self.bytes_in[n]) for n in self.devices},
                "plant_link": self.link.counters}


class TickAnswer:
    """Lockstep: answers ``tick K`` (``bytes K ...``, :meth:`LockstepPump.tick`) as soon
    as both the tick and plant step K's truth are here, on whichever thread brings the
    second: the runner's line on the main thread (:meth:`tick`) or the truth on zenoh's
    callback thread (:meth:`truth_arrived`). No hand-over between the two threads: the
    truth is usually the second, and the bytes leave from the thread that received it.
    Everything that touches the pump holds :attr:`lock`."""

    def __init__(self, pump: LockstepPump, say: Any) -> None:
        self.pump, self.say = pump, say
        self.lock = threading.Lock()
        self.waiting: int | None = None  # a tick whose truth has not come yet
        self.since = 0.0
        self.error: BaseException | None = None  # raised on the callback thread

    def tick(self, k: int) -> None:
        """The runner's ``tick k`` (main thread)."""
        with self.lock:
            if k == 0 or self.pump.ready(k):  # tick 0 needs no truth
                self._answer(k)
            else:
                self.waiting, self.since = k, time.monotonic()

    def truth_arrived(self) -> None:
        """A truth message was queued for the pump (callback thread)."""
        with self.lock:
            k = self.waiting
            if k is not None and self.pump.ready(k):
                self.waiting = None
                try:
                    self._answer(k)
                except BaseException as exc:  # reported by check() on the main thread
                    self.error = exc

    def check(self) -> None:
        """Raise what went wrong on the callback thread, or BridgeError when the awaited
        truth is :data:`TRUTH_TIMEOUT_S` late (main thread, every pass of its loop)."""
        if self.error is not None:
            raise self.error
        if self.waiting is not None and time.monotonic() - self.since > TRUTH_TIMEOUT_S:
            raise BridgeError(f"truth of plant step {self.waiting} not received within "
                              f"{TRUTH_TIMEOUT_S} s")

    def _answer(self, k: int) -> None:
        """The counts first, then the bytes: the runner's release and the writes overlap."""
        self.say(f"bytes {k} " + " ".join(map(str, self.pump.poll(k))))
        self.pump.flush()


def _say(text: str) -> None:
    """One line to the runner: straight to fd 1 (no TextIOWrapper; nothing else in this
    process writes to stdout)."""
    write_line(1, text)


def _log(text: str) -> None:
    print(f"device bridge: {text}", file=sys.stderr, flush=True)


def run(endpoint: list[str], vehicle: str, mode: str, seed: int, period: float,
        settings: Mapping[str, Mapping[str, Any]], wait_s: float = 60.0,
        faults: Sequence[str] = (), urls: Mapping[str, str] | None = None,
        control: bool = True) -> int:
    """Serve the emulators until stopped (module docstring); returns the exit code.

    ``urls``: device -> pyserial URL for the devices on real ports (realtime only; the
    others on ptys). ``control``: speak the runner's protocol on stdin/stdout (stop on
    ``stop`` or EOF; SIGINT ignored); False (``phoenix-hil bridge``): stdin is not read,
    SIGINT or SIGTERM stops, and the final ``stats`` line is printed at the end.
    :class:`PortError` (before anything else starts) when a port cannot be opened."""
    import zenoh

    from drivers import plant_link as wire
    from drivers.pty import DeviceRunner
    from drivers.serial_link import SerialPort
    from drivers.zenoh_config import lease_for, open_session
    from hil.plant_client import instrument_truth
    from plant.server import plant_keys

    stop = threading.Event()
    urls = dict(urls or {})
    if urls and mode != "realtime":
        raise PortError(f"--port {sorted(urls)[0]}: devices on real ports run in realtime "
                        f"only (lockstep writes each tick's bytes to ptys, unpaced)")
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    if control:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the runner's business
    else:
        signal.signal(signal.SIGINT, lambda *_: stop.set())
    from hil.faults import plan

    keys = plant_keys(vehicle)
    link = TruthLink(plan(cli=list(faults)).for_target("plant_link"), seed)
    emulators = make_devices(settings, seed, faults, keep_emitted=False)
    devices = {n: LinkGate(d, link) for n, d in emulators.items()}
    link_lock = threading.Lock()
    ports = open_ports(devices, urls, _log)
    truths: queue.SimpleQueue = queue.SimpleQueue()
    pump = LockstepPump(devices, ports, period, truths, link)
    answer = TickAnswer(pump, _say)
    latest: dict[str, Any] = {}
    session = sub = token_sub = None
    runners: list[DeviceRunner] = []
    code = 0
    try:
        def on_truth(sample) -> None:
            try:
                msg = wire.decode(sample.payload.to_bytes(), "truth")
            except wire.WireError as exc:
                print(f"device bridge: refused truth: {exc}", file=sys.stderr, flush=True)
                return
            truths.put(msg)
            if mode == "realtime":  # lockstep: the pump feeds the link tick by tick
                with link_lock:
                    latest["truth"] = link.feed(float(msg["t"]), instrument_truth(msg))
            else:
                answer.truth_arrived()

        def realtime_stats() -> dict[str, Any]:
            out = {}
            for n, r in zip(devices, runners, strict=True):
                port = {"port": ports[n].path}
                if isinstance(ports[n], SerialPort):
                    port.update(port_losses=ports[n].losses, port_reopens=ports[n].reopens)
                out[n] = device_stats(r.device, bytes_out=r.stats.bytes_out,
                                      bytes_in=r.stats.bytes_in,
                                      bytes_dropped=r.stats.bytes_dropped, **port)
            return {**out, "plant_link": link.counters}

        def check_mode(ses) -> None:
            """The plant's ``hello`` names our time mode (a realtime bridge on a lockstep
            plant would never see truth between steps)."""
            for reply in ses.get(keys.info, timeout=5.0):
                if reply.ok is not None:
                    hello = wire.decode(reply.ok.payload.to_bytes(), "hello")
                    if hello["mode"] != mode:
                        raise BridgeError(f"the plant at {', '.join(endpoint)} runs in "
                                          f"{hello['mode']} mode, the bridge in {mode}")
                    return

        linked = threading.Event()  # linked to the plant: its liveliness token is seen

        def dial() -> tuple[Any, Any, Any]:
            """A session dialling the plant, the truth subscriber, the token subscriber."""
            ses = open_session(connect=endpoint, lease_ms=lease_for(mode))
            return ses, ses.declare_subscriber(keys.truth, on_truth), \
                ses.liveliness().declare_subscriber(
                    keys.alive,
                    lambda smp: linked.set() if smp.kind == zenoh.SampleKind.PUT else None,
                    history=True)

        _say("ports " + json.dumps({n: p.path for n, p in ports.items()}))
        session, sub, token_sub = dial()
        dialled = time.monotonic()
        if mode == "realtime":
            def truth_now(t: float):
                return latest.get("truth")

            runners = [DeviceRunner(devices[n], ports[n], truth=truth_now).start()
                       for n in devices]
        link_deadline = time.monotonic() + wait_s
        announced = False
        masters = {p.master: n for n, p in ports.items()} if mode == "lockstep" else {}
        buf = b""
        while not stop.is_set():
            if not announced:  # the dialogue is served meanwhile (a dial made before the
                if linked.is_set():  # plant listened may back off for a while)
                    token_sub.undeclare()
                    token_sub = None
                    check_mode(session)
                    announced = True
                    _say("ready " + json.dumps({n: p.path for n, p in ports.items()}))
                elif time.monotonic() > link_deadline:
                    raise BridgeError(f"no plant at {', '.join(endpoint)}: liveliness token "
                                      f"{keys.alive!r} not seen within {wait_s:g} s")
                elif time.monotonic() - dialled > REDIAL_S:  # not yet: dial afresh rather
                    token_sub.undeclare()  # than wait out zenoh's growing retry period
                    sub.undeclare()
                    session.close()
                    session = sub = token_sub = None
                    session, sub, token_sub = dial()
                    dialled = time.monotonic()
            try:
                ready, _, _ = select.select([0, *masters] if control else [*masters], [], [],
                                            0.25 if announced else 0.02)
            except InterruptedError:
                continue
            answer.check()
            for fd in ready:
                if fd in masters:
                    with answer.lock:
                        pump.serve_input(masters[fd])
            if 0 not in ready:
                for r in runners:
                    if r.error is not None:
                        raise BridgeError(f"{r.device.name} runner failed: {r.error!r}")
                continue
            data = os.read(0, 4096)
            if not data:
                break
            buf += data
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                cmd = line.decode().split()
                if not cmd:
                    continue
                if cmd[0] == "tick" and mode == "lockstep":
                    answer.tick(int(cmd[1]))
                elif cmd[0] == "stats":
                    with answer.lock:
                        st = pump.stats() if mode == "lockstep" else realtime_stats()
                    _say("stats " + json.dumps(st, sort_keys=True))
                elif cmd[0] == "stop":
                    stop.set()
                    break
                else:
                    raise BridgeError(f"unknown command {line!r} in {mode} mode")
        if not control and runners:
            _say("stats " + json.dumps(realtime_stats(), sort_keys=True))
    except BaseException as exc:  # reported to the runner, then clean up
        if not isinstance(exc, KeyboardInterrupt | SystemExit):
            _say(f"error {type(exc).__name__}: {exc}")
            code = 1
    finally:
        for r in runners:
            try:
                r.stop()
            except Exception:
                pass
        for p in ports.values():
            p.close()
        if token_sub is not None:
            token_sub.undeclare()
        if sub is not None:
            sub.undeclare()
        if session is not None:
            session.close()
    return code


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m hil.device_bridge", description=__doc__.split(
        "\n")[0])
    p.add_argument("--connect", action="append", required=True, metavar="ENDPOINT")
    p.add_argument("--vehicle", default="phoenix")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--period", type=float, default=0.125)
    p.add_argument("--devices", default="{}", help="JSON {device: {setting: value}}")
    p.add_argument("--wait", type=float, default=60.0, metavar="S",
                   help="how long to wait for the plant's liveliness token (s)")
    p.add_argument("--fault", action="append", default=[], metavar="KIND:key=value,...",
                   help="schedule a device fault (hil.faults syntax, repeatable)")
    p.add_argument("--port", action="append", default=[], metavar="DEVICE=URL",
                   help="put DEVICE on this serial port / pyserial URL (realtime; repeatable)")
    a = p.parse_args(argv)
    from firmware_sim import rt

    rt.die_with_parent(signal.SIGTERM)
    try:
        return run(a.connect, a.vehicle, a.mode, a.seed, a.period, json.loads(a.devices),
                   a.wait, a.fault, parse_port_specs(a.port))
    except (PortError, ValueError) as exc:
        _say(f"error {exc}")
        return 2


if __name__ == "__main__":
    sys.exit(main())
