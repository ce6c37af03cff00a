"""The task model (DUNE task / MOOS app style) and the per-process task loop.

Write a task by subclassing :class:`Task`::

    class DepthFilter(Task):
        consumes = ("depth_raw",)          # bus fields read each run
        produces = ("depth",)              # bus fields this task alone writes
        frequency = 8.0                    # Hz; must divide the tick rate (None = every tick)

        def __init__(self, alpha: float = 0.5):   # params from the TaskSpec
            self.alpha = alpha
            self.z = None

        def on_new_mail(self, mail):       # only fields written since this task's last run
            self.z = mail["depth_raw"].value

        def iterate(self, tick, inputs):   # every run; inputs = all consumed fields
            if self.z is not None:          # (a Sample has .value .seq .tick .stamp .valid)
                return {"depth": self.z}    # written atomically, stamped with tick.time

The framework does all bus I/O: it waits for the clock's release, reads ``consumes`` in
one consistent snapshot, calls the hooks, writes what ``iterate`` returned (only fields in
``produces``), records lateness/execution time, and signals completion; it also applies the
task's injected faults (crash, hang, slow, off, stuck, delayed:
:mod:`firmware_sim.task_faults`). ``setup`` runs
once in the task's own process before the first tick (open drivers there), ``on_stop``
at shutdown (command actuators to a safe state there; the framework then writes the
``safe`` value of every produced field that declares one), ``teardown`` last. An
observer that produces nothing and has no injected faults (the logger) signals completion
as soon as it holds its snapshot of the tick, so its hooks run while the next stage or tick
goes on (its next release waits until they are done).

The process entry point is :func:`main` (``PREFIX ROLE``), started by the supervisor.
"""

from __future__ import annotations

import os
import signal
import sys
import traceback
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import posix_ipc

from firmware_sim import rt
from firmware_sim.bus import STATE_STOPPING, Bus, Sample
from firmware_sim.task_faults import InjectedFault, TaskFaults

if TYPE_CHECKING:  # computers imports this module (Task) when it checks a configuration
    from firmware_sim.computers import Plan

# per-role states in the stats block
TASK_NEW, TASK_READY, TASK_RUNNING, TASK_STOPPED, TASK_FAULT = 0, 1, 2, 3, 4
TASK_STATE_NAMES = {0: "new", 1: "ready", 2: "running", 3: "stopped", 4: "fault"}
WAIT_SLICE = 0.25  # s: how often a blocked task re-checks the stop flag and its parent


class Tick(NamedTuple):
    """The tick a run belongs to: number, executive time ``time`` (s since start; in
    lockstep the simulated time ``number * period``), the task's own period (s) and the
    CLOCK_MONOTONIC ns at which the clock released it."""

    number: int
    time: float
    period: float
    release_ns: int


class Task:
    """Base class of every task. Override the hooks; declare the class attributes."""

    consumes: ClassVar[tuple[str, ...]] = ()
    produces: ClassVar[tuple[str, ...]] = ()
    frequency: ClassVar[float | None] = None
    priority: ClassVar[int | None] = None
    #: an observer reads every field (``consumes`` is ignored) and runs after all others
    observer: ClassVar[bool] = False

    name: str = ""
    period: float = 0.0
    bus: Bus | None = None

    def setup(self) -> None:
        """Once, in the task's process, before the first tick."""

    def on_new_mail(self, mail: Mapping[str, Sample]) -> None:
        """Consumed fields written since this task's previous run (MOOS OnNewMail)."""

    def iterate(self, tick: Tick, inputs: Mapping[str, Sample]) -> Mapping[str, Any] | None:
        """Every run (MOOS Iterate). Return {field: value} for (some of) ``produces``."""
        return None

    def on_stop(self) -> Mapping[str, Any] | None:
        """At shutdown, before the framework writes the safe values. May return outputs."""
        return None

    def teardown(self) -> None:
        """Last, after ``on_stop`` (close drivers)."""


def effective_priority(priority: int | None, mode: str) -> int | None:
    """SCHED_FIFO only in realtime mode: lockstep has no wall-clock deadline, and FIFO
    hand-overs measured slower here (tick ~0.8 ms vs ~0.35 ms for the demo wiring)."""
    return priority if mode == "realtime" else None


class StopFlag:
    """Set by SIGTERM (the handler only sets it: raising inside a handler could leave the
    bus lock taken). SIGINT is ignored in children: Ctrl-C is the supervisor's business."""

    def __init__(self) -> None:
        self.reason = ""

    def install(self) -> StopFlag:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, self._handler)
        return self

    def _handler(self, signum: int, frame: object) -> None:
        self.reason = signal.Signals(signum).name

    def __bool__(self) -> bool:
        return bool(self.reason)


