"""Bad input to `phoenix-hil run`: refused clearly, quickly, with nothing left running."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from hil.zenoh_config import free_tcp_port

pytestmark = pytest.mark.timeout(120)


def _run(*args: str) -> tuple[subprocess.CompletedProcess, float]:
    t = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "hil.cli", "run", *args], capture_output=True,
                       text=True, timeout=60)
    return p, time.monotonic() - t


def test_unknown_scenario_exit_2_naming_it():
    p, _ = _run("no-such-scenario", "--duration", "5", "--settle", "1")
    assert p.returncode == 2
    assert "no-such-scenario" in p.stderr and "--scenario" in p.stderr


def test_bad_endpoint_syntax_exit_2_naming_the_option():
    p, _ = _run("--plant", "127.0.0.1:7447", "--duration", "5", "--settle", "1")
    assert p.returncode == 2
    assert "--plant" in p.stderr


def test_unreachable_plant_clear_error_within_5_s(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"  # nobody listens there
    p, wall = _run("--plant", endpoint, "--duration", "5", "--settle", "1", "--out",
                   str(tmp_path), "--quiet")
    assert p.returncode == 1
    assert endpoint in p.stderr and "no plant" in p.stderr
    assert wall < 5.0
    # nothing was started: no pids.json (written once the stack runs), no bridge left
    assert not (tmp_path / "pids.json").exists()
