"""Lockstep stage chaining with tasks of several rates (firmware_sim.chain): which tasks are
due repeats with the divisors' least common multiple, a task due alone in its stage hands
the tick on without a token, several due together hand it on exactly once - whether each
task has its process or a computer's tasks share one (then two processes share each
stage when the tasks are split over both computers)."""

import dataclasses

import pytest

from firmware_sim.computers import ClockSpec, Computer, ExecutiveConfig, TaskSpec
from firmware_sim.demo import NoOp
from firmware_sim.schema import Field
from firmware_sim.supervisor import Executive

# stage 0: a 8 Hz, b 4 Hz, c 2 Hz (independent); stage 1: d 2 Hz (reads c), e 8 Hz (reads a)
RATES = {"a": 8.0, "b": 4.0, "c": 2.0, "d": 2.0, "e": 8.0}
READS = {"d": ("f_c",), "e": ("f_a",)}


EXECUTION = ("b", "e")  # split: these on the execution computer


def _cfg(split: bool) -> ExecutiveConfig:
    fields = tuple(Field(f"f_{n}", "f8", (), "", n) for n in RATES)
    tasks = tuple(TaskSpec(n, NoOp, consumes=READS.get(n, ()), produces=(f"f_{n}",),
                           frequency=hz) for n, hz in RATES.items())
    on_exec = EXECUTION if split else ()
    return ExecutiveConfig(fields=fields, computers=(
        Computer("mission", tuple(t for t in tasks if t.name not in on_exec)),
        Computer("execution", tuple(t for t in tasks if t.name in on_exec))),
        clock=ClockSpec(period=0.125, priority=None), mode="lockstep")


@pytest.mark.parametrize("processes,split", [("task", False), ("computer", False),
                                             ("computer", True), ("firmware", True)])
def test_multirate_stages_hand_each_tick_on_once(processes, split, nothing_left):
    ex = Executive(dataclasses.replace(_cfg(split), lockstep_processes=processes))
    ex.start()
    try:
        assert [sorted(s) for s in ex.plan.stages] == [["a", "b", "c"], ["d", "e"]]
        assert len(ex.plan.units) == {"task": 5, "computer": 2 if split else 1,
                                      "firmware": 1}[processes]
        done = []
        for _ in range(17):  # tick 0 .. 16: every phase of the 4-tick cycle, four times
            done.append(ex.step())
            # every task due at this tick has run it, none of a later one
            k = done[-1]
            for t in ex.plan.tasks:
                last = ex.bus.stats(t.name).get("last_tick")
                assert last == k - k % t.divisor, (t.name, k, last)
    finally:
        s = ex.stop("test")
    # one tick done per step: a stage handed on twice would end a tick early
    assert done == list(range(17))
    for n, hz in RATES.items():
        timing = s["timing"][n]
        div = round(8.0 / hz)
        assert timing["runs"] == 16 // div + 1, n
        assert (timing["overruns"], timing["missed"]) == (0, 0), n
    assert s["exit_code"] == 0
    nothing_left(s, ex.prefix)


class _Post:
    """A semaphore that records its posts in a shared journal."""

    def __init__(self, name: str, journal: list[str]) -> None:
        self.name, self.journal = name, journal

    def release(self) -> None:
        self.journal.append(self.name)


class _Stats:
    def set_release_ns(self, ns: int) -> None:
        pass


def test_the_tick_ends_for_the_supervisor_before_the_readers_are_released():
    """Only snapshot observers (the logger) are left after the writers' last stage: the
    chain posts ``tickdone`` first and releases the observers after, so the supervisor,
    whose next plant step waits for it, is not queued behind the logger's wake-up (its
    snapshot is awaited anyway before the next tick writes: ``snapped``)."""
    from types import SimpleNamespace

    from firmware_sim.chain import StageChain

    journal: list[str] = []
    bus = SimpleNamespace(sem=lambda what: _Post(what, journal), stats=lambda n: _Stats(),
                          set_header=lambda **kw: journal.append(f"ticks_done={kw}"))
    task = lambda name, stage, reader=False: SimpleNamespace(  # noqa: E731
        name=name, divisor=1, stage=stage, snapshot_only=reader)
    plan = SimpleNamespace(stages=[["motor"], ["logger"]],
                           tasks=[task("motor", 0), task("logger", 1, reader=True)],
                           units={"firmware.all": ("motor",), "logger": ("logger",)})
    chain = StageChain(bus, plan)
    assert chain.reader_tail(0) == 1
    chain.finished("firmware.all", 0, 0)  # the writers' last stage is done
    assert journal == ["tickdone", "rel.logger"]
    chain.finished("logger", 0, 1)  # the logger holds its snapshot
    assert journal[2:] == ["ticks_done={'ticks_done': 0}", "snapped"]
