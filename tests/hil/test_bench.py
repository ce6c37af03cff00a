"""On the bench: the test plays the external vehicle computer.

A realtime plant (its motor controllers on a CAN bus given by a python-can spec string)
and ``phoenix-hil bridge`` run as separate processes. The test opens the bridge's lines -
the far ends of its ptys and a TCP line it serves (``tcplisten://``, opened here as
``socket://``) - through one helper that takes any pyserial URL, configures the DVL and
ADV through their command dialogue with the project's host drivers, and checks the decoded
velocities against the plant's truth. It drives the shafts with MOTOR_CMD frames on a bus
opened from a spec string, and checks the status frames and the truth respond. Then:
bad ports, busy ports, bad URLs and CAN interfaces exit 2 naming the culprit with no
process left; a TCP line whose far end closes is logged and reopened.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import serial

from drivers.zenoh_config import free_tcp_port

pytestmark = pytest.mark.timeout(180)
CLI = [sys.executable, "-m", "hil.cli"]


def session_members(sid: int) -> list[int]:
    """PIDs of live processes in session ``sid`` (a command started with
    start_new_session: its children, if any survived)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[3]) == sid and fields[0] != "Z":
                out.append(int(d.name))
    return out


class Proc:
    """A CLI process in its own session; stdout lines and stderr kept by reader threads."""

    def __init__(self, *args: str) -> None:
        self.p = subprocess.Popen([*CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True, start_new_session=True)
        self.out: list[str] = []
        self.err: list[str] = []
        self._cv = threading.Condition()
        self._threads = [threading.Thread(target=self._pump, args=(f, lines), daemon=True)
                         for f, lines in ((self.p.stdout, self.out), (self.p.stderr, self.err))]
        for t in self._threads:
            t.start()

    def _pump(self, f, lines: list[str]) -> None:
        for line in f:
            with self._cv:
                lines.append(line.rstrip("\n"))
                self._cv.notify_all()

    def wait_line(self, prefix: str, timeout: float, stream: str = "out") -> str:
        lines = self.out if stream == "out" else self.err
        end = time.monotonic() + timeout
        with self._cv:
            while True:
                hit = next((x for x in lines if prefix in x), None)
                if hit is not None:
                    return hit
                left = end - time.monotonic()
                assert left > 0 and self.p.poll() is None, (
                    f"no {prefix!r} line: rc={self.p.poll()} out={self.out[-5:]} "
                    f"err={self.err[-10:]}")
                self._cv.wait(min(left, 0.2))

    def stop(self) -> int:
        """SIGINT, wait, then SIGKILL the session if needed; every member gone."""
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGINT)
            try:
                self.p.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait(5)
        for t in self._threads:
            t.join(5)
        assert session_members(self.p.pid) == []
        return self.p.returncode


def instrument(kind: str, url: str):
    """The project's host driver of ``kind`` on any pyserial URL (pty path or socket://),
    configured through the instrument's command dialogue and streaming."""
    if kind == "dvl":
        from drivers.dvl_host import DvlHost

        host = DvlHost(url, output_format="PD0", commands=["TP00:00.50"])  # 2 Hz
        host.configure(thread=True)
    else:
        from drivers.host_adv import AdvHost

        host = AdvHost(url)
        host.configure(out_format="BINARY", sample_rate_hz=6.0, velocity_range_cm_s=50,
                       thread=True)
    return host


@pytest.fixture(scope="module")
def plant():
    """A realtime plant; its motor controllers on the CAN spec's bus (CAN over Zenoh on a
    loopback port of its own, standing in for socketcan:can0)."""
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    can_port = free_tcp_port()
    p = Proc("plant", "--realtime", "--listen", ep, "--can",
             f"zenoh:bench/can0,listen=tcp/127.0.0.1:{can_port}")
    try:
        p.wait_line("phoenix-hil plant: ready", 60)
        yield {"endpoint": ep, "can": f"zenoh:bench/can0,connect=tcp/127.0.0.1:{can_port}"}
    finally:
        assert p.stop() == 0, p.err[-10:]