def wait_sem(sem: posix_ipc.Semaphore, timeout: float) -> bool:
    """Acquire with timeout; False on timeout or when a signal interrupted the wait."""
    try:
        sem.acquire(timeout)
        return True
    except (posix_ipc.BusyError, posix_ipc.SignalError):
        return False


class TaskRun:
    """One task in its process: its instance, fault schedule and per-run bookkeeping.

    :func:`run_unit` owns the process (its release semaphore, scheduling policy, heap
    freeze, stop flag) and calls :meth:`run` for each release of the task; ``finish_early``
    is what an observer that signals done after its snapshot calls (its process's hand-on).
    """

    def __init__(self, bus: Bus, plan: Plan, role: str, stop: StopFlag) -> None:
        self.bus, self.role, self.stop = bus, role, stop
        self.spec = spec = plan.task(role)
        self.stats = bus.stats(role)
        self.safe = {f.name: f.safe_value() for f in bus.schema.fields
                     if f.name in spec.produces and f.safe is not None}
        self.produces = set(spec.produces)
        self.realtime = plan.mode == "realtime"
        self.period = plan.period * spec.divisor
        # an observer with no outputs and no faults (the logger) owes the tick only its
        # snapshot: it signals done right after reading, and its hooks (encoding, writing)
        # run while the clock goes on; the next release waits until they are finished
        self.snapshot_done = spec.snapshot_only
        self.finish_early: Any = None
        self.task: Task | None = None
        self.faults: TaskFaults | None = None
        self.consumes = tuple(spec.consumes)
        self.last_seq = dict.fromkeys(self.consumes, 0)
        self.last_tick = -1
        self.code = 0

    def setup(self) -> None:
        """Build the task and run its ``setup`` (in this process; :func:`run_unit` reports
        ready once every task of the process is set up)."""
        from firmware_sim.computers import load_class

        spec, stop = self.spec, self.stop
        self.stats.set(pid=os.getpid())
        self.faults = TaskFaults(self.role, spec.faults, self.period, "realtime"
                                 if self.realtime else "lockstep", lambda: bool(stop))
        task = self.task = load_class(spec.cls)(**spec.params)
        task.name, task.period, task.bus = self.role, self.period, self.bus
        task.setup()

    def run(self, wake: int, extra: int = 0, now_ns: Any = rt.now_ns) -> int:
        """One release: read the consumed fields, run the hooks (and the injected faults),
        write the outputs and record the timing; ``wake``: CLOCK_MONOTONIC ns when the
        process woke for it (lateness is measured to it, execution from the call).
        Returns the tick number it belonged to."""
        bus, stats, task, faults, role = self.bus, self.stats, self.task, self.faults, self.role
        start = now_ns()
        if self.last_tick < 0:
            stats.set(state=TASK_RUNNING)
        # a snapshot observer (the logger) holds the lock only to copy the fields
        number, t, inputs = bus.read_tick(self.consumes, copied=self.snapshot_done)
        release_ns = stats.release_ns()
        if self.snapshot_done:
            stats.set(last_tick=number)
            self.finish_early(number)
        last_tick, divisor = self.last_tick, self.spec.divisor
        skipped = max(0, (number - last_tick) // divisor - 1) if last_tick >= 0 else 0
        last_seq = self.last_seq
        mail = {n: s for n, s in inputs.items() if s.seq != last_seq[n]}
        tick = Tick(number, t, self.period, release_ns)
        added_s, overran = 0.0, False
        if faults:  # no injected faults (the usual case): the hooks are skipped altogether
            if faults.busy(t):  # lockstep: still inside an overrunning run (task_faults)
                stats.set(last_tick=number)  # answered, not run: the clock goes on
                return number
            pending = faults.take_pending()
            if pending is not None:  # lockstep: an overrun completes now, at this tick
                _write(bus, role, number, t, faults.outputs(
                    t, _run_hooks(task, role, self.produces, *pending)))
            faults.before_run(t)
            for n, s in mail.items():
                last_seq[n] = s.seq
            added_s = faults.delay(t)
            overran = faults.defer(t, added_s, (tick, inputs, mail))
            if not overran:
                faults.sleep(added_s)  # realtime: a real wait; lockstep: nothing to wait
                _write(bus, role, number, t, faults.outputs(
                    t, _run_hooks(task, role, self.produces, tick, inputs, mail)))
        else:
            for n, s in mail.items():
                last_seq[n] = s.seq
            _write(bus, role, number, t, _run_hooks(task, role, self.produces, tick, inputs,
                                                    mail))
        end = now_ns()
        # missed: the next release came (realtime: or its time passed - the clock may
        # have skipped ahead without releasing yet) before this run completed
        # (lockstep: a snapshot-done observer overlaps the next tick by design)
        realtime = self.realtime
        missed = (overran or (bus.tick >= number + divisor
                              and (realtime or not self.snapshot_done))
                  or (realtime and (end - release_ns) * 1e-9 > self.period))
        stats.record(number, (wake - release_ns) * 1e-9,
                     (end - start) * 1e-9 + (0.0 if realtime else added_s), missed,
                     max(skipped, extra))
        self.last_tick = number
        return number

    def fail(self, exc: BaseException) -> None:
        """This task raised (or met its injected crash): report it."""
        self.code = 1
        self.stats.set(state=TASK_FAULT, msg=f"{type(exc).__name__}: {exc}"[:160])
        if isinstance(exc, InjectedFault):  # scheduled, not a bug: one line, no traceback
            print(f"task {self.role}: {exc}", file=sys.stderr)
        else:
            traceback.print_exc()

    def shutdown(self) -> None:
        """``on_stop``, the safe values, ``teardown``; the state stopped unless it failed."""
        _shutdown(self.bus, self.task, self.role, self.safe, self.stats, self.code)


def run_unit(bus: Bus, unit: str, stop: StopFlag) -> int:
    """The loop of one task process - one task, or (lockstep) a computer's shared process
    (:attr:`firmware_sim.computers.Plan.units`), which runs its tasks due in each stage it
    is released for, in plan order; returns the exit code."""
    from firmware_sim.computers import Plan

    plan = Plan.from_json(bus.schema.extra["plan"])
    roles = plan.units[unit]
    runs = [TaskRun(bus, plan, r, stop) for r in roles]
    # (a shared process exists in lockstep only, where no task asks for a policy)
    pol = rt.set_policy(effective_priority(runs[0].spec.priority, plan.mode))
    for r in runs:
        r.stats.set(msg=pol.note)
    rel = bus.sem(f"rel.{unit}")
    chain: Any = None
    if plan.mode == "lockstep":  # the last of a stage releases the next (firmware_sim.chain)
        from firmware_sim.chain import StageChain

        chain = StageChain(bus, plan)

        def finish(number: int, stage: int | None = None) -> None:
            chain.finished(unit, number, stage)
    else:
        done = bus.sem(f"done.{unit}")

        def finish(number: int, stage: int | None = None) -> None:
            done.release()
    ppid = os.getppid()
    alone = runs[0] if len(runs) == 1 else None
    if alone is not None and alone.snapshot_done:
        alone.finish_early = finish
    # a shared process: per phase of the divisors, (stage, its tasks due) of each release
    order: dict[int, list[tuple[int, list[TaskRun]]]] = {}
    by_role = {r.role: r for r in runs}
    current: TaskRun | None = None
    try:
        for current in runs:
            current.setup()
        current = None
        if pol.policy == "fifo":  # setup's threads (Zenoh's) hold the GIL in callbacks
            runs[0].stats.set(msg=f"{pol.note}; {rt.boost_threads(pol.priority)} more threads")
        if plan.gc_freeze:
            rt.freeze_heap()
        gcw = rt.GcWatch().install()  # the loop's collections, not start-up's
        gc_n = 0
        for r in runs:
            r.stats.set(state=TASK_READY)
        now_ns = rt.now_ns
        tick_k, pos = -1, 0
        while True:
            if not wait_sem(rel, WAIT_SLICE):
                if stop or bus.state >= STATE_STOPPING or os.getppid() != ppid:
                    break
                continue
            wake = now_ns()
            if stop.reason or bus.state >= STATE_STOPPING:
                break
            if alone is not None:
                extra = 0
                while rel.value > 0:  # surplus releases pile up only if we overran
                    if wait_sem(rel, 0):
                        extra += 1
                current = alone
                number = alone.run(wake, extra)
                current = None
                if not alone.snapshot_done:
                    finish(number)
            else:
                k = bus.tick
                if k != tick_k:
                    tick_k, pos = k, 0
                phase = order.get(k % chain.cycle)
                if phase is None:
                    phase = order[k % chain.cycle] = [
                        (i, [by_role[n] for n in names]) for i, names in chain.unit_due(unit, k)]
                stage, due = phase[pos]
                pos += 1
                for current in due:
                    current.run(wake)
                current = None
                finish(k, stage)
            if gcw.collections != gc_n:
                gc_n = gcw.collections
                for r in runs:
                    r.stats.set(gc_n=gc_n, gc_max=gcw.max_s)
    except BaseException as exc:  # report, then still try to reach the safe state
        (current or runs[0]).fail(exc)
    finally:
        for r in runs:
            r.shutdown()
    return max(r.code for r in runs)


def _run_hooks(task: Task, role: str, produces: set[str], tick: Tick,
               inputs: Mapping[str, Sample], mail: Mapping[str, Sample]) -> dict | None:
    """One run's hooks on its inputs (``tick``, ``inputs``, ``mail`` as read at its
    release); returns its outputs (checked against ``produces``)."""
    if mail:
        task.on_new_mail(mail)
    out = task.iterate(tick, inputs)
    if out:
        bad = [k for k in out if k not in produces]
        if bad:
            raise RuntimeError(f"task {role!r} returned fields it does not produce: {bad}")
    return out


def _write(bus: Bus, role: str, number: int, t: float, out: Mapping[str, Any]) -> None:
    """Write a run's outputs stamped with tick ``number`` at time ``t`` (s) - the release
    itself, or the later tick at which a lockstep overrun or a delayed output completes."""
    if out:
        bus.write(out, number, t, owner=role)


def _shutdown(bus: Bus, task: Task | None, role: str, safe: dict, stats: Any,
              code: int) -> None:
    t = bus.tick_info()
    try:
        out = dict(task.on_stop() or {}) if task is not None else {}
        out.update(safe)
        if out:
            bus.write(out, t[0], t[1], owner=role)
    except Exception as exc:
        stats.set(state=TASK_FAULT, msg=f"on_stop: {type(exc).__name__}: {exc}"[:160])
        traceback.print_exc()
        code = 1
    finally:
        if task is not None:
            try:
                task.teardown()
            except Exception:
                traceback.print_exc()
    if code == 0:
        stats.set(state=TASK_STOPPED)


def main(argv: list[str] | None = None) -> int:
    """Child entry: ``PREFIX ROLE``; ROLE ``clock`` runs the clock, else the named task
    process (a task, or a computer's shared process)."""
    argv = sys.argv[1:] if argv is None else argv
    prefix, role = argv
    rt.reset_policy()  # never keep a policy inherited from whoever started us
    rt.die_with_parent(signal.SIGTERM)
    stop = StopFlag().install()
    bus = Bus.attach(prefix)
    try:
        if role == "clock":
            from firmware_sim.clock import run_clock

            return run_clock(bus, stop)
        return run_unit(bus, role, stop)
    finally:
        bus.close()


def spawner_main(prefix: str) -> int:
    """The spawner (a fork server): a fresh, single-threaded interpreter started by the
    supervisor with ``subprocess`` that imports the executive and every task class of the
    plan once, then forks one child per request. Forking a process that has no threads is
    safe, and a child then starts in milliseconds instead of re-importing numpy & co.

    Protocol on stdin/stdout (lines): ``spawn ROLE PGID`` -> ``pid ROLE PID``; whenever a
    child exits -> ``exit PID RC`` (RC as subprocess: -signal if killed). EOF on stdin:
    exit once every child has exited. Children get SIGTERM if the spawner dies, and the
    spawner if the supervisor dies.
    """
    import select

    from firmware_sim import clock  # noqa: F401  (pre-import for the children)
    from firmware_sim.computers import Plan, load_class

    rt.reset_policy()
    rt.die_with_parent(signal.SIGTERM)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    bus = Bus.attach(prefix)
    plan = Plan.from_json(bus.schema.extra["plan"])
    bus.close()
    for t in plan.tasks:
        load_class(t.cls)
    if plan.gc_freeze:
        rt.freeze_heap()  # what the children inherit: imported once, frozen once
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    signal.set_wakeup_fd(wake_w)
    children: dict[int, str] = {}
    buf, eof = b"", False
    while not (eof and not children):
        while children:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                break
            if pid == 0:
                break
            children.pop(pid, None)
            os.write(1, f"exit {pid} {os.waitstatus_to_exitcode(status)}\n".encode())
        try:
            ready, _, _ = select.select([wake_r] + ([] if eof else [0]), [], [], 0.5)
        except InterruptedError:
            continue
        if wake_r in ready:
            os.read(wake_r, 512)
        if 0 in ready:
            data = os.read(0, 4096)
            if not data:
                eof = True
            buf += data
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                cmd, role, pgid = line.decode().split()
                pid = os.fork()
                if pid == 0:
                    _forked_child(prefix, role, int(pgid), (wake_r, wake_w))
                try:
                    os.setpgid(pid, int(pgid) or pid)
                except OSError:  # the child did it first / already exec'd
                    pass
                children[pid] = role
                os.write(1, f"pid {role} {pid}\n".encode())
    return 0


def _forked_child(prefix: str, role: str, pgid: int, fds: tuple[int, int]) -> None:
    """In a freshly forked child of the spawner: detach from the protocol, run, exit."""
    code = 1
    try:
        os.setpgid(0, pgid)
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        for fd in fds:
            os.close(fd)
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)
        os.dup2(2, 1)  # prints go to stderr, never into the protocol pipe
        os.close(devnull)
        code = main([prefix, role])
    except BaseException:
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


if __name__ == "__main__":
    sys.exit(main())
