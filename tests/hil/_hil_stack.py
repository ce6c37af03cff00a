"""Helpers of the HIL stack tests: short runs and the "nothing left behind" checks."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

SHORT = {"run.duration_s": 30.0, "run.settle_s": 8.0}
"""A short lockstep run: 240 ticks, statistics over the last 22 s."""

_PAIR: dict[str, tuple] = {}


def lockstep_pair() -> tuple[list[Path], list[dict]]:
    """Two lockstep runs of the default scenario with one seed (SHORT), made once per test
    session and shared by the modules that need them (run tests, replay tests)."""
    if "pair" not in _PAIR:
        import tempfile

        from hil.runner import RunConfig, run

        base = Path(tempfile.mkdtemp(prefix="hil-pair-"))
        outs = [base / f"run{i}" for i in range(2)]
        sums = [run(RunConfig(overrides=dict(SHORT), out_dir=o, plot=(i == 0)))
                for i, o in enumerate(outs)]
        _PAIR["pair"] = (outs, sums)
    return _PAIR["pair"]


def alive(pid: int) -> bool:
    """True if ``pid`` exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False


def port_free(endpoint: str) -> bool:
    """No socket LISTENs on the endpoint's TCP port and none is connected through it (TCP
    TIME_WAIT remnants, which belong to no process, do not count)."""
    port = int(endpoint.rsplit(":", 1)[1])
    busy = {"0A", "01"}  # LISTEN, ESTABLISHED
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = open(table).read().splitlines()[1:]
        except FileNotFoundError:
            continue
        for line in lines:
            cols = line.split()
            if int(cols[1].rsplit(":", 1)[1], 16) == port and cols[3] in busy:
                return False
    return True


def leftovers(out_dir: Path, timeout: float = 10.0) -> list[str]:
    """What the run in ``out_dir`` (its pids.json) left behind: live processes, ptys still
    open, shared-memory/semaphore names of its bus, its Zenoh port still bound, any zenoh
    shared-memory segment."""
    from firmware_sim.bus import leftovers as bus_leftovers

    info = json.loads((Path(out_dir) / "pids.json").read_text())
    pids = {"plant": info["plant"], "bridge": info["bridge"], **info["executive"]}
    end = time.monotonic() + timeout
    while True:
        left = [f"process {n} (pid {p})" for n, p in pids.items() if p and alive(p)]
        left += [f"pty {n} {p}" for n, p in info["ptys"].items() if _pty_open(p, pids)]
        left += [f"ipc {x}" for x in bus_leftovers(info["bus_prefix"])]
        if info["plant"] and not port_free(info["endpoint"]):
            left.append(f"zenoh port {info['endpoint']}")
        # zenoh's shared-memory transport is off (drivers.zenoh_config): no segment may appear
        left += [f"zenoh shm {x}" for x in sorted(Path("/dev/shm").glob("*.zenoh"))]
        if not left or time.monotonic() > end:
            return left
        time.sleep(0.2)


def open_paths(pid: int | str = "self") -> set[str]:
    """What process ``pid`` has open (its /proc fd links; empty once it is gone)."""
    fd_dir = Path(f"/proc/{pid}/fd")
    out = set()
    try:
        for fd in os.listdir(fd_dir):
            try:
                out.add(os.readlink(fd_dir / fd))
            except OSError:
                continue
    except (FileNotFoundError, PermissionError):
        pass
    return out


def _pty_open(path: str, pids: dict[str, int]) -> bool:
    """True if one of the run's processes still holds ``path`` (or its master) open."""
    return any(open_paths(pid) & {path, "/dev/ptmx"} for pid in pids.values())