@contextmanager
def bridge(plant_ep: str, *ports: str) -> Iterator[tuple[Proc, dict[str, str]]]:
    b = Proc("bridge", "--plant", plant_ep, *[a for x in ports for a in ("--port", x)])
    try:
        paths = json.loads(b.wait_line("ready ", 60).split(" ", 1)[1])
        yield b, paths
    finally:
        assert b.stop() == 0, b.err[-10:]


@contextmanager
def truth_feed(endpoint: str):
    """(list of (wall arrival s, truth message)), filled while the context is open."""
    from hil.plant_client import PlantClient

    got: list[tuple[float, dict]] = []
    stop = threading.Event()
    with PlantClient(endpoint, timeout_s=10.0) as client:
        feed = client.subscribe_truth()

        def pump() -> None:
            while not stop.is_set():
                msg = feed.get(timeout=0.1)
                if msg is not None:
                    got.append((time.monotonic(), msg))

        t = threading.Thread(target=pump, daemon=True)
        t.start()
        try:
            yield got
        finally:
            stop.set()
            t.join(2)


def truth_at(truths: list[tuple[float, dict]], wall: float) -> dict:
    """The newest truth message that had arrived by wall time ``wall``."""
    before = [m for w, m in truths if w <= wall]
    return before[-1] if before else truths[0][1]


def follow(samples, truths, value, truth_value, air_s: float) -> tuple[float, float, int]:
    """(rms of sample - truth, std of the truth, n): each sample against the truth that
    had arrived when it was measured (arrival minus its time on the wire ``air_s``)."""
    pairs = [(value(s.record), truth_value(truth_at(truths, s.t - air_s))) for s in samples]
    a = np.array(pairs)
    return float(np.sqrt(np.mean((a[:, 0] - a[:, 1]) ** 2))), float(np.std(a[:, 1])), len(a)


def test_vehicle_computer_on_pty_and_socket_lines_and_can(plant):
    from drivers.motor_can import MotorCommander, open_can_bus, parse_can_spec

    tcp = free_tcp_port()
    with bridge(plant["endpoint"], f"adv=tcplisten://127.0.0.1:{tcp}") as (b, paths):
        assert paths["adv"] == f"tcplisten://127.0.0.1:{tcp}"
        assert all(paths[n].startswith("/dev/") for n in ("dvl", "tcm2", "depth"))
        urls = {"dvl": paths["dvl"], "adv": f"socket://127.0.0.1:{tcp}"}
        hosts = {k: instrument(k, u) for k, u in urls.items()}
        bus = open_can_bus(parse_can_spec(plant["can"]), 10.0)  # configuration, not code
        try:
            with truth_feed(plant["endpoint"]) as truths:
                for h in hosts.values():
                    h.drain()
                time.sleep(3.0)  # adrift in the waves, then the shafts at 12 V ahead for
                cmd = MotorCommander(bus)  # 4 s: CAN status, truth and sensors follow
                status = []
                end = time.monotonic() + 4.0
                while time.monotonic() < end:
                    cmd.send([12.0, 12.0])
                    t_next = time.monotonic() + 0.1
                    while (left := t_next - time.monotonic()) > 0:
                        msg = bus.recv(left)
                        if msg is not None and (st := cmd.on_message(msg)) is not None:
                            status.append(st)
                shafts_on = truths[-1][1]["state"][3:5]
                cmd.send([0.0, 0.0])
                dvl, adv = hosts["dvl"].drain(), hosts["adv"].drain()
        finally:
            bus.shutdown()
            for h in hosts.values():
                h.close()
        # PD0 ensemble 213 bytes at 9600 8N1; ADV binary sample ~22 bytes at 9600 8N2
        err_u, std_u, n_dvl = follow(dvl, truths, lambda r: r.velocity_body[0],
                                     lambda m: m["ground_velocity_body"][0], 213 * 10 / 9600)
        err_w, std_w, n_adv = follow(adv, truths, lambda r: r.velocity_m_s[0],
                                     lambda m: m["water_velocity_body"][0], 22 * 11 / 9600)
        print(f"DVL n={n_dvl} rms err {err_u * 100:.2f} cm/s vs truth std {std_u * 100:.2f}; "
              f"ADV n={n_adv} rms err {err_w * 100:.2f} cm/s vs truth std {std_w * 100:.2f}")
        assert n_dvl >= 11 and n_adv >= 36  # 2 Hz and 6 Hz over ~7 s, as configured
        assert std_u > 0.01 and std_w > 0.01  # waves and thrust move the truth by cm/s
        assert err_u < 0.15 * std_u and err_w < 0.15 * std_w
        late = [s for s in status if s.cmd_counter >= 5]
        assert late and min(s.speed_rps for s in late) > 1.0, status[-4:]
        assert min(shafts_on) > 1.0  # the plant's own state: the shafts turn


