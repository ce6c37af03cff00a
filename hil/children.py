"""The stack's child processes: started, read line by line, stopped by PID.

:class:`Child` is one process with line-based stdout (read with a timeout) and stdin, its
stderr kept for the run's failure report; :func:`plant_argv` is the plant process's command
line; :func:`boost` raises a process's threads to SCHED_FIFO (realtime runs, where
permitted). :class:`hil.stack.Stack` starts and stops them.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hil.runner import RunConfig
    from hil.scenario import Scenario

PLANT_CHILD = ("import signal, sys; from firmware_sim import rt; "
               "rt.die_with_parent(signal.SIGTERM); from hil.cli import main; "
               "sys.exit(main(sys.argv[1:]))")
"""``python -c`` program of the plant child: ``phoenix-hil`` that dies with its parent."""
STARTUP_TIMEOUT_S = 60.0
STDERR_TAIL_LINES = 20
ABORT_POLL_S = 0.05
"""How often :meth:`Child.expect` asks its ``abort`` while no line comes (s)."""


def write_line(fd: int, text: str) -> None:
    """``text`` and a newline to file descriptor ``fd`` in as few write(2)s as the pipe
    takes (one, normally), past any Python buffer: a line protocol's lines reach the peer
    at once."""
    data = memoryview((text + "\n").encode())
    while data:
        data = data[os.write(fd, data):]


class HilError(RuntimeError):
    """The stack could not start or broke down; the message names the part."""


def boost(pid: int, priority: int, what: str) -> str:
    """SCHED_FIFO ``priority`` for every thread of process ``pid`` (realtime runs; Zenoh's
    threads too: they hold the GIL in their callbacks, firmware_sim.rt.boost_threads);
    returns a note (what was set, or why not: not root / no CAP_SYS_NICE)."""
    from firmware_sim.rt import boost_threads

    try:
        n = boost_threads(priority, pid)
    except (PermissionError, OSError) as exc:
        return f"{what}: SCHED_FIFO not set ({exc}); SCHED_OTHER"
    return f"{what}: SCHED_FIFO {priority} on {n} threads"


class Child:
    """A child process with line-based stdout (read with a timeout) and stdin. Its stderr
    goes to an anonymous file: :meth:`stderr_tail` gives the last lines (a run's summary
    carries them when it fails, and a child that dies names them in its error)."""

    def __init__(self, name: str, argv: list[str], stdin: bool = False) -> None:
        self.name = name
        self._err = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(argv, stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=self._err,
                                     start_new_session=True)
        self._buf = b""
        self.lines: list[str] = []

    def stderr_tail(self, lines: int = STDERR_TAIL_LINES) -> list[str]:
        """The last ``lines`` lines the child wrote to stderr (so far)."""
        try:
            size = os.fstat(self._err.fileno()).st_size
            data = os.pread(self._err.fileno(), min(size, 64 * 1024),
                            max(0, size - 64 * 1024))
        except (OSError, ValueError):  # closed
            return []
        return data.decode(errors="replace").splitlines()[-lines:]

    def readline(self, timeout: float) -> str | None:
        """Next stdout line (stripped) or None at timeout; HilError if the child ended."""
        end = time.monotonic() + timeout
        fd = self.proc.stdout.fileno()
        while b"\n" not in self._buf:
            left = end - time.monotonic()
            if left <= 0:
                return None
            r, _, _ = select.select([fd], [], [], left)
            if r:
                data = os.read(fd, 65536)
                if not data:
                    rc = self.proc.wait(5)
                    tail = "\n  ".join(self.stderr_tail(5))
                    raise HilError(f"{self.name} (pid {self.proc.pid}) exited with code {rc}"
                                   + (f"; its stderr ends:\n  {tail}" if tail else ""))
                self._buf += data
        line, self._buf = self._buf.split(b"\n", 1)
        text = line.decode(errors="replace").strip()
        self.lines.append(text)
        return text

    def expect(self, prefix: str, timeout: float,
               abort: Callable[[], bool] | None = None) -> str | None:
        """Read lines until one starts with ``prefix``; returns its remainder. ``abort``
        (optional) is asked every :data:`ABORT_POLL_S` while no line comes: once it
        returns True, expect returns None (the caller says why)."""
        end = time.monotonic() + timeout
        while True:
            left = max(0.0, end - time.monotonic())
            line = self.readline(left if abort is None else min(left, ABORT_POLL_S))
            if line is None and abort is not None:
                if abort():
                    return None
                if time.monotonic() < end:
                    continue
            if line is None:
                raise HilError(f"{self.name}: no {prefix!r} line within {timeout:g} s")
            if line.startswith("error"):
                raise HilError(f"{self.name}: {line[6:]}")
            if line.startswith(prefix):
                return line[len(prefix):].strip()

    def send(self, text: str) -> None:
        """One line to the child's stdin, past the BufferedWriter (nothing else writes
        through it): :func:`write_line`."""
        write_line(self.proc.stdin.fileno(), text)

    def stop(self, sig: int = signal.SIGTERM, grace: float = 5.0) -> int | None:
        """Signal, wait, then SIGKILL the child's session; returns its exit code."""
        p = self.proc
        if p.poll() is None:
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                pass
            try:
                p.wait(grace)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait(5)
        for f in (p.stdin, p.stdout):
            if f is not None:
                try:
                    f.close()
                except OSError:
                    pass
        return p.returncode


def plant_argv(cfg: RunConfig, s: Scenario, listen: str, json_path: Path) -> list[str]:
    """``phoenix-hil plant`` for the scenario (same name/path and overrides)."""
    argv = [cfg.python, "-c", PLANT_CHILD, "plant"]
    if cfg.scenario:
        argv.append(cfg.scenario)
    # the runner holds the CPUs' wake-up latency for the whole run (or was told not to)
    argv += ["--lockstep" if cfg.mode == "lockstep" else "--realtime", "--listen", listen,
             "--vehicle", cfg.vehicle, "--json", str(json_path), "--no-cpu-hold"]
    for k, v in cfg.overrides.items():
        argv += ["--set", f"{k}={toml_literal(v)}"]
    for f in cfg.faults:
        argv += ["--fault", f]
    if cfg.can is not None:
        from drivers.motor_can import can_spec_text

        argv += ["--can", can_spec_text(cfg.can)]
    return argv


def toml_literal(v: Any) -> str:
    """A TOML literal of an override value for a child's command line (bool, number, list
    of those, or a string)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_literal(x) for x in v) + "]"
    return json.dumps(str(v))

