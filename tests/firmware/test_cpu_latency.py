"""firmware_sim.rt.CpuLatencyHold: the PM QoS request a run holds on the CPUs' wake-up
latency - its bytes, its release, its refusals, and (where this machine lets us) that idle
CPUs really stop halting while it is held."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest

from firmware_sim.rt import CPU_DMA_LATENCY, CpuLatencyHold


def _open_on(path: Path) -> bool:
    """Whether this process has a file descriptor open on ``path``."""
    fds = Path("/proc/self/fd")
    return any(os.path.realpath(fds / fd) == str(path) for fd in os.listdir(fds))


def test_the_request_is_one_native_int32_and_ends_when_released(tmp_path):
    """The kernel reads a binary 32-bit bound in us (pm_qos_interface.rst); the request
    lasts while the file is open."""
    qos = tmp_path / "cpu_dma_latency"
    qos.write_bytes(b"")
    with CpuLatencyHold(25, path=str(qos)) as hold:
        assert hold.held and str(qos) in hold.note and "25 us" in hold.note
        assert qos.read_bytes() == (25).to_bytes(4, sys.byteorder, signed=True)
        assert _open_on(qos)
    assert not hold.held and not _open_on(qos)
    hold.release()  # a second release is harmless


def test_a_refused_request_says_why_and_holds_nothing(tmp_path):
    missing = CpuLatencyHold(0, path=str(tmp_path / "nowhere"))
    assert not missing.held and "not held" in missing.note and "nowhere" in missing.note
    a_directory = CpuLatencyHold(0, path=str(tmp_path))  # opening it to write fails
    assert not a_directory.held and str(tmp_path) in a_directory.note
    with pytest.raises(ValueError, match="max_us"):
        CpuLatencyHold(-1, path=str(tmp_path / "x"))


def _halts() -> int | None:
    """Entries into every idle state but polling, summed over the CPUs (None: no cpuidle
    statistics here)."""
    total, seen = 0, False
    for state in Path("/sys/devices/system/cpu").glob("cpu[0-9]*/cpuidle/state[0-9]*"):
        if (state / "name").read_text().strip() != "POLL":
            total += int((state / "usage").read_text())
            seen = True
    return total if seen else None


@pytest.mark.skipif(not os.access(CPU_DMA_LATENCY, os.W_OK) or _halts() is None,
                    reason="needs write access to /dev/cpu_dma_latency and cpuidle statistics")
def test_while_held_idle_cpus_poll_instead_of_halting():
    """0 us held: no CPU enters a halting idle state (each would take longer than 0 us to
    leave) while this test sleeps; released, they halt again."""
    with CpuLatencyHold(0) as hold:
        assert hold.held, hold.note
        time.sleep(0.05)  # CPUs asleep when the request came are woken by the kernel
        before = _halts()
        time.sleep(0.3)
        held = _halts() - before
    before = _halts()
    time.sleep(0.3)
    released = _halts() - before
    assert held == 0 and released > 0, (held, released)