def test_tcp_line_far_end_closed_is_logged_and_reopened(plant):
    """A TCP serial server (the test) closes the bridge's ADV line mid-run and listens
    again: the bridge logs the loss and the line carries ADV bytes again."""
    port = free_tcp_port()
    srv = socket.create_server(("127.0.0.1", port))
    srv.settimeout(30)
    url = f"socket://127.0.0.1:{port}"
    with bridge(plant["endpoint"], f"adv={url}") as (b, paths):
        conn, _ = srv.accept()
        conn.settimeout(5)
        assert len(conn.recv(4096)) > 0  # the ADV streams (pinging from power-on)
        conn.close()
        srv.close()  # unplugged: nothing listens
        b.wait_line(f"adv: port {url}: lost", 10, "err")
        time.sleep(1.2)  # a few failed reopen attempts
        srv = socket.create_server(("127.0.0.1", port))
        srv.settimeout(10)
        conn, _ = srv.accept()  # the bridge dialled again
        conn.settimeout(5)
        assert len(conn.recv(4096)) > 0
        b.wait_line(f"adv: port {url}: reopened", 5, "err")
        conn.close()
        srv.close()
    st = json.loads(next(x for x in b.out if x.startswith("stats "))[6:])
    assert st["adv"]["port_losses"] >= 1 and st["adv"]["port_reopens"] >= 1


