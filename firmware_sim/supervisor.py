"""The supervisor ("main" on the QNX side): start, watch, and stop the executive.

:class:`Executive` checks the configuration (:func:`firmware_sim.computers.plan`, every
error at start-up), creates the bus, starts each computer as its own process group (the
spawner, a fresh single-threaded interpreter started with ``subprocess`` that imported the
task classes once, forks each task process: no fork-after-threads, no inherited scheduling
policy), computer by computer in the configured order, waiting for each task to report
ready - a process per task, or in lockstep one shared by a computer's tasks
(:attr:`~firmware_sim.computers.Plan.units`); the clock (in its computer's group) starts
last and is released with "go".

Watchdog: every child has a pidfd, so a dead child is seen at once (``poll``), not at the
next polling interval; the clock must complete a tick every period (realtime, 2 periods of
slack) or a step within ``lockstep_timeout`` (lockstep), and every task must complete its
runs (realtime: within 2 of its periods).

Shutdown (Ctrl-C, SIGTERM, end of run, or fault): bus state -> stopping (the clock stops
releasing ticks; a child stopped or hung inside the bus lock is killed first, so that the
bus can recover the lock: ``lock_breaks``); the actuator tasks (writers of fields that
declare a ``safe`` value) are woken first (their processes) and command their safe state
(motor voltage 0) in ``on_stop``; any safe field not at its safe value afterwards (its
writer dead) is written by the supervisor itself and ``safe_hook`` is called. Then every
other process is woken to exit; stragglers get SIGTERM then SIGKILL per process group; every
child is reaped; every segment/semaphore of the run is unlinked and the summary records what
is left (nothing, normally), the reason, and per-role timing. ``exit_code`` is 1 on a fault,
else 0.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import posix_ipc

from firmware_sim import rt
from firmware_sim.bus import (
    STATE_RUNNING,
    STATE_STOPPED,
    STATE_STOPPING,
    Bus,
    BusTimeout,
    leftovers,
    pid_alive,
    unlink_all,
)
from firmware_sim.computers import ExecutiveConfig, Plan, bus_schema, load_class, plan
from firmware_sim.task import TASK_FAULT, TASK_READY, TASK_STATE_NAMES, TASK_STOPPED

# the spawner entry (not ``-m firmware_sim.task``, which would load that module twice)
_SPAWNER = ("import sys; from firmware_sim.task import spawner_main; "
            "sys.exit(spawner_main(sys.argv[1]))")


class _Spawner:
    """Client of the spawner (fork server, see :func:`firmware_sim.task.spawner_main`)."""

    def __init__(self, python: str, prefix: str) -> None:
        self.proc = subprocess.Popen([python, "-c", _SPAWNER, prefix], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, process_group=0, bufsize=0)
        self.exits: dict[int, int] = {}
        self._pids: dict[str, int] = {}
        self._buf = b""

    def spawn(self, role: str, pgid: int, timeout: float) -> ForkedProc:
        self.proc.stdin.write(f"spawn {role} {pgid}\n".encode())
        end = time.monotonic() + timeout
        while role not in self._pids:
            left = end - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                how = "exited" if self.proc.poll() is not None else "too slow"
                raise ExecutiveFault(f"spawner did not start {role!r} (spawner {how})")
            self.pump(left)
        return ForkedProc(self, self._pids[role])

    def pump(self, timeout: float = 0.0) -> None:
        """Read whatever the spawner reported (waiting up to ``timeout`` s for something)."""
        fd = self.proc.stdout.fileno()
        r, _, _ = select.select([fd], [], [], max(0.0, timeout))
        while r:
            data = os.read(fd, 4096)
            if not data:
                break
            self._buf += data
            r, _, _ = select.select([fd], [], [], 0)
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            what, a, b = line.decode().split()
            if what == "pid":
                self._pids[a] = int(b)
            elif what == "exit":
                self.exits[int(a)] = int(b)

    def close(self, timeout: float = 2.0) -> None:
        if self.proc.stdin and not self.proc.stdin.closed:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.pump(0)
        self.proc.stdout.close()


class ForkedProc:
    """A child forked by the spawner, with the part of the Popen API the supervisor uses."""

    def __init__(self, spawner: _Spawner, pid: int) -> None:
        self.spawner, self.pid = spawner, pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            self.spawner.pump(0)
            self.returncode = self.spawner.exits.get(self.pid)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if self.spawner.proc.poll() is not None:  # spawner gone: nobody will report
                self.spawner.pump(0)
                self.returncode = self.spawner.exits.get(self.pid)
                if self.returncode is None and not _alive(self.pid):
                    self.returncode = -signal.SIGKILL
                if self.returncode is not None:
                    break
            left = 0.05 if end is None else min(0.05, end - time.monotonic())
            if left <= 0:
                raise subprocess.TimeoutExpired(str(self.pid), timeout)
            self.spawner.pump(left)
        return self.returncode


def _alive(pid: int) -> bool:
    return pid_alive(pid)


class ExecutiveFault(RuntimeError):
    """The executive stopped on a fault (the summary is in ``.summary``)."""

    def __init__(self, reason: str, summary: dict | None = None) -> None:
        super().__init__(reason)
        self.summary = summary


class _Child:
    """A child process: ``role`` the clock, the spawner or a task process (its ``tasks``:
    one, or a computer's shared process's)."""

    def __init__(self, role: str, computer: str, proc: subprocess.Popen | ForkedProc,
                 tasks: tuple[str, ...] = ()) -> None:
        self.role, self.computer, self.proc, self.tasks = role, computer, proc, tasks
        try:
            self.pidfd: int | None = os.pidfd_open(proc.pid)
        except (AttributeError, OSError):  # gone already, or a pre-5.3 kernel: polled
            self.pidfd = None

    def close(self) -> None:
        if self.pidfd is not None:
            os.close(self.pidfd)
            self.pidfd = None


def _exit_text(rc: int) -> str:
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return f"exited with code {rc}"


class Executive:
    """One run of the executive. Use as a context manager, or call start()/stop().

    Realtime: ``run(duration=s)``. Lockstep: ``step()`` once per plant step (or
    ``run(ticks=n)`` to step as fast as possible). ``stop()`` returns the summary dict.
    """

    def __init__(self, config: ExecutiveConfig, prefix: str | None = None,
                 python: str = sys.executable) -> None:
        self.config = config
        self.plan: Plan = plan(config)  # raises ConfigError at start-up
        self.prefix = prefix
        self.python = python
        self.bus: Bus | None = None
        self.spawner: _Spawner | None = None
        self.children: list[_Child] = []
        self.groups: dict[str, int] = {}
        self.fault: str | None = None
        self.reason: str | None = None
        self.summary: dict | None = None
        self.noticed_ns: int | None = None
        self.lock_breaks: list[str] = []  # roles killed at shutdown for holding the bus lock
        self._steal0: int | None = None
        self._signal: str | None = None
        self._last_progress = 0
        self._last_done = -1
        self._next_tick = 0  # lockstep: the tick the next step() releases
        self._chain: Any = None  # lockstep: firmware_sim.chain.StageChain, on first step()
        self._unsettled = False  # lockstep: the last tick's snapshot observers may still read
        self._lags: list[tuple[str, Any, int]] | None = None  # check(): (task, stats, lag)
        self._start_ns = 0
        self._poller: select.poll | None = None
        self._polled = 0
        self._fds: dict[int, _Child] = {}
        self.units = self.plan.units  # task process -> its tasks

    # ------------------------------------------------------------------ start
    def __enter__(self) -> Executive:
        self.start()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.summary is None:
            self.stop("exception: " + repr(exc) if exc is not None else "end of run",
                      fault=exc is not None)

    def start(self) -> None:
        schema = bus_schema(self.config, self.plan)
        self.bus = Bus.create(schema, self.prefix)
        self.prefix = self.bus.prefix
        bus = self.bus
        try:
            bus.set_header(mode=0 if self.plan.mode == "realtime" else 1,
                           period_ns=round(self.plan.period * 1e9))
            from firmware_sim.chain import sem_names

            for n in ("go", "tickdone", *sem_names(self.plan)):
                bus.sem(n)
            for u in self.units:
                bus.sem(f"rel.{u}")
                bus.sem(f"done.{u}")
            self.spawner = _Spawner(self.python, self.prefix)
            self.children.append(_Child("spawner", "-", self.spawner.proc))
            computer = {t.name: t.computer for t in self.plan.tasks}
            for comp in self.plan.computers:
                units = {u: roles for u, roles in self.units.items()
                         if computer[roles[0]] == comp}
                for u, roles in units.items():
                    self._spawn(u, self.plan.computers_of(roles), roles)
                self._wait_ready([r for roles in units.values() for r in roles])
            self._spawn("clock", self.plan.clock_computer)
            self._wait_ready(["clock"])
            bus.set_state(STATE_RUNNING)
            self._start_ns = self._last_progress = rt.now_ns()
            self._steal0 = rt.host_steal_ns()
            bus.sem("go").release()
        except BaseException as exc:
            self.stop(f"start-up failed: {exc}", fault=True)
            raise ExecutiveFault(f"start-up failed: {exc}", self.summary) from exc

    def _spawn(self, role: str, computer: str, tasks: tuple[str, ...] = ()) -> None:
        pgid = self.groups.get(computer, 0)
        proc = self.spawner.spawn(role, pgid, rt.load_scaled(self.plan.start_timeout))
        self.groups.setdefault(computer, proc.pid)
        self.children.append(_Child(role, computer, proc, tasks))

    def _wait_ready(self, roles: list[str]) -> None:
        limit = rt.load_scaled(self.plan.start_timeout)  # seconds of a fair share of CPU
        end = time.monotonic() + limit
        while True:
            dead = self._dead_child()
            if dead:
                raise ExecutiveFault(dead)
            states = {r: self.bus.stats(r).get("state") for r in roles}
            if all(s == TASK_READY for s in states.values()):
                return
            bad = [r for r, s in states.items() if s == TASK_FAULT]
            if bad:
                raise ExecutiveFault(f"task {bad[0]!r} failed in setup: "
                                     f"{self.bus.stats(bad[0]).get('msg')}")
            if time.monotonic() > end:
                late = [r for r, s in states.items() if s != TASK_READY]
                raise ExecutiveFault(f"not ready within {limit:.0f} s (start_timeout "
                                     f"{self.plan.start_timeout:g} s x load per CPU): {late}")
            time.sleep(0.005)

    def pid_of(self, task: str) -> int:
        """The pid of the process that runs ``task`` (its own, or its computer's shared
        one; or of the clock); KeyError if no such process was started."""
        for c in self.children:
            if task in c.tasks or task == c.role:
                return c.proc.pid
        raise KeyError(task)

    # ------------------------------------------------------------------ watchdog
    def _dead_child(self, timeout: float = 0.0) -> str | None:
        """Reason text if a child has exited (waits up to ``timeout`` s on the pidfds)."""
        if self._poller is None or self._polled != len(self.children):
            self._poller, self._polled = select.poll(), len(self.children)
            self._fds = {c.pidfd: c for c in self.children if c.pidfd is not None}
            for fd in self._fds:
                self._poller.register(fd, select.POLLIN)
        if self._fds:
            cands = [self._fds[fd] for fd, _ in self._poller.poll(timeout * 1000)]
        else:  # pragma: no cover
            time.sleep(timeout)
            cands = []
        cands += [c for c in self.children if c.pidfd is None]
        for c in cands:
            rc = c.proc.poll()
            if rc is None and isinstance(c.proc, ForkedProc):  # its exit report is on the way
                try:
                    rc = c.proc.wait(0.2)
                except subprocess.TimeoutExpired:
                    rc = None
            if rc is not None:
                where = c.computer if c.tasks in ((), (c.role,)) else \
                    f"{c.computer}: tasks {', '.join(c.tasks)}"
                return f"{c.role} (pid {c.proc.pid}, {where}) {_exit_text(rc)}" \
                    + self._fault_text(c)
        return None

    def _fault_text(self, c: _Child) -> str:
        """": <the fault message>" of the (first) task of child ``c`` in the fault state
        (a shared process names the task), or ""."""
        if self.bus is None:
            return ""
        for role in c.tasks or (c.role,):
            if role not in self.bus.schema.roles:  # the spawner
                continue
            st = self.bus.stats(role)
            msg = st.get("msg")
            if msg and st.get("state") == TASK_FAULT:
                return f": {msg}" if role == c.role else f": task {role!r}: {msg}"
        return ""

    def check(self, timeout: float = 0.0) -> str | None:
        """One watchdog pass; returns the fault reason (and records it) or None."""
        if self.fault:
            return self.fault
        reason = self._dead_child(timeout)
        now = rt.now_ns()
        if reason is None and self.bus is not None:
            done = self.bus.ticks_done
            if done != self._last_done:
                self._last_done, self._last_progress = done, now
            if self.plan.mode == "realtime":
                period = round(self.plan.period * 1e9)
                if now - self._last_progress > self.plan.watchdog_periods * period:
                    stuck = self._stuck_tasks()
                    note = self.bus.stats("clock").get("msg")
                    what = (f"task {stuck[0]!r} not ticking (released, not done)" if stuck
                            else "clock not ticking" + (f" (last {note})"
                                                        if note.startswith("overrun") else ""))
                    reason = (f"{what}: no tick completed for "
                              f"{(now - self._last_progress) * 1e-9:.3f} s (last {done})")
                else:
                    tick = self.bus.tick
                    if self._lags is None:
                        self._lags = [(t.name, self.bus.stats(t.name),
                                       self.plan.watchdog_periods * t.divisor)
                                      for t in self.plan.tasks]
                    for name, stats, lag in self._lags:
                        last = stats.get("last_tick")
                        if tick - last > lag and tick >= lag:
                            reason = (f"task {name!r} not ticking: last run tick {last}, "
                                      f"clock at {tick}")
                            break
        if reason:
            self.fault = reason
            self.noticed_ns = now
        return reason

    def _stuck_tasks(self) -> list[str]:
        """Tasks released in the current tick that have not completed it."""
        bus = self.bus
        h = bus.header()
        return [t.name for t in self.plan.tasks
                if bus.stats(t.name).release_ns() >= h["release_ns"]
                and bus.stats(t.name).get("last_tick") < h["tick"]]

    # ------------------------------------------------------------------ running
    def step(self, n: int = 1, writes: Mapping[str, Any] | None = None,
             owner: str | None = None, meanwhile: Callable[[], None] | None = None) -> int:
        """Lockstep: advance ``n`` ticks, each after the previous completed; returns the
        last completed tick. ``writes``: fields the caller sets for the first of them (the
        runner's ``link_expect``, an operator's override), written stamped with that tick
        (``owner`` as :meth:`firmware_sim.bus.Bus.write`) once the previous tick's
        snapshot observers hold their snapshot (the chain's readers' tail): a caller
        writes the bus between ticks this way, never directly. ``meanwhile``: the
        caller's own work, called once while the first tick runs (its tasks on the other
        core); what it raises is raised when that tick is done. Raises
        :class:`ExecutiveFault` (after stopping) on a fault."""
        if self.plan.mode != "lockstep":
            raise RuntimeError("step() is for lockstep mode")
        bus = self.bus
        done = bus.sem("tickdone")
        chain = self._lockstep_chain()
        clock = bus.stats("clock")
        late: BaseException | None = None  # what ``meanwhile`` raised
        for i in range(n):
            reason = self._settle()
            if reason is None:
                # the step is the tick source: release tick k's first stage here (no
                # hand-over to the clock process; firmware_sim.chain)
                k = self._next_tick
                if writes and i == 0:
                    bus.write(writes, k, k * self.plan.period, owner=owner)
                t0 = rt.now_ns()
                bus.begin_tick(k, k * self.plan.period, t0)
                chain.release_from(0, k)
                released = rt.now_ns()
                # the watchdog's pass while the tick runs, off its path (a task that is
                # dead or stuck leaves the tick undone: _await_tick checks every 50 ms)
                reason = self.check()
                if reason is None and meanwhile is not None and i == 0:
                    try:
                        meanwhile()
                    except BaseException as exc:
                        late = exc
                reason = reason or self._await_tick(done, t0)
                if reason is None:
                    clock.record(k, (released - t0) * 1e-9, (rt.now_ns() - t0) * 1e-9, False)
                    self._next_tick = k + 1
                    self._unsettled = chain.reader_tail(k) is not None
            if reason:
                summary = self.stop(reason, fault=True)
                raise ExecutiveFault(reason, summary) from late
            if late is not None:
                raise late
        return self._next_tick - 1

    def _lockstep_chain(self) -> Any:
        if self._chain is None:
            from firmware_sim.chain import StageChain

            self._chain = StageChain(self.bus, self.plan)
        return self._chain

    def _settle(self) -> str | None:
        """Lockstep: wait until the last tick's snapshot observers (the logger) hold their
        snapshot (:mod:`firmware_sim.chain`, readers' tail), so the bus may be written; at
        once when they do. The fault reason or None."""
        if not self._unsettled:
            return None
        reason = self._await_tick(self.bus.sem("snapped"), rt.now_ns())
        if reason is None:
            self._unsettled = False
        return reason

    def _await_tick(self, sem: posix_ipc.Semaphore, t0: int) -> str | None:
        """Wait for ``sem`` (a tick's end), watching the children every 50 ms; the fault
        reason (a dead task, or nothing within ``lockstep_timeout`` of ``t0``) or None."""
        timeout_ns = round(self.plan.lockstep_timeout * 1e9)
        while True:
            try:
                sem.acquire(0.05)
                return None
            except posix_ipc.BusyError:
                reason = self.check()
                if reason is None and rt.now_ns() - t0 > timeout_ns:
                    stuck = self._stuck_tasks()
                    who = f": task {stuck[0]!r} not ticking" if stuck else ""
                    reason = self.fault = (f"lockstep tick {self.bus.tick} not done within "
                                           f"{self.plan.lockstep_timeout} s{who}")
                    self.noticed_ns = rt.now_ns()
                if reason:
                    return reason

    def run(self, duration: float | None = None, ticks: int | None = None,
            on_poll: Callable[[Executive], None] | None = None) -> dict:
        """Run until ``duration`` s (realtime) / ``ticks`` ticks, a signal, or a fault;
        then stop and return the summary. SIGINT/SIGTERM stop cleanly (exit code 0)."""
        old = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                old[sig] = signal.signal(sig, self._on_signal)
            except ValueError:  # not the main thread: the caller handles signals
                pass
        try:
            if self.plan.mode == "lockstep":
                while self._signal is None and (ticks is None or self._next_tick < ticks):
                    self.step()
                    if on_poll:
                        on_poll(self)
            else:
                end = None if duration is None else rt.now_ns() + round(duration * 1e9)
                slice_s = min(self.plan.period / 4, 0.02)
                while self._signal is None:
                    if end is not None and rt.now_ns() >= end:
                        break
                    if ticks is not None and self.bus.ticks_done + 1 >= ticks:
                        break
                    if self.check(slice_s):
                        break
                    if on_poll:
                        on_poll(self)
        except ExecutiveFault:
            return self.summary
        finally:
            for s, h in old.items():
                signal.signal(s, h)
        if self.fault:
            return self.stop(self.fault, fault=True)
        return self.stop(self._signal or "end of run", fault=False)

    def _on_signal(self, signum: int, frame: object) -> None:
        self._signal = signal.Signals(signum).name

    # ------------------------------------------------------------------ stopping
    def stop(self, reason: str, fault: bool = False) -> dict:
        """Shut everything down (safe state first); return and keep the summary."""
        if self.summary is not None:
            return self.summary
        t_stop = rt.now_ns()
        steal = rt.host_steal_ns()
        bus = self.bus
        safe_report: dict[str, Any] = {}
        timing: dict[str, Any] = {}
        header: dict[str, Any] = {}
        late = self._settle() if bus is not None and not fault else None
        if late:  # the last tick's snapshot is taken before the stop writes a thing
            reason, fault = late, True
        if bus is not None:
            self._unlocked(lambda: bus.set_state(STATE_STOPPING))
            safe_report = self._safe_state()
            for u in self.units:
                bus.sem(f"rel.{u}").release()
            bus.sem("go").release()  # (the lockstep clock idles on it)
        self._reap()
        if bus is not None:
            header = bus.header()
            for role in bus.schema.roles:
                s = bus.stats(role).summary()
                s["state"] = TASK_STATE_NAMES.get(s["state"], str(s["state"]))
                timing[role] = s
            bus.set_state(STATE_STOPPED)
            bus.close()
        left = unlink_all(self.prefix) if self.prefix else []
        remaining = leftovers(self.prefix) if self.prefix else []
        for c in self.children:
            c.close()
        self.summary = {
            "reason": reason,
            "fault": bool(fault),
            "exit_code": 1 if fault else 0,
            "mode": self.plan.mode,
            "period_s": self.plan.period,
            "ticks_done": header.get("ticks_done", -1) + 1 if header else 0,
            "stages": self.plan.stages,
            "noticed_ns": self.noticed_ns,
            "stop_ns": t_stop,
            "safe_state": safe_report,
            "lock_recoveries": header.get("recoveries", 0),
            "lock_breaks": list(self.lock_breaks),
            "torn_repairs": header.get("torn_repairs", 0),
            "timing": timing,
            "host_steal_ms": (steal - self._steal0) / 1e6
            if steal is not None and self._steal0 is not None else None,
            "children": {c.role: {"pid": c.proc.pid, "computer": c.computer,
                                  "exit": c.proc.returncode, "tasks": list(c.tasks)}
                         for c in self.children},
            "unlinked_at_stop": left,
            "leftover_names": remaining,
            "notes": list(self.plan.notes),
        }
        return self.summary

    def _unlocked(self, call: Callable[[], Any]) -> Any:
        """``call``, a bus operation of the shutdown. A child that holds the bus lock and
        does not let go (stopped or hung inside a critical section: the bus raises
        BusTimeout after its lock timeout, the holder alive) would keep every other process
        from its safe state: it is killed (SIGKILL), named in ``lock_breaks``, and the call
        retried - the bus then recovers the lock of a dead holder."""
        try:
            return call()
        except BusTimeout:
            holder = self.bus.header()["lock_holder"]
            c = next((c for c in self.children if c.proc.pid == holder), None)
            if c is None:
                raise
            os.kill(holder, signal.SIGKILL)
            end = time.monotonic() + 2.0
            while pid_alive(holder) and time.monotonic() < end:
                time.sleep(0.005)
            self.lock_breaks.append(c.role)
            return call()

    def _safe_state(self) -> dict[str, Any]:
        """Actuators to their safe values, first. Returns {field: {value, by}}."""
        bus = self.bus
        safe = {f.name: f for f in bus.schema.fields if f.safe is not None}
        if not safe:
            return {}
        writers = {f.writer for f in safe.values()}
        unit = self.plan.unit_of()
        alive = {r: c for c in self.children if c.proc.poll() is None
                 for r in c.tasks or (c.role,)}
        for u in {unit[w] for w in writers if w in alive}:
            bus.sem(f"rel.{u}").release()
        end = time.monotonic() + 1.0
        for w in writers:
            c = alive.get(w)
            while c is not None and time.monotonic() < end:
                st = bus.stats(w).get("state")
                if st in (TASK_STOPPED, TASK_FAULT) or c.proc.poll() is not None:
                    break
                time.sleep(0.001)
        report: dict[str, Any] = {}
        samples = bus.read(safe)
        override: dict[str, Any] = {}
        tick, t, _ = bus.tick_info()
        for n, f in safe.items():
            s = samples[n]
            ok = s.valid and bool(np.all(np.asarray(s.value) == f.safe)) and \
                bus.stats(f.writer).get("state") == TASK_STOPPED
            if ok:
                report[n] = {"value": f.safe, "by": f.writer}
            else:
                override[n] = f.safe_value()
                report[n] = {"value": f.safe, "by": "supervisor"}
        if override:
            bus.write(override, max(tick, 0), t)
            hook = self.config.safe_hook
            if hook is not None:
                try:
                    if isinstance(hook, str):
                        hook = load_class(hook)
                    hook(bus, {n: safe[n].safe for n in override})
                    for n in override:
                        report[n]["hook"] = self.plan.safe_hook
                except Exception as exc:  # recorded, shutdown goes on
                    for n in override:
                        report[n]["hook_error"] = repr(exc)
        return report

    def _reap(self, grace: float = 2.0) -> None:
        """Wait for the tasks to exit, then SIGTERM / SIGKILL their process groups; then
        let the spawner exit (it reports every exit status before it goes)."""
        tasks = [c for c in self.children if c.role != "spawner"]
        end = time.monotonic() + grace
        for c in tasks:
            try:
                c.proc.wait(max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        for sig, wait in ((signal.SIGTERM, 1.0), (signal.SIGKILL, 5.0)):
            live = [c for c in tasks if c.proc.poll() is None]
            if not live:
                break
            for pg in {self.groups[c.computer] for c in live}:
                try:
                    os.killpg(pg, sig)
                    os.killpg(pg, signal.SIGCONT)  # a stopped (hung) process must run to exit
                except ProcessLookupError:
                    pass
            for c in live:
                try:
                    c.proc.wait(wait)
                except subprocess.TimeoutExpired:
                    pass
        if self.spawner is not None:
            self.spawner.close()
            for c in tasks:
                c.proc.poll()


def _pgid(pid: int) -> int | None:
    try:
        return os.getpgid(pid)
    except ProcessLookupError:
        return None
