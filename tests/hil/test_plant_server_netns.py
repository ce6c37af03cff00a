"""Two hosts, emulated: the plant in another Linux network namespace behind a veth pair.

Needs root and iproute2 (``ip netns``); skipped with the reason otherwise. The link is a
private veth pair in 198.18.0.0/15 (RFC 2544 benchmarking range): nothing leaves the
machine. The namespace (and with it the veth pair) is deleted afterwards.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys

import pytest

from drivers.can_zenoh import ZenohBus
from drivers.motor_can import MotorCommander
from hil.plant_client import PlantClient

CLI = "import sys; from hil.cli import main; sys.exit(main())"


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)


@pytest.fixture
def netns():
    if shutil.which("ip") is None:
        pytest.skip("iproute2 `ip` not installed")
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    name = f"phx{os.getpid() % 100000}"
    sub = os.getpid() % 250
    host_ip, ns_ip = f"198.18.{sub}.1", f"198.18.{sub}.2"
    veth_h, veth_n = f"{name}h", f"{name}n"
    r = _ip("netns", "add", name)
    if r.returncode != 0:
        pytest.skip(f"ip netns add not permitted here: {r.stderr.strip()}")
    try:
        steps = [
            ("link", "add", veth_h, "type", "veth", "peer", "name", veth_n),
            ("link", "set", veth_n, "netns", name),
            ("addr", "add", f"{host_ip}/30", "dev", veth_h),
            ("link", "set", veth_h, "up"),
            ("netns", "exec", name, "ip", "addr", "add", f"{ns_ip}/30", "dev", veth_n),
            ("netns", "exec", name, "ip", "link", "set", veth_n, "up"),
            ("netns", "exec", name, "ip", "link", "set", "lo", "up"),
        ]
        for cmd in steps:
            r = _ip(*cmd)
            if r.returncode != 0:
                pytest.skip(f"`ip {' '.join(cmd)}` failed: {r.stderr.strip()}")
        yield name, ns_ip
    finally:
        _ip("netns", "del", name)
        _ip("link", "del", veth_h)  # normally gone with the namespace


def test_plant_in_another_namespace(netns):
    name, ns_ip = netns
    ep = f"tcp/{ns_ip}:7447"
    proc = subprocess.Popen(["ip", "netns", "exec", name, sys.executable, "-c", CLI, "plant",
                             "--lockstep", "--listen", ep],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with PlantClient(ep, timeout_s=30.0) as c:
            assert c.hello["pid"] == proc.pid  # `ip netns exec` execs: the PID is the plant's
            with ZenohBus(c.hello["can_channel"], connect=[ep]) as bus:
                cmd = MotorCommander(bus)
                assert bus.wait_for_peers(10.0)
                for k in range(1, 25):
                    cmd.send([12.0, 12.0])
                    assert c.step(command_frames=2 * k)["step"] == k
                status = None
                while status is None or status.counter != 23:
                    m = bus.recv(5.0)
                    assert m is not None, "no motor status from the other namespace"
                    status = cmd.on_message(m) or status
            assert status.speed_rps > 1.0 and status.cmd_counter == cmd.counter
            os.kill(proc.pid, signal.SIGTERM)
            assert c.wait_lost(5.0)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        assert '"steps": 24' in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)
    r = _ip("netns", "exec", name, "cat", "/proc/net/tcp")
    listening = [ln for ln in r.stdout.splitlines()[1:] if ln.split()[3] == "0A"]
    assert listening == [], "a socket still listens inside the plant's namespace"
