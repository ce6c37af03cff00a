"""The device bridge's lockstep pump alone: CPU per tick and the bytes it puts on the ptys.

    python bench/bench_bridge.py [--duration S] [--scenario NAME] [--repeat N]

Records S s of the scenario's plant truth in process (:class:`plant.server.PlantCore`,
encoded and decoded through the wire as the bridge receives it), then runs
:class:`hil.device_bridge.LockstepPump` over it with the run's emulators (the scenario's
device settings and seed, started pinging at t = 0) on real ptys, a client draining every
slave after each tick, and prints

* the pump's CPU per tick (this thread, ``time.thread_time``; best of ``--repeat``) and its
  wall time per tick, split into the truth hand-over (wire message -> InstrumentTruth)
  and the emulators plus pty writes;
* per device the bytes written and a sha256 of them: the noise streams and the encodings
  must not change with a speed-up (compare the digests with a tree of main:
  ``PYTHONPATH=/path/to/main python bench/bench_bridge.py``; run both under the same load
  and compare the CPU figures side by side).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import queue
import time


def record_truth(s, n: int) -> list[dict]:
    """``n`` decoded truth messages of the scenario's world (steps 1..n), a constant 5 V."""
    from drivers import plant_link as wire
    from hil.world import world_from_scenario
    from plant.server import PlantCore

    core = PlantCore(world_from_scenario(s), 1.0 / s.run.control_rate_hz, s.run.plant_substeps)
    out = []
    for k in range(1, n + 1):
        core.advance([5.0, 5.0])
        msg = wire.decode(wire.encode("truth", {**core.truth(), "step": k}), "truth")
        out.append(msg)
    return out


def pump_once(s, msgs: list[dict]) -> tuple[float, float, float, dict[str, tuple[int, str]]]:
    """One pass: (CPU s, wall s, truth hand-over CPU s, {device: (bytes, sha256)})."""
    from drivers.pty import PtyPort
    from hil.device_bridge import LinkGate, LockstepPump, TruthLink, make_devices
    from hil.firmware_params import device_settings
    from hil.plant_client import instrument_truth

    period = 1.0 / s.run.control_rate_hz
    link = TruthLink((), s.run.seed)
    raw = make_devices(device_settings(s), s.run.seed)
    for d in raw.values():  # as the bridge makes them (an attribute main's tree ignores)
        d.keep_emitted = False
    devices = {n: LinkGate(d, link) for n, d in raw.items()}
    ports = {n: PtyPort() for n in devices}
    clients = {n: os.open(p.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
               for n, p in ports.items()}
    digests = {n: hashlib.sha256() for n in devices}
    sizes = dict.fromkeys(devices, 0)
    truths: queue.SimpleQueue = queue.SimpleQueue()
    pump = LockstepPump(devices, ports, period, truths, link)
    cpu = wall = 0.0
    try:
        for k in range(len(msgs) + 1):
            if k >= 1:
                truths.put(msgs[k - 1])
            c0, w0 = time.thread_time(), time.perf_counter()
            pump.tick(k)
            cpu += time.thread_time() - c0
            wall += time.perf_counter() - w0
            for n, fd in clients.items():  # the sensor tasks' side of the lines
                while True:
                    try:
                        data = os.read(fd, 65536)
                    except BlockingIOError:
                        break
                    if not data:
                        break
                    digests[n].update(data)
                    sizes[n] += len(data)
        c0 = time.thread_time()
        for m in msgs:
            instrument_truth(m)
        conv = time.thread_time() - c0
    finally:
        for fd in clients.values():
            os.close(fd)
        for p in ports.values():
            p.close()
    return cpu, wall, conv, {n: (sizes[n], digests[n].hexdigest()[:16]) for n in devices}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--duration", type=float, default=120.0, help="vehicle seconds (120)")
    p.add_argument("--scenario", default="station-keep")
    p.add_argument("--repeat", type=int, default=3, help="passes; the best CPU is printed")
    a = p.parse_args()
    from hil.runner import RunConfig, load_scenario

    s = load_scenario(RunConfig(scenario=a.scenario, overrides={
        "run.duration_s": a.duration, "run.settle_s": a.duration / 4}))
    n = int(round(a.duration * s.run.control_rate_hz))
    msgs = record_truth(s, n)
    runs = [pump_once(s, msgs) for _ in range(max(1, a.repeat))]
    best = min(runs, key=lambda r: r[0])
    if any(r[3] != runs[0][3] for r in runs):
        raise SystemExit("bench_bridge: the bytes differ between passes (not deterministic)")
    cpu, wall, conv, out = best
    ticks = n + 1
    print(f"scenario {a.scenario}, {a.duration:g} s = {ticks} ticks; load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"pump CPU per tick {1e3 * cpu / ticks:.3f} ms (wall {1e3 * wall / ticks:.3f} ms); "
          f"of it truth message -> InstrumentTruth {1e3 * conv / ticks:.3f} ms")
    for name, (size, digest) in out.items():
        print(f"  {name:8s} {size:8d} bytes  sha256 {digest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
