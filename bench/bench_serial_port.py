"""Benchmark: the device side on a pty versus on a pyserial URL (SerialPort over TCP).

One DVL emulator (:class:`drivers.dvl.DvlEmulator` family via the catalog) pumped by
:class:`drivers.pty.DeviceRunner` on (a) a :class:`drivers.pty.PtyPort`, the host opening
its slave path, and (b) a :class:`drivers.serial_link.SerialPort` on
``tcplisten://127.0.0.1:PORT``, the host opening ``socket://127.0.0.1:PORT``. The host is
:class:`drivers.dvl_host.DvlHost` in both. Measured side by side: the command dialogue's
round trip (median and p90 of ``--commands`` one-line commands, ms) and the PD0 stream at
``TP00:00.20`` (5 Hz; frames in ``--stream`` s, and the spread of their arrival intervals,
ms), with the ratio socket/pty.

Run: python3 bench/bench_serial_port.py [--commands N] [--stream S]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from drivers.catalog import emulator_class
from drivers.dvl_host import DvlHost
from drivers.pty import DeviceRunner, PtyPort
from drivers.serial_link import SerialPort
from drivers.truth import ScriptedTruth
from drivers.zenoh_config import free_tcp_port


def measure(port, url: str, commands: int, stream_s: float) -> dict[str, float]:
    dev = emulator_class("dvl")({}, np.random.default_rng(1))
    runner = DeviceRunner(dev, port, truth=ScriptedTruth()).start()
    host = DvlHost(url, output_format="PD0", commands=["TP00:00.20"])
    try:
        host.enter_command_mode()
        rtt = []
        for _ in range(commands):
            t = time.perf_counter()
            host.command("TP00:00.20")
            rtt.append((time.perf_counter() - t) * 1e3)
        host.command("PD0")
        host.start(thread=True)
        time.sleep(stream_s)
        recs = host.drain()
        gaps = np.diff([r.t for r in recs]) * 1e3
    finally:
        host.close()
        runner.stop()
        port.close()
    return {"rtt_p50_ms": float(np.median(rtt)), "rtt_p90_ms": float(np.percentile(rtt, 90)),
            "frames": float(len(recs)),
            "gap_std_ms": float(np.std(gaps)) if gaps.size else float("nan")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--commands", type=int, default=50)
    ap.add_argument("--stream", type=float, default=5.0)
    a = ap.parse_args()
    pty = PtyPort()
    r_pty = measure(pty, pty.path, a.commands, a.stream)
    tcp = free_tcp_port()
    r_tcp = measure(SerialPort(f"tcplisten://127.0.0.1:{tcp}", 9600, "8N1"),
                    f"socket://127.0.0.1:{tcp}", a.commands, a.stream)
    print(f"{'':14s}{'pty':>10s}{'socket':>10s}{'ratio':>8s}")
    for k in r_pty:
        ratio = r_tcp[k] / r_pty[k] if r_pty[k] else float("nan")
        print(f"{k:14s}{r_pty[k]:10.2f}{r_tcp[k]:10.2f}{ratio:8.2f}")


if __name__ == "__main__":
    main()
