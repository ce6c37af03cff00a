"""The run's ticks: the lockstep protocol (:mod:`hil.runner`'s LOCKSTEP PROTOCOL, one
plant step, bridge tick and executive tick per control period) and the realtime loop
(the executive on its own clock, the runner reading the bus once per tick); both record
the truth and the commands into the :class:`hil.summary.Series` and play the operator's
drive-home override."""

from __future__ import annotations

import functools
import math
import os
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import posix_ipc

from firmware_sim.mission import MODE_CODES
from hil.children import HilError, boost
from hil.fault_routes import FaultRoutes
from hil.scenario import Scenario
from hil.stack import Stack
from hil.summary import Series

if TYPE_CHECKING:
    from hil.runner import RunConfig

MISSION_OVER = (MODE_CODES["done"], MODE_CODES["aborted"])
"""``mission_mode`` codes of a mission that has ended (done, aborted): a lockstep run with
a mission stops :data:`MISSION_TAIL_TICKS` ticks (5 s) later (exit_reason "mission
over")."""
MISSION_TAIL_TICKS = 40


class TickLoop:
    """Steps the started ``stack`` through scenario ``s`` (``cfg.mode``), recording into
    ``series``; ``progress``: a :class:`hil.progress.Progress` or None. After a run:
    ``ticks`` done, ``phase_ns`` (lockstep: plant step, bridge, executive and runner time
    summed over the ticks), ``exit_reason`` (None, or the signal that stopped it), the
    operator's ``override_sent_s`` and ``operator_blocked_ticks``. ``signal``: set (to a
    signal name) from a handler to stop at the next tick. ``on_tick``: called with ``k``
    after every tick (as the progress line; e.g. a drill injecting its fault)."""

    def __init__(self, cfg: RunConfig, s: Scenario, routes: FaultRoutes, stack: Stack,
                 series: Series, progress: Any = None) -> None:
        self.cfg, self.s, self.routes, self.stack = cfg, s, routes, stack
        self.series, self.progress = series, progress
        self.period = 1.0 / s.run.control_rate_hz
        self.phase_ns = {"plant_step": 0, "bridge": 0, "executive": 0, "runner": 0}
        self.ticks = 0
        self.signal: str | None = None
        self.exit_reason: str | None = None
        self._override_sent = False
        self.override_sent_s: float | None = None
        self.operator_blocked_ticks = 0
        self.on_tick: Callable[[int], None] | None = None
        self.mission_over: int | None = None  # tick at which the mission ended
        self._bus_fields = ("n_cmd", "prop_voltage", "est_x", "est_u_f",
                            *(("nav_xy", "mission_mode") if cfg.mission is not None else ()))
        """The bus fields :meth:`_record_bus` reads every tick."""

    def run(self) -> None:
        """All ticks of the run in ``cfg.mode``."""
        if self.cfg.mode == "lockstep":
            self.run_lockstep()
        else:
            self.run_realtime()

    def n_ticks(self) -> int:
        """Control ticks of the run."""
        return int(round(self.s.run.duration_s / self.period))

    def _record_bus(self, k: int) -> None:
        """Record the command in force after tick ``k`` (lockstep; realtime: the tick the
        newest command was written at). A task that skipped a run (an injected ``slow``)
        leaves its last output in force."""
        b = self.stack.exe.bus.read(self._bus_fields)
        if b["n_cmd"].valid:
            tick = k if self.cfg.mode == "lockstep" else b["n_cmd"].tick
            self.series.cmd[tick] = float(b["n_cmd"].value)
            self.series.volts[tick] = tuple(map(float, b["prop_voltage"].value))
            self.series.est[tick] = (float(b["est_x"].value), float(b["est_u_f"].value))
            if "nav_xy" in b and b["nav_xy"].valid:
                self.series.nav[tick] = tuple(map(float, b["nav_xy"].value))
            if self.mission_over is None and "mission_mode" in b and b["mission_mode"].valid \
                    and int(b["mission_mode"].value) in MISSION_OVER:
                self.mission_over = tick

    def _command_frames(self) -> int:
        """The CAN command frames the motor task has put on the bus so far (after its fault
        layer): the next plant step's barrier."""
        return int(self.stack.exe.bus.read_one("can_cmd_frames").value)

    def run_lockstep(self) -> None:
        """The LOCKSTEP PROTOCOL (:mod:`hil.runner`), tick by tick; stops at a signal."""
        n = self.n_ticks()
        frames = None
        clock = time.perf_counter_ns
        bridge, exe = self.stack.bridge, self.stack.exe
        n_lines = len(self.stack.lines())
        # summed here, into phase_ns at the end (or when a signal stops the run)
        plant_ns = bridge_ns = exe_ns = runner_ns = 0
        unrecorded: int | None = None  # the last tick done, its commands not yet recorded
        try:
            for k in range(n):
                if self.signal:
                    self.exit_reason = self.signal
                    break
                # tick k - 1, the last done, ended the mission's tail (known before its
                # record: a mission that ended at k - 1 itself has its tail to go)
                if self.mission_over is not None and \
                        k - 1 >= self.mission_over + MISSION_TAIL_TICKS:
                    self.exit_reason = "mission over"
                    break
                t0 = clock()
                # the step's reply is collected after the bridge's bytes: the truth it
                # waits for is the tick's path, the reply only its check
                pending = self.stack.client.request_step(k, command_frames=frames) \
                    if k >= 1 else None
                bridge.send(f"tick {k}")  # it waits for step k's truth
                if unrecorded is not None:  # off the path: the plant and the bridge work,
                    self._record_bus(unrecorded)  # and nothing writes the bus until exe.step
                    unrecorded = None
                line = bridge.expect(f"bytes {k}", 10.0,
                                     None if pending is None else pending.refused)
                t2 = clock()
                if line is None:  # refused, the plant lost, or no reply at all
                    if pending is not None:  # raises what went wrong, if it knows
                        self._step_result(k, pending)
                    raise HilError(f"plant step {k} ended without a reply")
                counts = [int(x) for x in line.split()]
                if len(counts) != n_lines:
                    raise HilError(f"device bridge reported {len(counts)} counts for tick {k}")
                try:  # written once the logger holds the last tick's snapshot; the step's
                    # reply and truth are taken while the tick runs, off its path
                    exe.step(writes={"link_expect": counts, **self._operator(k)},
                             meanwhile=None if pending is None else
                             functools.partial(self._step_done, k, pending))
                except posix_ipc.SignalError:  # Ctrl-C while waiting for the tick: stop
                    if not self.signal:
                        raise
                    self.exit_reason = self.signal
                    break
                t3 = clock()
                # the step's part of the wait: until its reply (tick 0: no step)
                t1 = t0 if pending is None else min(max(pending.replied_ns or t2, t0), t2)
                frames = self._command_frames()
                unrecorded = k
                self.ticks = k + 1
                t4 = clock()
                plant_ns += t1 - t0
                bridge_ns += t2 - t1
                exe_ns += t3 - t2
                runner_ns += t4 - t3
                self._status(k)
        finally:
            for key, dt in (("plant_step", plant_ns), ("bridge", bridge_ns),
                            ("executive", exe_ns), ("runner", runner_ns)):
                self.phase_ns[key] += dt
        if unrecorded is not None:
            self._record_bus(unrecorded)

    def _step_done(self, k: int, pending) -> None:
        """Plant step ``k``'s reply checked and its truth recorded (both have come, or
        are on their way, when the bridge's bytes of tick k are here)."""
        self._step_result(k, pending)
        self._truth_until(k)

    def _step_result(self, k: int, pending) -> None:
        """The reply of plant step k; a plant that vanished is named as such (not as a
        timeout)."""
        from hil.plant_client import PlantLost, StepError

        try:
            pending.result()
        except (StepError, PlantLost) as exc:
            self.stack.check_plant_process()
            if not self.stack.client.plant_alive or self.stack.client.wait_lost(1.0):
                raise HilError(f"plant at {self.stack.endpoint} lost during step {k} (its "
                               f"liveliness token vanished): {exc}") from exc
            raise

    def _truth_until(self, k: int) -> None:
        while k not in self.series.truth:
            msg = self.stack.feed.get(timeout=5.0)
            if msg is None:
                raise HilError(f"plant truth of step {k} not received within 5 s")
            self.series.add_truth(msg)

    def run_realtime(self) -> None:
        """Watch the executive tick on its own clock for ``run.duration_s`` wall seconds
        (the runner at SCHED_FIFO 50 where permitted); stops at a signal."""
        end = time.monotonic() + self.s.run.duration_s
        while self.stack.feed.get(timeout=0) is not None:  # the plant stepped before the firmware
            pass  # ran: statistics start with the executive's ticks
        # the runner reads the bus (its lock) each tick: at SCHED_OTHER on a loaded machine
        # it could sit preempted on the lock while the FIFO tasks wait (priority inversion)
        self.stack.rt_notes.append(boost(os.getpid(), 50, "runner"))
        try:
            self._realtime_loop(end)
        finally:
            try:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass

    def _realtime_loop(self, end: float) -> None:
        step0 = None
        last_done = -2
        while True:
            if self.signal:
                self.exit_reason = self.signal
                return
            if time.monotonic() >= end:
                return
            reason = self.stack.exe.check(0.02)
            if reason:
                raise HilError(f"executive: {reason}")
            if self.stack.plant is not None and self.stack.plant.proc.poll() is not None:
                self.stack.check_plant_process()
            if not self.stack.client.plant_alive:
                raise HilError(f"plant at {self.stack.endpoint} lost (liveliness token gone)")
            while (msg := self.stack.feed.get(timeout=0)) is not None:
                if step0 is None:
                    step0 = msg["step"]
                self.series.add_truth(msg)
            done = self.stack.exe.bus.ticks_done
            if done != last_done:  # once per tick, not per poll
                last_done = done
                self._record_bus(0)
                self.ticks = max(0, done + 1)
                override = self._operator(self.ticks)
                if override:
                    self.stack.exe.bus.write(override, self.ticks, self.ticks * self.period)
                self._status(self.ticks)

    def _operator(self, k: int) -> dict[str, bool]:
        """The operator's drive-home override at tick ``k``: ``{safety_override: True}``
        (for the caller to write, stamped with tick k) once, at the first tick k with
        k * period >= ``cfg.override_at_s`` at which the operator's radio link is up (no
        ``lost_comms`` active; a deferred override is counted in
        ``operator_blocked_ticks``), else nothing; the field keeps it."""
        from firmware_sim.tasks.safety import OVERRIDE_FIELD

        at, t = self.cfg.override_at_s, k * self.period
        if at is None or self._override_sent or t < at - 1e-9:
            return {}
        if any(f.active(t) for f in self.routes.operator):
            self.operator_blocked_ticks += 1
            return {}
        self._override_sent = True
        self.override_sent_s = t
        return {OVERRIDE_FIELD: True}

    def _status(self, k: int) -> None:
        """After every tick (lockstep: tick ``k`` done; realtime: ``k`` ticks done): the
        progress line, then :attr:`on_tick` ``(k)`` if set."""
        self._progress(k)
        if self.on_tick is not None:
            self.on_tick(k)

    def _progress(self, k: int) -> None:
        """The live progress line (hil.progress) at tick ``k`` (as :meth:`_status`), with
        the station error, the commanded shaft speed and the deadline misses on a terminal;
        updated every 8th tick in lockstep."""
        done = k + 1 if self.cfg.mode == "lockstep" else k
        if self.progress is None or (done % 8 and self.cfg.mode == "lockstep"):
            return
        note = ""
        if self.progress.tty:
            last = max(self.series.truth) if self.series.truth else None
            x = self.series.truth[last][1] - self.s.run.setpoint_m if last is not None \
                else math.nan
            n = self.series.cmd[max(self.series.cmd)] * 60.0 if self.series.cmd else math.nan
            misses = self.stack.exe.bus.stats("clock").get("missed")
            note = f"X err={x:+.3f} m  n={n:+5.0f} rpm  misses={misses}"
        self.progress.update(done * self.period, note)

