"""The clock (the OS-9 GESPAC's role): paces the tick and releases the tasks, stage by stage.

One code path for both time modes; only the :class:`TimeSource` differs:

* :class:`RealtimeSource`: tick k is due at ``t0 + k * period`` on CLOCK_MONOTONIC (absolute
  deadlines through ``clock_nanosleep(TIMER_ABSTIME)``, never ``sleep(period)``);
  executive time of tick k is ``k * period``. If the clock wakes after the *next* deadline it
  skips to the first future one and counts the skipped ticks as overruns.
* :class:`LockstepSource`: tick k starts when somebody posts the ``step`` semaphore
  (:meth:`firmware_sim.supervisor.Executive.step`, driven by the plant reporting its step
  done); executive time is still ``k * period`` and nothing depends on the wall clock, so
  the same inputs give the same bus history.

Per tick the clock writes (tick, time, release time) into the bus header, then for each
stage posts the release semaphore of every task due this tick (``k % divisor == 0``) and
waits for their done semaphores. In realtime the wait ends at the next deadline (an
unfinished task is an overrun: the remaining stages are skipped for that tick, and the
clock's ``msg`` names the task, ``overrun: task 'dcc' not done by the deadline of tick k``,
for the supervisor's watchdog); in lockstep
it lasts until the task finishes (the supervisor's watchdog handles a hung task). After the
last stage it sets ``ticks_done`` and, in lockstep, posts ``tickdone``. In lockstep the
clock releases only the first stage and the tasks release each next one themselves
(:mod:`firmware_sim.chain`: one hand-over per stage instead of two); the last task of the
tick sets ``ticks_done`` and posts ``tickdone``, and the clock records the tick after it.
"""

from __future__ import annotations

from typing import Protocol

from firmware_sim import rt
from firmware_sim.bus import STATE_STOPPING, Bus
from firmware_sim.computers import Plan
from firmware_sim.task import (
    TASK_READY,
    TASK_RUNNING,
    TASK_STOPPED,
    WAIT_SLICE,
    StopFlag,
    effective_priority,
    wait_sem,
)


class TimeSource(Protocol):
    def start(self, now_ns: int) -> None: ...

    def wait(self, k: int) -> tuple[int, int] | None:
        """Block until tick ``k`` is due; return (wake ns, reference ns) or None to stop."""

    def deadline(self, k: int) -> int | None:
        """CLOCK_MONOTONIC ns by which tick ``k`` must be done (None: no deadline)."""

    def after(self, k: int, now_ns: int) -> int:
        """The next tick number to run after tick ``k`` completed at ``now_ns``."""


class RealtimeSource:
    """Wall-clock pacing to absolute deadlines."""

    def __init__(self, period_ns: int, spin_ns: int = 0) -> None:
        self.period_ns, self.spin_ns = period_ns, spin_ns
        self.t0 = 0

    def start(self, now_ns: int) -> None:
        self.t0 = now_ns + self.period_ns  # first deadline one period after "go"

    def due(self, k: int) -> int:
        return self.t0 + k * self.period_ns

    def wait(self, k: int) -> tuple[int, int] | None:
        due = self.due(k)
        return rt.sleep_until(due, self.spin_ns), due

    def deadline(self, k: int) -> int | None:
        return self.due(k + 1)

    def after(self, k: int, now_ns: int) -> int:
        nxt = k + 1
        if now_ns > self.due(nxt):  # already late for tick k+1: skip to a future deadline
            nxt = (now_ns - self.t0) // self.period_ns + 1
        return nxt


class LockstepSource:
    """Ticks released by the ``step`` semaphore; as fast as the stepper goes."""

    def __init__(self, bus: Bus, stop: StopFlag) -> None:
        self.bus, self.stop = bus, stop
        self.sem = bus.sem("step")

    def start(self, now_ns: int) -> None:
        pass

    def wait(self, k: int) -> tuple[int, int] | None:
        while not wait_sem(self.sem, WAIT_SLICE):
            if self.stop or self.bus.state >= STATE_STOPPING:
                return None
        return rt.now_ns(), int(self.bus.header()["step_ns"])

    def deadline(self, k: int) -> int | None:
        return None

    def after(self, k: int, now_ns: int) -> int:
        return k + 1