def _refused(*args: str) -> subprocess.CompletedProcess:
    p = subprocess.Popen([*CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    out, err = p.communicate(timeout=60)
    assert session_members(p.pid) == []  # nothing left running
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


@pytest.mark.parametrize("url", ["/dev/ttyPHOENIXNOPE0", "bogus://x",
                                 "socket://127.0.0.1:{closed}", "rfc2217://127.0.0.1:{closed}"])
def test_bridge_port_that_cannot_open_exit_2_naming_it(url):
    url = url.format(closed=free_tcp_port())  # nothing listens there
    p = _refused("bridge", "--port", f"dvl={url}", "--wait", "2")
    assert p.returncode == 2, p.stderr
    assert f"dvl={url}" in p.stderr and "Traceback" not in p.stderr


def test_busy_ports_exit_2_naming_them():
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    holder = serial.serial_for_url(path, exclusive=True)  # another program has the port
    lst = socket.create_server(("127.0.0.1", 0))
    taken = f"tcplisten://127.0.0.1:{lst.getsockname()[1]}"
    try:
        p = _refused("bridge", "--port", f"dvl={path}", "--wait", "2")
        assert p.returncode == 2 and f"dvl={path}" in p.stderr, p.stderr
        assert "lock" in p.stderr
        p = _refused("bridge", "--port", f"adv={taken}", "--wait", "2")
        assert p.returncode == 2 and f"adv={taken}" in p.stderr, p.stderr
        p = _refused("run", "--realtime", "--serial", f"dvl={path}", "--duration", "5",
                     "--settle", "1")
        assert p.returncode == 2 and f"--serial dvl={path}" in p.stderr, p.stderr
    finally:
        holder.close()
        lst.close()
        os.close(master)
        os.close(slave)


@pytest.mark.parametrize("args, culprit", [
    (("plant", "--can", "nosuchbus:can0"), "unknown CAN interface 'nosuchbus'"),
    (("run", "--can", "nosuchbus:can0"), "unknown CAN interface 'nosuchbus'"),
    (("can", "dump", "--can", "nosuchbus:can0"), "unknown CAN interface 'nosuchbus'"),
    (("plant", "--can", "socketcan:phoenixnope0"), "--can socketcan:phoenixnope0"),
    (("run", "--can", "socketcan:phoenixnope0"), "--can socketcan:phoenixnope0"),
    (("run", "--can", "virtual:bench"), "--can virtual: the plant this run starts"),
    (("run", "--serial", "dvl=/dev/null"), "realtime only"),
    (("bridge", "--port", "sonar=/dev/null"), "unknown device 'sonar'"),
])
def test_bad_can_and_serial_options_exit_2(args, culprit):
    if args[0] == "plant":  # its zenoh session on a port of its own
        args = (*args, "--listen", f"tcp/127.0.0.1:{free_tcp_port()}")
    p = _refused(*args)
    assert p.returncode == 2, p.stderr
    assert culprit in p.stderr and "Traceback" not in p.stderr


def test_can_spec_is_python_can_configuration():
    from drivers.motor_can import CanSpecError, can_spec_text, parse_can_spec

    cfg = parse_can_spec("pcan:PCAN_USBBUS1,bitrate=500000,fd=false")
    assert cfg == {"interface": "pcan", "channel": "PCAN_USBBUS1", "bitrate": 500000,
                   "fd": False}
    assert parse_can_spec(can_spec_text(cfg)) == cfg
    z = parse_can_spec("zenoh:a/b,connect=tcp/127.0.0.1:1,connect=tcp/127.0.0.1:2")
    assert z["connect"] == ["tcp/127.0.0.1:1", "tcp/127.0.0.1:2"]
    with pytest.raises(CanSpecError, match="not a key=value"):
        parse_can_spec("socketcan:can0,bitrate")


def test_can_dump_decodes_live_frames_with_the_dbc(plant, tmp_path):
    """``can dump`` on the plant's bus (spec string): the status frames, decoded."""
    p = _refused("can", "dump", "--can", plant["can"], "--count", "6", "--duration", "20",
                 "--json", str(tmp_path / "d.json"))
    assert p.returncode == 0, p.stderr
    lines = [x for x in p.stdout.splitlines() if "MOTOR_STATUS_" in x]
    assert len(lines) >= 5 and "ShaftSpeed=" in lines[0] and "CmdCounter=" in lines[0]
    summary = json.loads((tmp_path / "d.json").read_text())
    assert summary["frames"] == 6


@pytest.mark.slow
def test_run_serial_reads_a_real_instrument_in_realtime(plant, tmp_path):
    """``run --realtime --serial dvl=URL --can SPEC``: the DVL task configures and reads
    the instrument at URL (here the DVL of a standalone bridge on the same plant, on a pty:
    to the firmware a real instrument), the other lines stay on the run's emulators; the
    motor task drives the plant's controllers on the bus of the spec."""
    with bridge(plant["endpoint"]) as (b, paths):
        p = _refused("run", "--realtime", "--plant", plant["endpoint"], "--can", plant["can"],
                     "--serial",
                     f"dvl={paths['dvl']}", "--duration", "15", "--settle", "2", "--quiet",
                     "--no-plot", "--out", str(tmp_path / "run"), "--json",
                     str(tmp_path / "s.json"))
        assert p.returncode == 0, p.stderr[-2000:]
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["serial_urls"] == {"dvl": paths["dvl"]}
    dvl = s["serial"]["dvl"]
    assert dvl["frames_ok"] >= 0.8 * 2 * 15 and dvl["frames_bad"] == 0
    assert dvl["bytes_written"] is None  # not the run's emulator
    assert s["can"]["frames_sent"] > 100 and s["can"]["status_received"] > 100  # --can bus
    outside = json.loads(next(x for x in b.out if x.startswith("stats "))[6:])["dvl"]
    assert outside["bytes_in"] > 0  # the set-up dialogue went to the instrument at URL
    assert outside["bytes_out"] >= dvl["bytes"]
