"""Real-time helpers: scheduling policy per process, absolute-deadline sleep, parent-death.

* :func:`set_policy` puts the calling process under SCHED_FIFO (with SCHED_RESET_ON_FORK,
  so anything it forks starts as SCHED_OTHER) when permitted, and falls back cleanly to
  SCHED_OTHER with a note when not (no privilege, container, non-Linux).
  :func:`reset_policy` is called first thing in every child: a process never keeps a
  policy it inherited and was not configured for.
* :func:`boost_threads` gives the *other* threads of a SCHED_FIFO process (Zenoh's runtime
  threads ``app-``/``net-``/``rx-``/``tx-``/``acc-``, python threads) SCHED_FIFO too. They
  run Python callbacks (a CAN frame, a truth sample, a liveliness change) and hold the GIL
  while they do: one of them preempted by an ordinary process in the middle of a callback
  keeps the FIFO main thread waiting for the GIL for as long as the CFS run queue makes it
  wait (a priority inversion; 0.3 s at a load average of 14 stopped a realtime run's motor
  task, and the 61-125 ms stalls of issue 13 are the same kind). A FIFO thread is never
  preempted by a SCHED_OTHER one, so the GIL comes back within the callback's own time.
* :class:`GcWatch` times the cyclic garbage collector's runs in this process, and
  :func:`freeze_heap` moves everything start-up allocated into the permanent generation.
  A full (generation-2) collection of a process that imported numpy, scipy, filterpy,
  matplotlib and zenoh walks ~10^5 objects and takes 100-270 ms on this kind of machine
  (bench/bench_gc.py). Such a collection comes once the objects that survive the loop
  (log indexes, histories) grow by a quarter of the old generation - rarely in a minute,
  surely in an hour - so every executive, plant and runner process freezes its heap once
  start-up is over, and each role reports its collections and longest pause.
* :class:`CpuLatencyHold` asks the kernel to keep every CPU's wake-up from idle within a
  bound (a PM QoS request on ``/dev/cpu_dma_latency``, as cyclictest makes; 0 us: the
  idle loop polls instead of halting) for as long as it is held. A HIL tick hands over
  between five processes, so each CPU idles for 0.1-1 ms many times a tick; a CPU that
  halts there comes back slow - on this kind of VM, 49 us of plant physics took 86 us after
  a 300 us sleep with the hold and 138 us without it, 227 us after 1 ms - and lockstep ran
  1.13-1.43x faster with the hold (bench/bench_hil.py ``--cpu-hold both``). The request ends
  when the file is closed, by :meth:`CpuLatencyHold.release` or by the holder's death;
  the file is root's alone by default (``note`` then says how to grant it).
* :func:`sleep_until` sleeps to an absolute CLOCK_MONOTONIC deadline with
  ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`` through ctypes (Python 3.11 has no
  binding), so periods never accumulate drift; optionally it wakes ``spin_ns`` early and
  spins to the deadline (~1-6 us lateness instead of ~50 us, at the cost of a busy core).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import gc
import os
import signal
import sys
import time
from dataclasses import dataclass, field

CLOCK_MONOTONIC = 1
TIMER_ABSTIME = 1
PR_SET_PDEATHSIG = 1


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


_libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
_nanosleep = getattr(_libc, "clock_nanosleep", None)
if _nanosleep is not None:
    _nanosleep.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec),
                           ctypes.POINTER(_Timespec)]
    _nanosleep.restype = ctypes.c_int


def now_ns() -> int:
    """CLOCK_MONOTONIC in ns (the executive's wall clock)."""
    return time.monotonic_ns()


def host_steal_ns() -> int | None:
    """CPU time the hypervisor took from this virtual machine's CPUs (the ``steal`` column
    of /proc/stat, all CPUs, ns), or None where it cannot be read. A deadline miss under
    SCHED_FIFO that coincides with steal is the host's, not the executive's: on this kind of
    VM the SCHED_OTHER stalls of 20-40 ms under load are CFS contention (FIFO removes them),
    the rare residual ~10 ms ones under FIFO came with steal."""
    try:
        with open("/proc/stat") as f:
            cols = f.readline().split()
        hz = os.sysconf("SC_CLK_TCK")
        return int(cols[8]) * 1_000_000_000 // hz if cols[0] == "cpu" and len(cols) > 8 \
            else None
    except (OSError, ValueError, IndexError):
        return None


HOST_MISS_STEAL_NS = 1_000_000
"""A missed tick is the host's when the hypervisor stole at least this much CPU time (ns,
all CPUs) between the previous tick's wake-up and the miss (see :func:`host_steal_ns`)."""


CPU_DMA_LATENCY = "/dev/cpu_dma_latency"
"""The kernel's PM QoS interface for the CPUs' wake-up latency (Documentation/power/
pm_qos_interface.rst): a process writes a bound (us, binary int32) and holds it while the
file is open."""


class CpuLatencyHold:
    """A PM QoS request that every CPU wakes from idle within ``max_us`` (see the module
    docstring), held from construction until :meth:`release` (also a context manager).

    ``held``: whether the kernel took it; ``note``: one line for the run's notes, what is
    held or why not (no such file: not Linux, or a container without it; no permission:
    how to grant it without running as root). Nothing is raised: without the hold a run is
    only slower."""

    def __init__(self, max_us: int = 0, path: str = CPU_DMA_LATENCY) -> None:
        if int(max_us) != max_us or max_us < 0:
            raise ValueError(f"max_us: must be an integer >= 0 (us), got {max_us!r}")
        self._fd: int | None = None
        fd = None
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CLOEXEC)
            os.write(fd, int(max_us).to_bytes(4, sys.byteorder, signed=True))
        except OSError as exc:
            if fd is not None:
                os.close(fd)
            self.note = f"CPU wake-up latency not held: {_refusal(path, exc)}"
            return
        self._fd = fd
        self.note = f"CPU wake-up latency held at {max_us} us ({path})"

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """End the request (closing the file ends it); idempotent."""
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)

    def __enter__(self) -> CpuLatencyHold:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _refusal(path: str, exc: OSError) -> str:
    """Why the PM QoS file at ``path`` could not take the request, and what to do."""
    if isinstance(exc, FileNotFoundError):
        return f"no {path} on this system"
    if isinstance(exc, PermissionError):
        return (f"{path} is writable by root only; grant it to a group with a udev rule, "
                f"e.g. KERNEL==\"cpu_dma_latency\", GROUP=\"realtime\", MODE=\"0660\" in "
                f"/etc/udev/rules.d/99-cpu-dma-latency.rules")
    return f"{path}: {exc}"


