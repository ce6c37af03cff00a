"""Clean shutdown of `phoenix-hil run`: Ctrl-C (SIGINT to the runner process) and a crash
(the plant killed) leave no process, pty, shared-memory segment or Zenoh port behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from firmware_sim.rt import CPU_DMA_LATENCY

sys.path.insert(0, str(Path(__file__).parent))
from _hil_stack import alive, leftovers, open_paths  # noqa: E402

pytestmark = pytest.mark.timeout(300)


def _start(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hil.cli", "run", "--duration", "3600",
                             "--out", str(out), "--quiet", "--no-plot", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_ticking(proc: subprocess.Popen, out: Path, timeout: float = 90.0) -> dict:
    end = time.monotonic() + timeout
    while not (out / "pids.json").exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "the stack did not start"
        time.sleep(0.2)
    time.sleep(2.0)  # some ticks
    assert proc.poll() is None, proc.communicate()
    return json.loads((out / "pids.json").read_text())


@pytest.mark.parametrize("extra", [(), ("--no-cpu-hold",)], ids=["cpu-hold", "no-cpu-hold"])
def test_ctrl_c_stops_everything_cleanly(tmp_path, extra):
    """... and while it ticked the runner held the CPUs' wake-up latency (where this
    machine permits), unless told not to."""
    proc = _start(tmp_path, *extra)
    try:
        info = _wait_ticking(proc, tmp_path)
        held = CPU_DMA_LATENCY in open_paths(info["runner"])
        # one request is enough: the plant the run started leaves it to the runner
        assert CPU_DMA_LATENCY not in open_paths(info["plant"])
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["exit_reason"] == "SIGINT"
    assert summary["ticks"] > 8
    assert leftovers(tmp_path) == []
    notes = [n for n in summary["realtime_notes"] if n.startswith("CPU wake-up latency")]
    if extra:
        assert not held and notes == [] and summary["cpu_latency_held"] is None
    else:
        assert summary["cpu_latency_held"] is held and len(notes) == 1
        assert notes[0].startswith("CPU wake-up latency held" if held else
                                   "CPU wake-up latency not held")
        assert held or not os.access(CPU_DMA_LATENCY, os.W_OK), notes


def test_plant_crash_stops_everything(tmp_path):
    proc = _start(tmp_path)
    try:
        info = _wait_ticking(proc, tmp_path)
        os.kill(info["plant"], signal.SIGKILL)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "plant" in summary["exit_reason"].lower(), summary["exit_reason"]
    assert not alive(info["plant"])
    assert leftovers(tmp_path) == []
