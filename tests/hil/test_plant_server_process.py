"""The plant as a separate process: `phoenix-hil plant`, stopped by PID, nothing left behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from drivers.zenoh_config import (
    DEFAULT_LEASE_MS,
    LOCKSTEP_LEASE_MS,
    lease_for,
    loopback_endpoint,
    open_session,
)
from firmware_sim.rt import CPU_DMA_LATENCY, load_scaled
from hil.plant_client import PlantClient, PlantLost, StepError

sys.path.insert(0, str(Path(__file__).parent))
from _hil_stack import open_paths  # noqa: E402

CLI = "import sys; from hil.cli import main; sys.exit(main())"
START_TIMEOUT = load_scaled(30.0)  # a cold interpreter importing numpy/scipy, loaded machine


def _listening(port: int) -> bool:
    """True if any socket LISTENs on ``port`` (from /proc/net/tcp{,6}; state 0A)."""
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = open(name).read().splitlines()[1:]
        except FileNotFoundError:
            continue
        for line in lines:
            fields = line.split()
            if fields[3] == "0A" and int(fields[1].rsplit(":", 1)[1], 16) == port:
                return True
    return False


def _start(*args: str) -> subprocess.Popen:
    # (not ``-m hil.cli``: run as __main__, hil.cli's UsageError would be a second class)
    return subprocess.Popen([sys.executable, "-c", CLI, "plant", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _reap(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.communicate(timeout=30)


def _hang(proc: subprocess.Popen) -> None:
    """SIGSTOP the process and return once it is stopped (state T in /proc): the signal is
    delivered asynchronously, and a request sent at once could still be served (seen once:
    a step answered after the kill)."""
    os.kill(proc.pid, signal.SIGSTOP)
    deadline = time.monotonic() + 5.0
    stat = Path(f"/proc/{proc.pid}/stat")
    while stat.read_text().rsplit(")", 1)[1].split()[0] != "T":
        assert time.monotonic() < deadline, f"plant {proc.pid} not stopped 5 s after SIGSTOP"
        time.sleep(0.001)


def _port(ep: str) -> int:
    return int(ep.rsplit(":", 1)[1])


def test_plant_process_lockstep_then_sigterm_leaves_nothing():
    ep = loopback_endpoint()
    proc = _start("station-keep", "--lockstep", "--listen", ep)
    try:
        with PlantClient(ep, timeout_s=START_TIMEOUT) as c:
            assert c.hello["pid"] == proc.pid and c.hello["mode"] == "lockstep"
            assert (c.hello["scenario"], c.hello["seed"]) == ("station-keep", 1)
            feed = c.subscribe_truth()
            rtt = []
            for k in range(1, 41):
                t0 = time.perf_counter()
                assert c.step()["step"] == k
                rtt.append(time.perf_counter() - t0)
            with pytest.raises(StepError, match="duplicate step 40"):
                c.step(40)
            last = None
            for _ in range(40):
                last = feed.get(10.0)
            assert last["step"] == 40 and last["t"] == pytest.approx(5.0)
            assert _listening(_port(ep))
            held = CPU_DMA_LATENCY in open_paths(proc.pid)  # the plant's own hold
            os.kill(proc.pid, signal.SIGTERM)
            assert c.wait_lost(5.0), "plant's liveliness token outlived SIGTERM"
        out, err = proc.communicate(timeout=30)
    finally:
        _reap(proc)
    assert proc.returncode == 0, err
    summary = json.loads(out.strip().splitlines()[-1])["plant_summary"]
    assert summary["steps"] == 40 and summary["step_errors"] == 1
    assert summary["cpu_latency_held"] is held  # held where this machine permits it
    assert held or not os.access(CPU_DMA_LATENCY, os.W_OK), summary["cpu_latency_note"]
    assert not os.path.exists(f"/proc/{proc.pid}")
    assert not _listening(_port(ep)), "the plant's port is still listening after exit"
    rtt.sort()
    print(f"lockstep step RTT (plant process): median {1e3 * rtt[20]:.2f} ms, "
          f"max {1e3 * rtt[-1]:.2f} ms")


def test_killed_plant_is_detected_and_frees_its_port():
    ep = loopback_endpoint()
    proc = _start("--lockstep", "--listen", ep)
    try:
        with PlantClient(ep, timeout_s=START_TIMEOUT, step_timeout_s=5.0) as c:
            c.step()
            t0 = time.monotonic()
            proc.kill()
            assert c.wait_lost(5.0)
            detect = time.monotonic() - t0
            with pytest.raises((PlantLost, StepError)):
                c.step()
        proc.wait(10)
    finally:
        _reap(proc)
    assert not _listening(_port(ep))
    print(f"SIGKILLed plant seen dead after {1e3 * detect:.1f} ms")


def test_hung_plant_is_declared_lost_after_the_lease():
    """SIGSTOP: no exit, no FIN - only the link lease reveals it (1 s, the realtime lease,
    given explicitly to a lockstep plant here). A step pending on the hung plant fails with
    PlantLost then, not after the 10 s step timeout."""
    ep = loopback_endpoint()
    proc = _start("--lockstep", "--listen", ep, "--lease-ms", str(DEFAULT_LEASE_MS))
    try:
        with PlantClient(ep, timeout_s=START_TIMEOUT, step_timeout_s=10.0) as c:
            c.step()
            _hang(proc)
            t0 = time.monotonic()
            with pytest.raises(PlantLost, match="vanished while step 2 was pending"):
                c.step()
            waited = time.monotonic() - t0
    finally:
        os.kill(proc.pid, signal.SIGCONT)
        _reap(proc)
    assert 0.3 < waited < 5.0, f"hung plant declared lost after {waited:.2f} s"
    print(f"hung (SIGSTOPped) plant declared lost after {waited:.2f} s (lease 1 s)")


def test_lockstep_plant_starved_for_longer_than_the_realtime_lease_is_not_lost():
    """Lockstep's lease is zenoh's 10 s (drivers.zenoh_config.lease_for): a plant that gets
    no CPU for 2 s (SIGSTOP, then SIGCONT - what a loaded machine does to a process now
    and then) answers the pending step late, and the run goes on; a plant hung for longer
    than the step timeout fails the step by that timeout (StepError 'timeout'), not as a
    lost peer."""
    assert lease_for("lockstep") == LOCKSTEP_LEASE_MS > 2000 + 1000
    ep = loopback_endpoint()
    proc = _start("--lockstep", "--listen", ep)
    try:
        with PlantClient(ep, timeout_s=START_TIMEOUT, step_timeout_s=6.0,
                         lease_ms=lease_for("lockstep")) as c:
            c.step()
            _hang(proc)
            threading.Timer(2.0, os.kill, (proc.pid, signal.SIGCONT)).start()
            t0 = time.monotonic()
            assert c.step()["step"] == 2  # answered after the stall, link kept
            assert time.monotonic() - t0 > 1.5
            assert c.plant_alive
            c.step_timeout_s = 1.5
            _hang(proc)
            t0 = time.monotonic()
            with pytest.raises(StepError) as err:
                c.step()
            waited = time.monotonic() - t0
            assert err.value.code == "timeout" and c.plant_alive
    finally:
        os.kill(proc.pid, signal.SIGCONT)
        _reap(proc)
    assert 1.4 < waited < 4.0, f"hung lockstep plant's step failed after {waited:.2f} s"


def test_realtime_process_runs_its_duration_and_reports_lateness(tmp_path):
    ep = loopback_endpoint()
    out_json = tmp_path / "plant.json"
    proc = _start("--realtime", "--duration", "2", "--listen", ep, "--json", str(out_json),
                  "--no-cpu-hold")
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        _reap(proc)
    assert proc.returncode == 0, err
    s = json.loads(out_json.read_text())
    assert s["mode"] == "realtime" and s["ticks"] == 16 and s["t"] == pytest.approx(2.0)
    assert s["cpu_latency_held"] is None and s["cpu_latency_note"] is None  # not asked
    for key in ("deadline_misses", "lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms"):
        assert key in s
    assert not _listening(_port(ep))


def test_port_in_use_and_bad_options_fail_clearly(capsys):
    """In-process through hil.cli.main (same code path as the console script)."""
    from hil.cli import main

    ep = loopback_endpoint()
    with open_session(listen=[ep]):
        assert main(["plant", "--lockstep", "--listen", ep]) == 1
    err = capsys.readouterr().err
    assert "Address already in use" in err and ep in err
    for argv, culprit in ((["--listen", "127.0.0.1:7447"], "--listen"),
                          (["no-such-scenario"], "no-such-scenario"),
                          (["--vehicle", "a/b"], "--vehicle"),
                          (["--realtime", "--lockstep"], "--lockstep")):
        with pytest.raises(SystemExit) as e:
            main(["plant", *argv])
        assert e.value.code == 2
        assert culprit in capsys.readouterr().err


def test_plant_through_a_router():
    """Plant and client both connect to a zenoh router (here a router-mode session)."""
    router_ep = loopback_endpoint()
    with open_session(listen=[router_ep], mode="router"):
        proc = _start("--lockstep", "--connect", router_ep, "--vehicle", "routed")
        try:
            with PlantClient(router_ep, vehicle="routed", timeout_s=START_TIMEOUT) as c:
                assert [c.step()["step"] for _ in range(3)] == [1, 2, 3]
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=30)
        finally:
            _reap(proc)
    assert proc.returncode == 0