def run_clock(bus: Bus, stop: StopFlag) -> int:
    """The clock process: set its policy, wait for "go", tick until stopped."""
    plan = Plan.from_json(bus.schema.extra["plan"])
    stats = bus.stats("clock")
    import os

    stats.set(pid=os.getpid())
    pol = rt.set_policy(effective_priority(plan.clock_priority, plan.mode))
    stats.set(msg=pol.note, state=TASK_READY)
    period_ns = round(plan.period * 1e9)
    source: TimeSource
    if plan.mode == "realtime":
        source = RealtimeSource(period_ns, round(plan.spin_us * 1e3))
    else:
        source = LockstepSource(bus, stop)
    tasks = {t.name: t for t in plan.tasks}
    rel = {n: bus.sem(f"rel.{n}") for n in tasks}
    done = {n: bus.sem(f"done.{n}") for n in tasks}
    tstats = {n: bus.stats(n) for n in tasks}
    stages = plan.stages
    chain = None
    if plan.mode == "lockstep":
        from firmware_sim.chain import StageChain

        chain = StageChain(bus, plan)
    go = bus.sem("go")
    tickdone = bus.sem("tickdone")
    if plan.gc_freeze:
        rt.freeze_heap()
    gcw = rt.GcWatch().install()  # the loop's collections, not start-up's
    while not wait_sem(go, WAIT_SLICE):
        if stop or bus.state >= STATE_STOPPING:
            return 0
    start = rt.now_ns()
    source.start(start)
    bus.set_header(t0_ns=getattr(source, "t0", start), period_ns=period_ns)
    stats.set(state=TASK_RUNNING)
    k = 0
    realtime = plan.mode == "realtime"
    steal_mark = rt.host_steal_ns() if realtime else None
    while not stop and bus.state < STATE_STOPPING:
        got = source.wait(k)
        if got is None or stop or bus.state >= STATE_STOPPING:
            break
        wake, ref = got
        bus.set_header(tick=k, time=k * plan.period, release_ns=wake)
        deadline = source.deadline(k)
        complete = True
        if chain is not None:  # lockstep: the tasks hand the tick on (firmware_sim.chain)
            chain.release_from(0, k)
            while not wait_sem(chain.chain, WAIT_SLICE):
                if stop or bus.state >= STATE_STOPPING:
                    complete = False
                    break
        for stage in (() if chain is not None else stages):
            due = [n for n in stage if k % tasks[n].divisor == 0]
            for n in due:
                tstats[n].set_release_ns(rt.now_ns())
                rel[n].release()
            for n in due:
                if not _wait_done(bus, stop, done[n], tstats[n], k, deadline):
                    if complete and deadline is not None:  # for the watchdog's reason
                        stats.set(msg=f"overrun: task {n!r} not done by the deadline of "
                                      f"tick {k}")
                    complete = False
            if not complete:
                break
        if complete and chain is None:  # (the chain's last task did both)
            bus.set_header(ticks_done=k)
            if deadline is None:
                tickdone.release()
        end = rt.now_ns()
        nxt = source.after(k, end)
        missed = (not complete) or (deadline is not None and end > deadline)
        stats.record(k, (wake - ref) * 1e-9, (end - wake) * 1e-9, missed, nxt - k - 1)
        if realtime:
            steal_mark = _attribute_miss(stats, missed, steal_mark)
        if gcw.collections != stats.get("gc_n"):
            stats.set(gc_n=gcw.collections, gc_max=gcw.max_s)
        k = nxt
    stats.set(state=TASK_STOPPED)
    return 0


def _attribute_miss(stats, missed: bool, mark: int | None) -> int | None:
    """Host steal since ``mark`` (the previous tick's end, ns): a missed tick during which
    the hypervisor took at least :data:`rt.HOST_MISS_STEAL_NS` is counted the host's
    (``missed_host``, with the steal summed in ``steal_missed``). Returns the new mark."""
    now = rt.host_steal_ns()
    if missed and now is not None and mark is not None and \
            now - mark >= rt.HOST_MISS_STEAL_NS:
        stats.set(missed_host=stats.get("missed_host") + 1,
                  steal_missed=stats.get("steal_missed") + (now - mark) * 1e-9)
    return now


def _wait_done(bus: Bus, stop: StopFlag, sem, tstats, k: int, deadline: int | None) -> bool:
    """Wait for task completion of tick ``k`` (ignoring a late post from an earlier tick)."""
    while True:
        if deadline is not None:
            remain = (deadline - rt.now_ns()) * 1e-9
            if remain <= 0:
                return False
            timeout = min(remain, WAIT_SLICE)
        else:
            timeout = WAIT_SLICE
        if wait_sem(sem, timeout):
            if tstats.get("last_tick") >= k:
                return True
            continue
        if stop or bus.state >= STATE_STOPPING:
            return False
