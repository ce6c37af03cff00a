"""Lockstep stage chaining: the last task of a stage to finish releases the next stage.

In lockstep the supervisor's step releases the first stage of tick k with due tasks
(firmware_sim.clock: in lockstep the step is the tick), and the tasks hand the tick on
among themselves: before a stage's release it gets (due tasks - 1) tokens on
its semaphore ``tok.<stage>``; a task that finishes its run takes a token without
waiting, and the one that finds none is the stage's last: it gives the next stage with due
tasks its tokens, stamps their release times and releases them - or, after the last
stage, sets the header's ``ticks_done`` and posts ``tickdone`` (the supervisor's
:meth:`~firmware_sim.supervisor.Executive.step` returns). One process hand-over per stage
instead of two (task -> clock -> next task), and none to start the tick. A shared
process (``lockstep_processes`` "firmware" or "computer") is one participant of each stage
it has due tasks in, so it hands the tick on to itself when its next stage is its own. The
stage order, hence every value read, is the clock's: tasks of one stage share no field
(firmware_sim.computers).

Readers' tail: the last stages of a tick may hold only snapshot observers (the logger,
:attr:`~firmware_sim.computers.PlannedTask.snapshot_only`), which write nothing. Once the
first of them is released the tick is done for every writer, so ``tickdone`` is posted
then, just before their release (the supervisor wakes first: its next plant step waits for
it, and a release first had it queued behind the logger's wake-up, ~250 us a tick); the
observers' own end (their snapshot taken) posts ``snapped`` instead, and the
supervisor waits for it before anything writes the bus again (the next tick, the runner's
own fields, the stop). The observers take the snapshot while the runner goes on with the
tick's bookkeeping and the next plant step, and every value they read is the one they
read before: nothing writes until they are done.

Realtime keeps the clock in the middle of every stage: it must cut a tick short at its
deadline (an overrun), which a chain could not.
"""

from __future__ import annotations

import math

import posix_ipc

from firmware_sim import rt
from firmware_sim.bus import Bus, RoleStats
from firmware_sim.computers import Plan


def sem_names(plan: Plan) -> list[str]:
    """The auxiliary semaphores a chained lockstep tick uses (the supervisor creates them)."""
    return [*(f"tok.{i}" for i in range(len(plan.stages))), "snapped"]


class StageChain:
    """One process's view of the chain (the supervisor's, or a task process's).

    The chain releases processes (:attr:`~firmware_sim.computers.Plan.units`), not tasks: a
    computer's shared process is released once per stage in which any of its tasks is due,
    runs them, and counts as one finisher of that stage."""

    def __init__(self, bus: Bus, plan: Plan) -> None:
        self.bus = bus
        self.stages = plan.stages
        self.divisor = {t.name: t.divisor for t in plan.tasks}
        self.stage_of = {t.name: t.stage for t in plan.tasks}
        self.units = plan.units
        self.tokens = [bus.sem(f"tok.{i}") for i in range(len(self.stages))]
        self.rel = {u: bus.sem(f"rel.{u}") for u in self.units}
        self.stats = {n: bus.stats(n) for n in self.divisor}
        self.tickdone = bus.sem("tickdone")
        self.snapped = bus.sem("snapped")
        self.readers = {t.name for t in plan.tasks if t.snapshot_only}
        self._tail: dict[int, int | None] = {}
        # which tasks of each stage are due repeats with the divisors' least common
        # multiple: per stage, (process, release semaphore, stats of its due tasks), made
        # once per phase
        self.cycle = math.lcm(1, *self.divisor.values())
        self._due: dict[int, list[list[tuple[str, posix_ipc.Semaphore, list[RoleStats]]]]] = {}

    def due(self, k: int) -> list[list[tuple[str, posix_ipc.Semaphore, list[RoleStats]]]]:
        """Per stage, (process, its release semaphore, stats of its tasks due) at tick
        ``k``, processes in plan order."""
        phase = k % self.cycle
        due = self._due.get(phase)
        if due is None:
            due = self._due[phase] = []
            for stage in self.stages:
                now = [n for n in stage if k % self.divisor[n] == 0]
                due.append([(u, self.rel[u], [self.stats[n] for n in now if n in roles])
                            for u, roles in self.units.items()
                            if any(n in roles for n in now)])
        return due

    def reader_tail(self, k: int) -> int | None:
        """The first stage of tick ``k``'s readers' tail (module docstring): from it on,
        every process due runs only snapshot observers; None if the tick has no such tail."""
        phase = k % self.cycle
        if phase not in self._tail:
            start = None
            for j, due in reversed(list(enumerate(self.due(k)))):
                if not due:
                    continue
                if not all(set(self.units[u]) <= self.readers for u, _, _ in due):
                    break
                start = j
            self._tail[phase] = start
        return self._tail[phase]

    def unit_due(self, unit: str, k: int) -> list[tuple[int, list[str]]]:
        """(stage, its tasks due at tick ``k``) for each stage in which process ``unit``
        has tasks due, in order: the releases that process gets in tick ``k``."""
        roles = self.units[unit]
        out = [(i, [n for n in stage if n in roles and k % self.divisor[n] == 0])
               for i, stage in enumerate(self.stages)]
        return [(i, names) for i, names in out if names]

    def release_from(self, i: int, k: int) -> None:
        """Release the first stage >= ``i`` that has tasks due at tick ``k`` (the first
        stage of the readers' tail: and post ``tickdone``); past the last stage, end the
        tick (``snapped`` after a readers' tail, else ``tickdone``)."""
        phase = self.due(k)
        tail = self.reader_tail(k)
        for j in range(i, len(self.stages)):
            due = phase[j]
            if due:
                if j == tail:  # only readers from here on: done for every writer; the
                    # supervisor first, whose next plant step waits for it, then the
                    # readers, who have until the next tick's first write (_settle)
                    self.tickdone.release()
                for _ in range(len(due) - 1):  # tokens first: a quick process must not
                    self.tokens[j].release()  # think itself the last
                for _, rel, stats in due:
                    now = rt.now_ns()
                    for st in stats:
                        st.set_release_ns(now)
                    rel.release()
                return
        self.bus.set_header(ticks_done=k)
        (self.tickdone if tail is None else self.snapped).release()

    def finished(self, unit: str, k: int, stage: int | None = None) -> None:
        """Process ``unit`` has finished (or answered) its runs of tick ``k`` in ``stage``
        (default: the stage of the task ``unit`` names): the stage's last process hands the
        tick on (a process due alone in its stage is its last: no token to try)."""
        i = self.stage_of[unit] if stage is None else stage
        if len(self.due(k)[i]) > 1:
            try:
                self.tokens[i].acquire(0)
                return  # others of the stage are still running
            except posix_ipc.BusyError:
                pass
        self.release_from(i + 1, k)
