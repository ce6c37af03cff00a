"""The clock (the OS-9 GESPAC's role): paces the realtime tick and releases the tasks,
stage by stage.

:class:`RealtimeSource`: tick k is due at ``t0 + k * period`` on CLOCK_MONOTONIC (absolute
deadlines through ``clock_nanosleep(TIMER_ABSTIME)``, never ``sleep(period)``); executive
time of tick k is ``k * period``. If the clock wakes after the *next* deadline it skips to
the first future one and counts the skipped ticks as overruns.

Per tick the clock writes (tick, time, release time) into the bus header, then for each
stage posts the release semaphore of every task due this tick (``k % divisor == 0``) and
waits for their done semaphores until the next deadline (an unfinished task is an
overrun: the remaining stages are skipped for that tick, and the clock's ``msg`` names the
task, ``overrun: task 'dcc' not done by the deadline of tick k``, for the supervisor's
watchdog). After the last stage it sets ``ticks_done``. A tick that completes after its
deadline is a miss too, but not a tick the executive's stop cut short: its tasks exit at
the stop instead of running it, and the clock waits to the deadline in vain (such a last
tick was counted a miss: a stop lands in the ~3 ms a tick's stages take once in ~40).
After any miss the ``msg`` also says how late the clock woke and how long each stage took
(:func:`miss_note`), so that the summary alone tells where the time went.

Lockstep has no time to keep: the step is the tick. :meth:`Executive.step
<firmware_sim.supervisor.Executive.step>` writes the header of tick k (executive time
``k * period``, nothing from the wall clock, so the same inputs give the same bus history)
and releases the first stage itself, the tasks release each next one
(:mod:`firmware_sim.chain`), the tick's last writer posts ``tickdone`` (the logger's
snapshot, ``ticks_done`` and ``snapped`` follow: the chain's readers' tail), and the
supervisor records the tick in the clock's statistics. The clock
process stays up and idle (its place on the execution computer, its realtime job): one
process hand-over fewer per tick than a clock relaying the step.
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


def run_clock(bus: Bus, stop: StopFlag) -> int:
    """The clock process: set its policy, wait for "go", tick until stopped."""
    plan = Plan.from_json(bus.schema.extra["plan"])
    stats = bus.stats("clock")
    import os

    stats.set(pid=os.getpid())
    pol = rt.set_policy(effective_priority(plan.clock_priority, plan.mode))
    stats.set(msg=pol.note, state=TASK_READY)
    period_ns = round(plan.period * 1e9)
    go = bus.sem("go")
    if plan.mode != "realtime":  # the supervisor's step() is the tick (module docstring)
        while not wait_sem(go, WAIT_SLICE):
            if stop or bus.state >= STATE_STOPPING:
                return 0
        stats.set(state=TASK_RUNNING)
        while not stop and bus.state < STATE_STOPPING:
            wait_sem(go, WAIT_SLICE)  # posted again at stop
        stats.set(state=TASK_STOPPED)
        return 0
    source: TimeSource = RealtimeSource(period_ns, round(plan.spin_us * 1e3))
    tasks = {t.name: t for t in plan.tasks}
    rel = {n: bus.sem(f"rel.{n}") for n in tasks}
    done = {n: bus.sem(f"done.{n}") for n in tasks}
    tstats = {n: bus.stats(n) for n in tasks}
    stages = plan.stages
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
    steal_mark = rt.host_steal_ns()
    while not stop and bus.state < STATE_STOPPING:
        got = source.wait(k)
        if got is None or stop or bus.state >= STATE_STOPPING:
            break
        wake, ref = got
        bus.set_header(tick=k, time=k * plan.period, release_ns=wake)
        deadline = source.deadline(k)
        complete, pending = True, ""
        spans: list[tuple[list[str], int]] = []  # (due tasks, ns the stage took)
        for stage in stages:
            due = [n for n in stage if k % tasks[n].divisor == 0]
            begin = rt.now_ns()
            for n in due:
                tstats[n].set_release_ns(rt.now_ns())
                rel[n].release()
            for n in due:
                if not _wait_done(bus, stop, done[n], tstats[n], k, deadline):
                    if complete:  # for the watchdog's reason
                        pending = f"task {n!r} not done by the deadline of tick {k}"
                        stats.set(msg=f"overrun: {pending}")
                    complete = False
            if due:
                spans.append((due, rt.now_ns() - begin))
            if not complete:
                break
        if not complete and (stop or bus.state >= STATE_STOPPING):
            break  # the stop cut this tick short (its tasks exit instead of running it)
        if complete:
            bus.set_header(ticks_done=k)
        end = rt.now_ns()
        nxt = source.after(k, end)
        missed = (not complete) or end > deadline
        if missed:  # say where the tick's time went
            stats.set(msg=miss_note(k, wake - ref, end - deadline, spans, pending))
        stats.record(k, (wake - ref) * 1e-9, (end - wake) * 1e-9, missed, nxt - k - 1)
        steal_mark = _attribute_miss(stats, missed, steal_mark)
        if gcw.collections != stats.get("gc_n"):
            stats.set(gc_n=gcw.collections, gc_max=gcw.max_s)
        k = nxt
    stats.set(state=TASK_STOPPED)
    return 0


def miss_note(k: int, late_ns: int, over_ns: int, spans: list[tuple[list[str], int]],
              pending: str = "") -> str:
    """The clock's note on a missed tick ``k``: what was not done (``pending``, or how far
    past the deadline the tick completed, ``over_ns``), how late the clock woke
    (``late_ns``) and the stages' durations (ns; the unfinished one up to the deadline),
    slowest first, so that a miss is diagnosed from the summary alone. In ms:
    ``overrun: task 'logger' not done by the deadline of tick 12; woke +0.1; stages
    dcc 118.0, logger 5.9, dvl+adv 1.2``."""
    what = pending or f"tick {k} done {over_ns * 1e-6:.1f} ms after its deadline"
    parts = [f"{'+'.join(due)} {ns * 1e-6:.1f}"
             for due, ns in sorted(spans, key=lambda s: -s[1])]
    return f"overrun: {what}; woke +{late_ns * 1e-6:.1f}; stages " + ", ".join(parts)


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
