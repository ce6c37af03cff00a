"""Real-time helpers: scheduling policy per process, absolute-deadline sleep, parent-death.

* :func:`set_policy` puts the calling process under SCHED_FIFO (with SCHED_RESET_ON_FORK,
  so anything it forks starts as SCHED_OTHER) when permitted, and falls back cleanly to
  SCHED_OTHER with a note when not (no privilege, container, non-Linux).
  :func:`reset_policy` is called first thing in every child: a process never keeps a
  policy it inherited and was not configured for.
* :func:`sleep_until` sleeps to an absolute CLOCK_MONOTONIC deadline with
  ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`` through ctypes (Python 3.11 has no
  binding), so periods never accumulate drift; optionally it wakes ``spin_ns`` early and
  spins to the deadline (~1-6 us lateness instead of ~50 us, at the cost of a busy core).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import os
import signal
import time
from dataclasses import dataclass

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


@dataclass(frozen=True)
class PolicyResult:
    """What :func:`set_policy` got: ``policy`` is "fifo" or "other"; ``note`` says why."""

    policy: str
    priority: int
    note: str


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
        return PolicyResult("other", 0, "SCHED_FIFO not permitted (needs root or "
                            "CAP_SYS_NICE / rtprio limit); running SCHED_OTHER")
    except OSError as exc:
        return PolicyResult("other", 0, f"SCHED_FIFO refused ({exc}); running SCHED_OTHER")
    return PolicyResult("fifo", priority, f"SCHED_FIFO priority {priority}")


def die_with_parent(sig: int = signal.SIGTERM) -> None:
    """Ask the kernel to send ``sig`` to this process when its parent dies (Linux)."""
    prctl = getattr(_libc, "prctl", None)
    if prctl is not None:
        prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
