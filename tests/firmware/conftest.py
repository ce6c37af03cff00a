"""Shared checks for the executive tests: nothing may be left behind."""

import os

import pytest

from firmware_sim.bus import leftovers, pid_alive


def child_pids(pid: int | None = None) -> list[int]:
    """Live (non-zombie) processes whose parent is ``pid`` (default: this process)."""
    pid = os.getpid() if pid is None else pid
    out = []
    for e in os.listdir("/proc"):
        if not e.isdigit():
            continue
        try:
            with open(f"/proc/{e}/stat") as f:
                rest = f.read().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError):
            continue
        if int(rest[1]) == pid and rest[0] != "Z":
            out.append(int(e))
    return out


def assert_nothing_left(summary: dict, prefix: str) -> None:
    assert summary["leftover_names"] == []
    assert leftovers(prefix) == []
    assert not any(e.startswith(prefix.lstrip("/")) or e.startswith("sem." + prefix.lstrip("/"))
                   for e in os.listdir("/dev/shm"))
    assert child_pids() == []
    for role, c in summary["children"].items():
        assert c["exit"] is not None, role  # reaped, exit status known
        assert not pid_alive(c["pid"]), role  # tasks are the spawner's children: gone too


@pytest.fixture
def nothing_left():
    """``nothing_left(summary, prefix)``: no shm name, no child process, all reaped."""
    return assert_nothing_left


@pytest.fixture
def children():
    """``children()``: live child pids of the test process."""
    return child_pids
