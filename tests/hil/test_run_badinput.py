"""Bad input to `phoenix-hil run`: refused clearly, quickly, with nothing left running."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from drivers.zenoh_config import free_tcp_port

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


@pytest.mark.parametrize("spec, culprit", [
    ("bogus:target=adv", "unknown fault kind 'bogus'"),
    ("off:target=warp", "unknown target 'warp'"),
    ("slow:target=task.dcc,start_s=-1", "start_s must be >= 0"),
    ("task_crash:target=task.nosuch", "task.nosuch"),
])
def test_bad_fault_exit_2_naming_it_before_anything_starts(spec, culprit, tmp_path):
    p, took = _run("--fault", spec, "--duration", "5", "--settle", "1", "--out",
                   str(tmp_path / "o"))
    assert p.returncode == 2, p.stderr
    assert "--fault" in p.stderr and culprit in p.stderr
    assert not (tmp_path / "o").exists()  # refused before a process or folder was made
    assert "Traceback" not in p.stderr


def _scenario_with_faults(tmp_path, faults: str):
    from hil.scenario import resolve

    path = tmp_path / "faulted.toml"
    path.write_text(resolve("station-keep").read_text() + "\n" + faults)
    return path


def test_scenario_file_faults_reach_the_run(tmp_path):
    """A scenario file's [[faults]] go where --fault strings go: here the device bridge."""
    path = _scenario_with_faults(tmp_path, '[[faults]]\nkind = "garbage"\ntarget = "adv"\n'
                                 'start_s = 1.0\nrate = 0.05\n')
    p, _ = _run(str(path), "--duration", "6", "--settle", "1", "--no-plot", "--quiet",
                "--out", str(tmp_path / "o"), "--json", str(tmp_path / "s.json"))
    assert p.returncode == 0, p.stderr
    import json

    s = json.loads((tmp_path / "s.json").read_text())
    assert [(f["kind"], f["target"]) for f in s["faults"]] == [("garbage", "adv")]
    assert s["serial"]["adv"]["faults"]["bits_flipped"] > 0
    assert s["serial"]["adv"]["frames_bad"] > 0


def test_scenario_file_bad_fault_exit_2_naming_the_file(tmp_path):
    path = _scenario_with_faults(tmp_path, '[[faults]]\nkind = "off"\ntarget = "warp"\n')
    p, _ = _run(str(path), "--duration", "5", "--settle", "1")
    assert p.returncode == 2
    assert "faulted.toml" in p.stderr and "warp" in p.stderr
