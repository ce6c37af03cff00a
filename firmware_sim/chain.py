"""Lockstep stage chaining: the last task of a stage to finish releases the next stage.

In lockstep the supervisor's step releases the first stage of tick k with due tasks
(firmware_sim.clock: in lockstep the step is the tick), and the tasks hand the tick on
among themselves: before a stage's release it gets (due tasks - 1) tokens on
its semaphore ``tok.<stage>``; a task that finishes its run takes a token without
waiting, and the one that finds none is the stage's last: it gives the next stage with due
tasks its tokens, stamps their release times and releases them - or, after the last
stage, sets the header's ``ticks_done`` and posts ``tickdone`` (the supervisor's
:meth:`~firmware_sim.supervisor.Executive.step` returns). One process hand-over per stage
instead of two (task -> clock -> next task), and none to start the tick. The stage order,
hence every value read, is the clock's: tasks of one stage share no field
(firmware_sim.computers).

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
    return [f"tok.{i}" for i in range(len(plan.stages))]


class StageChain:
    """One process's view of the chain (the clock's, or a task's)."""

    def __init__(self, bus: Bus, plan: Plan) -> None:
        self.bus = bus
        self.stages = plan.stages
        self.divisor = {t.name: t.divisor for t in plan.tasks}
        self.stage_of = {n: i for i, stage in enumerate(self.stages) for n in stage}
        self.tokens = [bus.sem(f"tok.{i}") for i in range(len(self.stages))]
        self.rel = {n: bus.sem(f"rel.{n}") for n in self.divisor}
        self.stats = {n: bus.stats(n) for n in self.divisor}
        self.tickdone = bus.sem("tickdone")
        # which tasks of each stage are due repeats with the divisors' least common
        # multiple: (semaphore, stats) of the due tasks per stage, made once per phase
        self.cycle = math.lcm(1, *self.divisor.values())
        self._due: dict[int, list[list[tuple[posix_ipc.Semaphore, RoleStats]]]] = {}

    def due(self, k: int) -> list[list[tuple[posix_ipc.Semaphore, RoleStats]]]:
        """Per stage, (release semaphore, stats) of its tasks due at tick ``k``."""
        phase = k % self.cycle
        due = self._due.get(phase)
        if due is None:
            due = self._due[phase] = [
                [(self.rel[n], self.stats[n]) for n in stage if k % self.divisor[n] == 0]
                for stage in self.stages]
        return due

    def release_from(self, i: int, k: int) -> None:
        """Release the first stage >= ``i`` that has tasks due at tick ``k``; past the last
        stage, end the tick."""
        phase = self.due(k)
        for j in range(i, len(self.stages)):
            due = phase[j]
            if due:
                for _ in range(len(due) - 1):  # tokens first: a quick task must not
                    self.tokens[j].release()  # think itself the last
                for rel, stats in due:
                    stats.set_release_ns(rt.now_ns())
                    rel.release()
                return
        self.bus.set_header(ticks_done=k)
        self.tickdone.release()

    def finished(self, role: str, k: int) -> None:
        """``role`` has finished (or answered) its run of tick ``k``: the stage's last task
        hands the tick on (a task due alone in its stage is its last: no token to try)."""
        i = self.stage_of[role]
        if len(self.due(k)[i]) > 1:
            try:
                self.tokens[i].acquire(0)
                return  # others of the stage are still running
            except posix_ipc.BusyError:
                pass
        self.release_from(i + 1, k)