def sleep_until(deadline_ns: int, spin_ns: int = 0) -> int:
    """Sleep until CLOCK_MONOTONIC reaches ``deadline_ns``; return the wake time (ns).

    With ``spin_ns > 0`` sleep to ``deadline_ns - spin_ns`` and busy-wait the rest.
    """
    target = deadline_ns - spin_ns if spin_ns > 0 else deadline_ns
    if _nanosleep is not None:
        ts = _Timespec(target // 1_000_000_000, target % 1_000_000_000)
        while True:
            rc = _nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None)
            if rc != errno.EINTR:  # returns the error number directly (not via errno)
                break
    else:  # pragma: no cover - non-glibc fallback
        while (d := target - time.monotonic_ns()) > 0:
            time.sleep(d / 1e9)
    t = time.monotonic_ns()
    if spin_ns > 0:
        while t < deadline_ns:
            t = time.monotonic_ns()
    return t


def freeze_heap() -> None:
    """Collect once, then freeze every surviving object (``gc.freeze``): later collections
    no longer walk what start-up allocated. Call when a process's start-up is over (a
    forked child inherits the frozen heap, and its pages stay shared)."""
    gc.collect()
    gc.freeze()


@dataclass
class GcWatch:
    """Counts and times this process's garbage collections (``gc.callbacks``).

    ``count[g]``: collections of generation g since :meth:`install`; ``max_s``: the longest
    pause (s) of any generation, ``max_gen``: its generation; ``total_s``: all pauses.
    """

    count: list[int] = field(default_factory=lambda: [0, 0, 0])
    max_s: float = 0.0
    max_gen: int = -1
    total_s: float = 0.0
    _t0: int = 0

    def install(self) -> GcWatch:
        """Start timing (idempotent); returns self."""
        if self._callback not in gc.callbacks:
            gc.callbacks.append(self._callback)
        return self

    def remove(self) -> None:
        """Stop timing."""
        if self._callback in gc.callbacks:
            gc.callbacks.remove(self._callback)

    @property
    def collections(self) -> int:
        """Collections of every generation."""
        return sum(self.count)

    def _callback(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._t0 = time.perf_counter_ns()
            return
        dt = (time.perf_counter_ns() - self._t0) * 1e-9
        gen = int(info.get("generation", 0))
        self.count[gen] += 1
        self.total_s += dt
        if dt > self.max_s:
            self.max_s, self.max_gen = dt, gen


@dataclass(frozen=True)
class PolicyResult:
    """What :func:`set_policy` got: ``policy`` is "fifo" or "other"; ``note`` says why."""

    policy: str
    priority: int
    note: str


def boost_threads(priority: int, pid: int | None = None) -> int:
    """SCHED_FIFO ``priority`` for every thread of process ``pid`` (default: this one) that is
    not SCHED_FIFO yet (module docstring: the GIL's priority inversion); without
    SCHED_RESET_ON_FORK, so the threads Zenoh starts later from them inherit it. Returns how
    many threads were set; raises PermissionError/OSError as sched_setscheduler does."""
    pid = os.getpid() if pid is None else pid
    n = 0
    for t in os.listdir(f"/proc/{pid}/task"):
        tid = int(t)
        try:
            if os.sched_getscheduler(tid) & ~getattr(os, "SCHED_RESET_ON_FORK", 0) \
                    == os.SCHED_FIFO:
                continue
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except ProcessLookupError:  # the thread ended meanwhile
            continue
        n += 1
    return n


def load_scaled(seconds: float) -> float:
    """A start-up timeout of ``seconds`` (what an idle machine needs, with margin) stretched
    by the number of runnable processes per CPU now (1-minute load average / CPUs, at
    least 1): under a load of 25 on 2 cores a process gets a twelfth of a core, and a task
    importing scipy.stats and filterpy took 34 s instead of 3 - a hang is still caught,
    a starved start is not called one."""
    try:
        per_cpu = os.getloadavg()[0] / (os.cpu_count() or 1)
    except OSError:  # no load average on this platform
        per_cpu = 1.0
    return float(seconds) * max(1.0, per_cpu)


def reset_policy() -> None:
    """Put the calling process back to SCHED_OTHER (called first in every child)."""
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass


def set_policy(priority: int | None) -> PolicyResult:
    """SCHED_FIFO at ``priority`` (1-99) for this process if permitted, else SCHED_OTHER.

    ``priority=None`` asks for SCHED_OTHER explicitly. FIFO is set with
    SCHED_RESET_ON_FORK so children do not inherit it.
    """
    if priority is None:
        reset_policy()
        return PolicyResult("other", 0, "SCHED_OTHER (FIFO not requested, or lockstep)")
    if not 1 <= priority <= 99:
        raise ValueError(f"priority: must be 1..99 for SCHED_FIFO, got {priority}")
    policy = getattr(os, "SCHED_FIFO", None)
    if policy is None:
        return PolicyResult("other", 0, "SCHED_FIFO unavailable on this platform; "
                            "running SCHED_OTHER")
    try:
        os.sched_setscheduler(0, policy | getattr(os, "SCHED_RESET_ON_FORK", 0),
                              os.sched_param(priority))
    except PermissionError:
        return PolicyResult("other", 0, f"SCHED_FIFO {priority} not permitted "
                            f"({fifo_privilege_hint(priority)}); running SCHED_OTHER")
    except OSError as exc:
        return PolicyResult("other", 0, f"SCHED_FIFO refused ({exc}); running SCHED_OTHER")
    return PolicyResult("fifo", priority, f"SCHED_FIFO priority {priority}")


CAP_SYS_NICE = 23  # capability bit (linux/capability.h)


def _has_cap_sys_nice() -> bool | None:
    """Whether this process's effective capabilities include CAP_SYS_NICE (None: unknown)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("CapEff:"):
                    return bool(int(line.split()[1], 16) >> CAP_SYS_NICE & 1)
    except (OSError, ValueError, IndexError):
        pass
    return None


def fifo_privilege_hint(priority: int) -> str:
    """What this process lacks to run SCHED_FIFO at ``priority``, and how to grant it
    without root; "" if nothing is missing (root, CAP_SYS_NICE or a high enough
    RLIMIT_RTPRIO)."""
    import pwd
    import resource

    if _has_cap_sys_nice():
        return ""
    soft, _hard = resource.getrlimit(resource.RLIMIT_RTPRIO)
    if soft == resource.RLIM_INFINITY or soft >= priority:
        return ""
    who = ("root without CAP_SYS_NICE (a container?)" if os.geteuid() == 0
           else "not root, no CAP_SYS_NICE")
    try:
        user = pwd.getpwuid(os.getuid()).pw_name
    except KeyError:
        user = str(os.getuid())
    return (f"{who}, RLIMIT_RTPRIO {soft} < {priority}. Grant it without root: a line "
            f"'{user} - rtprio 95' in /etc/security/limits.d/phoenix-hil.conf (pam_limits; "
            f"log in again, 'ulimit -r' then shows 95), or the capability on the "
            f"interpreter: sudo setcap cap_sys_nice+ep $(readlink -f {sys.executable})")


def die_with_parent(sig: int = signal.SIGTERM) -> None:
    """Ask the kernel to send ``sig`` to this process when its parent dies (Linux)."""
    prctl = getattr(_libc, "prctl", None)
    if prctl is not None:
        prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
