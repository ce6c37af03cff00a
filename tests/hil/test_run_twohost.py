"""Two hosts: the plant in its own Linux network namespace (ip netns + a veth pair, as root),
the device bridge, executive and runner here; linked only over that veth. The stack holds
station. Skipped, with the reason, where network namespaces cannot be made."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil.children import PLANT_CHILD
from hil.runner import RunConfig, run

sys.path.insert(0, str(Path(__file__).parent))
from _hil_stack import alive  # noqa: E402

pytestmark = pytest.mark.timeout(300)


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)


@pytest.fixture
def netns():
    """(namespace name, plant address) with a veth link host <-> namespace."""
    if shutil.which("ip") is None:
        pytest.skip("iproute2 'ip' not installed")
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (CAP_NET_ADMIN)")
    tag = f"{os.getpid() % 10000}"
    ns, host_if, ns_if = f"phx{tag}", f"phxh{tag}", f"phxn{tag}"
    octet = os.getpid() % 250 + 1
    host_ip, ns_ip = f"10.213.{octet}.1", f"10.213.{octet}.2"
    r = _ip("netns", "add", ns)
    if r.returncode != 0:
        pytest.skip(f"ip netns add not permitted here: {r.stderr.strip()}")
    try:
        for cmd in (("link", "add", host_if, "type", "veth", "peer", "name", ns_if),
                    ("link", "set", ns_if, "netns", ns),
                    ("addr", "add", f"{host_ip}/30", "dev", host_if),
                    ("link", "set", host_if, "up"),
                    ("netns", "exec", ns, "ip", "addr", "add", f"{ns_ip}/30", "dev", ns_if),
                    ("netns", "exec", ns, "ip", "link", "set", ns_if, "up"),
                    ("netns", "exec", ns, "ip", "link", "set", "lo", "up")):
            r = _ip(*cmd)
            if r.returncode != 0:
                pytest.skip(f"veth set-up failed ({' '.join(cmd)}): {r.stderr.strip()}")
        yield ns, ns_ip
    finally:
        _ip("link", "delete", host_if)
        _ip("netns", "delete", ns)


@pytest.mark.slow
def test_plant_in_another_network_namespace_holds_station(netns, tmp_path):
    ns, ns_ip = netns
    endpoint = f"tcp/{ns_ip}:7447"
    overrides = {"run.duration_s": 20.0, "run.settle_s": 5.0}
    plant = subprocess.Popen(
        ["ip", "netns", "exec", ns, sys.executable, "-c", PLANT_CHILD, "plant", "--lockstep",
         "--listen", endpoint, "--set", "run.duration_s=20.0", "--set", "run.settle_s=5.0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        end = time.monotonic() + 60
        line = ""
        while "ready" not in line:
            assert plant.poll() is None, plant.communicate()
            assert time.monotonic() < end, "plant did not start in the namespace"
            line = plant.stdout.readline()
        # the plant is not reachable on loopback from here: only over the veth
        s = run(RunConfig(overrides=overrides, plant=endpoint, out_dir=tmp_path, plot=False))
        assert s["exit_code"] == 0, s["exit_reason"]
        assert s["plant_endpoint"] == endpoint and s["ticks"] == 160
        assert 0.0 < s["position_std_m"] < 0.5
        assert s["can"]["status_lost"] == 0 and s["serial"]["dvl"]["frames_bad"] == 0
    finally:
        if plant.poll() is None:
            os.killpg(plant.pid, signal.SIGINT)
            try:
                plant.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(plant.pid, signal.SIGKILL)
                plant.wait(5)
    assert not alive(plant.pid)
