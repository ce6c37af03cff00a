"""Executive-task faults applied by the task process itself (targets ``task.<name>``).

The fault model (:mod:`hil.faults`) schedules six kinds on an executive task; the
supervisor hands them to the task with the plan (:attr:`firmware_sim.computers.TaskSpec.faults`,
:meth:`drivers.fault_injection.FaultSpec.as_dict` dicts) and :func:`firmware_sim.task.run_unit`
asks one :class:`TaskFaults` per task, at each release, with the tick's executive time
``t`` (s since the run start - in lockstep the simulated time ``k * period``, the same base
as the faults' ``start_s``):

* ``task_crash`` - :meth:`TaskFaults.before_run` raises :class:`InjectedFault` (a
  RuntimeError naming the fault, e.g. ``injected fault task_crash@task.dcc at t=10.000 s``)
  at the first release with the fault active, before ``iterate``. The process takes its
  normal crash path: state ``fault``, ``on_stop`` and the safe values written, exit code 1;
  the supervisor sees the exit on the pidfd and stops the run naming the task and message.
* ``task_hang`` - :meth:`TaskFaults.before_run` blocks (a deadlock: ``done`` is never
  released, the bus state is not looked at) until the process is told to stop by a signal
  (the supervisor's SIGTERM after its grace period, or the parent-death SIGTERM), then
  raises :class:`InjectedFault` (exit 1 through the crash path). By then the supervisor has
  written the safe values itself (a hung actuator cannot zero itself). The supervisor's
  watchdog names the task (lockstep: the tick not done within ``lockstep_timeout``;
  realtime: released, not done).
* ``slow`` (param ``delay_s``, s) - every run released while the fault is active takes
  ``delay_s`` longer: its inputs are read at the release, its hooks (``on_new_mail``,
  ``iterate`` and all they do - bus outputs, a CAN frame, an event line) complete
  ``delay_s`` later. Several active ``slow`` faults add up.

  *realtime*: a real wait between reading the inputs and the hooks (in slices that still see
  a stop request), so the run completes ``delay_s`` late on the wall clock and the
  executive's own deadline machinery shows it: the run counts ``missed``; the clock gives up
  at its deadline, skips the rest of that tick (the later stages do not run) and the next
  tick. A run that still fits the tick's slack costs nothing. A task that overruns every
  run it gets leaves no tick complete: the supervisor's watchdog stops the run after
  ``watchdog_periods``, its reason naming the task (``clock not ticking (last overrun: task
  'dcc' not done by the deadline of tick k)``) - the downstream tasks (the motor task) would
  otherwise never run again.

  *lockstep* (deterministic, nothing depends on the wall clock): the run is taken to take
  ``delay_s`` of SIMULATED time (the task's own compute counts as zero: it is wall time).
  A run released at ``t`` completes at ``t + delay_s``. If that is within the task's period
  ``P`` (``delay_s <= P``) the run meets its deadline and runs at once (no effect, as on a
  real executive with slack). Otherwise it is an overrun: it is counted ``missed`` (its
  execution time reported as ``delay_s``), every later release with ``t_j < t + delay_s``
  finds the task still busy (answered at once so the clock goes on, not run: a skipped
  activation, in the ``overruns`` counter of the task's stats at its next run), and the
  run's hooks execute - on the inputs and with the Tick of its release - at the first
  release ``t_j >= t + delay_s``, their outputs stamped with that tick, before that
  release's own run. E.g. ``delay_s = 0.2`` on the 8 Hz DCC: it runs every second tick
  (4 Hz) and each command reaches the bus 2 ticks (0.25 s) after the inputs it was computed
  from. The clock does not skip ticks in lockstep (it has no wall-clock deadline), so the
  other tasks - the safety monitor among them - keep their 8 Hz and read the slowed task's
  last outputs; only the slowed task overruns. That is the behaviour of a preemptive
  executive with one process per task (the Phoenix's QNX processes), not of the realtime
  clock's frame policy above (which starves the later stages): the two modes differ here by
  design, lockstep being the deterministic one. A task whose ``iterate`` insists on the
  current tick (the serial sensor tasks read exactly this tick's bytes in lockstep) cannot
  be slowed in lockstep; the HIL runner refuses that.

Output faults - the task runs (and answers the clock) but what it writes to the bus is
wrong in time; :meth:`TaskFaults.outputs` filters each run's outputs:

* ``off`` - nothing is written while active (the fields keep their last values and stamps:
  the readers see them go stale - a controller that stopped publishing);
* ``stuck`` - the outputs of the first run inside the fault are written again on every
  later run (fresh stamps and seq, frozen values: a computation hung on old data that keeps
  publishing);
* ``delayed`` (param ``latency_s``, s) - each run's outputs are held and written at the
  first release at or after ``t + latency_s`` (stamped with that release), in order;
  outputs held when the fault ends are still written when due.

All six are deterministic (no random draws): in lockstep a faulted run repeats bit for bit.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from drivers.fault_injection import FaultSpec

KINDS = ("task_crash", "task_hang", "slow", "off", "stuck", "delayed")
"""Fault kinds an executive task applies to itself."""
TARGET_PREFIX = "task."
HANG_POLL_S = 0.05  # s: how often a hung task looks at its stop flag (the only way out)
SLEEP_SLICE_S = 0.05  # s: realtime slow sleeps in slices that see a stop request


class InjectedFault(RuntimeError):
    """Raised by an injected ``task_crash`` (and by a hung task once it is terminated)."""


def check_faults(role: str, faults: Iterable[Mapping[str, Any]]) -> tuple[dict[str, Any], ...]:
    """Validate the fault dicts of task ``role``; ValueError naming the culprit. Returns
    them as plain JSON-ready dicts (``FaultSpec.as_dict`` form)."""
    out = []
    for i, d in enumerate(faults):
        where = f"task {role!r} faults[{i}]"
        if not isinstance(d, Mapping):
            raise ValueError(f"{where}: expected a FaultSpec dict, got {d!r}")
        try:
            f = FaultSpec.from_dict(d, i)
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{where}: not a fault ({exc!r})") from None
        if f.kind not in KINDS:
            raise ValueError(f"{where}: kind {f.kind!r} is not a task fault ({', '.join(KINDS)})")
        if f.target != TARGET_PREFIX + role:
            raise ValueError(f"{where}: target {f.target!r} is not this task "
                             f"({TARGET_PREFIX + role!r})")
        if not (math.isfinite(f.start_s) and f.start_s >= 0):
            raise ValueError(f"{where}: start_s must be >= 0, got {f.start_s!r}")
        if f.duration_s is not None and not (math.isfinite(f.duration_s) and f.duration_s > 0):
            raise ValueError(f"{where}: duration_s must be > 0 or None, got {f.duration_s!r}")
        needs = {"slow": "delay_s", "delayed": "latency_s"}.get(f.kind)
        if needs:
            v = f.params.get(needs)
            if isinstance(v, bool) or not isinstance(v, int | float) \
                    or not (math.isfinite(v) and v > 0):
                raise ValueError(f"{where}: {f.kind} needs {needs} > 0 (s), got {v!r}")
        elif f.params:
            raise ValueError(f"{where}: {f.kind} takes no parameters, got {dict(f.params)}")
        out.append(f.as_dict())
    return tuple(out)


class TaskFaults:
    """The active faults of one task (module docstring).

    ``role``: the task's name; ``faults``: its FaultSpec dicts; ``period``: the task's own
    period (s); ``mode``: "lockstep" or "realtime"; ``stopped()``: True once the process has
    been told to stop (its SIGTERM flag).
    """

    def __init__(self, role: str, faults: Iterable[Mapping[str, Any]], period: float,
                 mode: str, stopped: Callable[[], bool]) -> None:
        self.role = role
        self.faults = tuple(FaultSpec.from_dict(d, i)
                            for i, d in enumerate(check_faults(role, faults)))
        self.period = float(period)
        self.lockstep = mode == "lockstep"
        self.stopped = stopped
        self.busy_until = -math.inf  # lockstep: sim time (s) the current overrun completes
        self.pending: Any = None  # lockstep: the overrun run, completed at busy_until
        self._frozen: dict[int, dict[str, Any]] = {}  # stuck fault index -> frozen outputs
        self._held: list[tuple[float, dict[str, Any]]] = []  # delayed: (due s, outputs)

    def __bool__(self) -> bool:
        return bool(self.faults)

    def _active(self, t: float, kind: str) -> list[FaultSpec]:
        return [f for f in self.faults if f.kind == kind and f.active(t)]

    # -- lockstep overrun bookkeeping ------------------------------------------------------
    def busy(self, t: float) -> bool:
        """Lockstep: is the task still inside an overrunning run at release time ``t``?"""
        return t < self.busy_until - 1e-9  # ns tolerance on the k * period grid

    def defer(self, t: float, delay_s: float, run: Any) -> bool:
        """Lockstep: a run released at ``t`` taking ``delay_s`` longer than its period is an
        overrun - keep ``run`` (its tick, inputs and mail) for :meth:`take_pending` and
        report True. False: run it now (realtime, or it fits its period)."""
        if not self.lockstep or delay_s <= self.period + 1e-12:
            return False
        self.busy_until = t + delay_s
        self.pending = run
        return True

    def take_pending(self) -> Any:
        """The overrun run that completes at this release (once), or None."""
        run, self.pending = self.pending, None
        return run

    # -- per run ---------------------------------------------------------------------------
    def before_run(self, t: float) -> None:
        """Crash or hang at release time ``t`` if such a fault is active."""
        crash = self._active(t, "task_crash")
        if crash:
            raise InjectedFault(f"injected fault {crash[0].kind}@{crash[0].target} "
                                f"at t={t:.3f} s")
        hang = self._active(t, "task_hang")
        if hang:
            while not self.stopped():  # deaf to the bus: only a signal ends it
                time.sleep(HANG_POLL_S)
            raise InjectedFault(f"injected fault {hang[0].kind}@{hang[0].target} "
                                f"(hung since t={t:.3f} s) terminated")

    def outputs(self, t: float, out: Mapping[str, Any] | None) -> dict[str, Any]:
        """The outputs to write at release ``t`` (s) for a run that returned ``out``:
        ``off`` drops them, ``stuck`` replaces them with the fault's first run's, ``delayed``
        holds them ``latency_s``; due held outputs come first (later values win)."""
        cur: dict[str, Any] = dict(out or {})
        for f in self._active(t, "stuck"):
            cur = dict(self._frozen.setdefault(f.index, cur))
        if self._active(t, "off"):
            cur = {}
        lat = max((float(f.params["latency_s"]) for f in self._active(t, "delayed")),
                  default=0.0)
        if cur and (lat > 0.0 or self._held):
            self._held.append((t + lat, cur))
            cur = {}
        due: dict[str, Any] = {}
        while self._held and self._held[0][0] <= t + 1e-9:  # ns tolerance on the tick grid
            due.update(self._held.pop(0)[1])
        return {**due, **cur}

    def delay(self, t: float) -> float:
        """Extra execution time (s) of a run released at ``t`` (active ``slow`` faults)."""
        return sum(float(f.params["delay_s"]) for f in self._active(t, "slow"))

    def sleep(self, delay_s: float) -> None:
        """Realtime: wait ``delay_s`` (in slices that still see a stop request). Lockstep:
        nothing - simulated time does not pass while a task computes."""
        if self.lockstep or delay_s <= 0.0:
            return
        end = time.monotonic() + delay_s
        while not self.stopped():
            left = end - time.monotonic()
            if left <= 0:
                break
            time.sleep(min(left, SLEEP_SLICE_S))
