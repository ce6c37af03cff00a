"""Benchmark: where a lockstep tick's time goes on the plant link (issue 6 "Speed").

Measured in one run, side by side, per control period (T = 0.125 s):

* plant physics alone: PlantCore.advance (plant.vehicle RK4 + the chunked sea) + truth;
* wire: truth encode + decode (drivers.plant_link, binary), two MOTOR_STATUS encodes
  (cantools);
* the link: a lockstep step against a plant *process* (Zenoh get -> queryable -> reply),
  without and with the CAN voltage command and its barrier;
* CAN over Zenoh between two processes: one frame out and one back (RTT).

Prints per-tick milliseconds, the implied speed-up over real time (T / per-tick time) and
the share of the 100x goal's budget (1 h of vehicle time at 8 Hz in 36 s = 1.25 ms per tick).

Run: python3 bench/bench_plant_link.py [--scenario NAME] [--steps N]
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np

CLI = "import sys; from hil.cli import main; sys.exit(main())"
BUDGET_MS = 36.0 / (3600 * 8) * 1e3  # 1.25 ms per tick for 1 h in 36 s

ECHO = textwrap.dedent("""
    import sys, can
    bus = can.Bus(interface="zenoh", channel=sys.argv[1], connect=sys.argv[2])
    try:
        print("ready", flush=True)
        while True:
            m = bus.recv(5.0)
            if m is None or bytes(m.data) == b"stop":
                break
            bus.send(m)
    finally:
        bus.shutdown()
""")


def _per_tick(fn, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e3


def physics(scenario: str, n: int) -> dict[str, float]:
    from drivers import plant_link as wire
    from drivers.motor_can import MotorCodec
    from hil.scenario import load
    from hil.world import world_from_scenario
    from plant.server import PlantCore

    s = load(scenario)
    core = PlantCore(world_from_scenario(s), 1.0 / s.run.control_rate_hz, s.run.plant_substeps)
    out = {"plant advance": _per_tick(lambda: core.advance([8.0, 8.0]), n),
           "truth fields": _per_tick(core.truth, n)}
    tr = core.truth()
    payload = wire.encode("truth", tr)
    out["truth encode+decode"] = _per_tick(lambda: wire.decode(wire.encode("truth", tr)), n)
    codec = MotorCodec()
    out["2 status encodes"] = _per_tick(
        lambda: [codec.encode_status(sh, 8.0, 2.0, 1, 1) for sh in ("port", "stbd")], n)
    out["_truth_bytes"] = float(len(payload))
    return out


def link(scenario: str, n: int) -> dict[str, float]:
    from drivers.can_zenoh import ZenohBus
    from drivers.motor_can import MotorCommander
    from drivers.zenoh_config import loopback_endpoint
    from hil.plant_client import PlantClient

    ep = loopback_endpoint()
    proc = subprocess.Popen([sys.executable, "-c", CLI, "plant", scenario, "--lockstep",
                             "--listen", ep], stdout=subprocess.DEVNULL)
    out: dict[str, float] = {}
    try:
        with PlantClient(ep, timeout_s=60.0) as c, \
                ZenohBus(c.hello["can_channel"], connect=[ep]) as bus:
            cmd = MotorCommander(bus)
            bus.wait_for_peers(10.0)
            out["lockstep step (no CAN)"] = _per_tick(c.step, n)
            sent = {"frames": 0}

            def step_after_command():  # one pair on CAN, then the step waits for both frames
                cmd.send([8.0, 8.0])
                sent["frames"] += 2
                return c.step(command_frames=sent["frames"])

            out["lockstep step + CAN command/barrier"] = _per_tick(step_after_command, n)
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return out


def can_rtt(n: int) -> dict[str, float]:
    import can

    from drivers.can_zenoh import ZenohBus
    from drivers.zenoh_config import loopback_endpoint

    ep = loopback_endpoint()
    key = "bench/can"
    with ZenohBus(key, listen=[ep]) as bus:
        child = subprocess.Popen([sys.executable, "-c", ECHO, key, ep], stdout=subprocess.PIPE,
                                 text=True)
        try:
            child.stdout.readline()
            bus.wait_for_peers(10.0)
            msg = can.Message(arbitration_id=0x101, data=bytes(4), is_extended_id=False)
            rtt = []
            for _ in range(n):
                t0 = time.perf_counter()
                bus.send(msg)
                bus.recv(5.0)
                rtt.append(time.perf_counter() - t0)
            bus.send(can.Message(arbitration_id=1, data=b"stop", is_extended_id=False))
            child.wait(10)
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
    rtt = np.sort(rtt) * 1e3
    return {"CAN RTT median": float(np.median(rtt)), "CAN RTT p99": float(rtt[int(0.99 * n)])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="station-keep")
    ap.add_argument("--steps", type=int, default=2000)
    a = ap.parse_args()
    rows = {**physics(a.scenario, a.steps), **link(a.scenario, a.steps), **can_rtt(a.steps)}
    print(f"plant link, scenario {a.scenario}, {a.steps} ticks each "
          f"(truth payload {rows.pop('_truth_bytes'):.0f} B)")
    print(f"{'part':40s} {'ms/tick':>9s} {'x real time':>12s} {'of 1.25 ms budget':>18s}")
    for k, v in rows.items():
        print(f"{k:40s} {v:9.3f} {125.0 / v:12.0f} {v / BUDGET_MS:17.0%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
