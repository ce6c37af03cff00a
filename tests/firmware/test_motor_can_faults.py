"""CAN link faults in the motor task (FaultyBus on its python-can bus), against the plant's
real motor node on a python-can virtual bus, driven like the lockstep protocol: tick k ->
the plant's barrier waits until it has received ``can_cmd_frames`` command frames -> one
plant step reports status -> tick k+1. The barrier is the plant's own
(MotorNode.has_received, as plant.server._await_command): it counts frames, so a dropped,
delayed or bit-flipped command never stalls it."""

from __future__ import annotations

import json

import can
import numpy as np
import pytest

from firmware_sim.bus import Sample
from firmware_sim.task import Tick

T = 0.125


def _maps():
    from hil.firmware_params import motor_maps
    from hil.scenario import load

    return motor_maps(load("station-keep"))


MAPS = _maps()


def _fault(kind: str, **kw) -> dict:
    from hil.faults import make

    return make({"kind": kind, "target": "can", **kw}).as_dict()


def run_lockstep(faults, ticks: int = 48, seed: int = 1, n_rps: float = 5.0, tmp=None,
                 barrier_s: float = 1.0):
    """Drive task + motor node for ``ticks`` lockstep periods; per tick (can_cmd_frames,
    the counter the plant's shafts agree on after its barrier (None: they differ), the
    applied voltage [2], can_status_rx), and the task and node."""
    from firmware_sim.tasks.motor import MotorOutputTask
    from plant.motor_node import MotorNode
    from plant.propulsion import PORT, STARBOARD

    ch = f"test-motor-faults-{id(object())}"
    stats = str(tmp / "motor.json") if tmp is not None else None
    task = MotorOutputTask(MAPS, can={"interface": "virtual", "channel": ch}, mode="lockstep",
                           status_timeout_s=1.0, can_faults=faults, fault_seed=seed,
                           stats_path=stats)
    node_bus = can.Bus(interface="virtual", channel=ch)
    rows = []
    try:
        task.setup()
        node = MotorNode(node_bus, (PORT, STARBOARD))
        for k in range(ticks):
            out = task.iterate(Tick(k, k * T, T, 0), {
                "n_cmd": Sample(n_rps + 0.01 * k, k + 1, k, k * T, True)})
            assert out["motor_cmd_seq"] == k % 256  # the counter sent, whatever the link
            frames = out["can_cmd_frames"]
            node.poll(0.0)  # the plant's barrier (plant.server._await_command)
            waited = 0.0
            while not node.has_received(frames):
                assert waited < barrier_s, f"tick {k}: plant barrier stalls on frame " \
                    f"{frames} (received {node.command_frames})"
                node.poll(0.05)
                waited += 0.05
            rows.append((frames, node.last_command_counter(), node.voltages().tolist(),
                         out["can_status_rx"]))
            node.report([4.0, 4.0])  # the plant step after tick k
        task.on_stop()
    finally:
        task.teardown()
        node_bus.shutdown()
    return rows, task, node


def test_off_window_drops_both_directions_and_never_stalls(tmp_path):
    # ticks 16..31 (2 s .. 4 s) off
    rows, task, node = run_lockstep([_fault("off", start_s=2.0, duration_s=2.0)], tmp=tmp_path)
    frames = [r[0] for r in rows]
    assert frames[:16] == [2 * (k + 1) for k in range(16)]
    assert frames[16:32] == [32] * 16  # nothing left the layer
    assert frames[32:] == [32 + 2 * (k - 31) for k in range(32, 48)]
    applied = [r[1] for r in rows]
    assert applied[16:32] == [15] * 16 and applied[32:] == list(range(32, 48))
    volts = [r[2] for r in rows]
    assert all(v == volts[15] for v in volts[16:32])  # the plant applies nothing new
    rx = [r[3] for r in rows]
    assert rx[16] == rx[31] and rx[32] > rx[31]  # status frames stop with the link
    assert node.counters()["commands"]["port"] == {"received": 32, "lost": 16,
                                                   "duplicates": 0}
    st = json.loads((tmp_path / "motor.json").read_text())
    # 16 command pairs + 16 status pairs dropped, nothing flipped or delayed
    assert st["faults"] == {"frames_dropped": 64, "bits_flipped": 0, "frames_delayed": 0}
    # the last step's status is never read; on stop the task sent one more (0 V) pair
    assert st["frames_sent"] == 2 * 48 + 2 and st["command_frames_out"] == 2 * 32 + 2
    assert st["status_arrived"] == 2 * 47
    assert st["status_received"] == 2 * 47 - 32 == task.stats()["status_received"]


def test_intermittent_drops_whole_pairs_deterministically_per_seed():
    f = [_fault("intermittent", p=0.5)]
    rows, task, _ = run_lockstep(f, ticks=64, seed=3)
    again, _, _ = run_lockstep(f, ticks=64, seed=3)
    other, _, _ = run_lockstep(f, ticks=64, seed=4)
    assert rows == again and rows != other
    frames = np.array([r[0] for r in rows])
    step = np.diff(np.r_[0, frames])
    assert set(step.tolist()) <= {0, 2}  # a pair goes out whole or not at all
    new = np.flatnonzero(step)
    assert 16 < len(new) < 48  # about half the pairs went out
    # a command that left carries its tick's counter, and the plant has it at once
    assert [rows[k][1] for k in new] == new.tolist()
    dropped = task.stats()["faults"]["frames_dropped"]
    status_lost = 2 * 64 - task.stats()["status_received"]
    assert dropped == 2 * (64 - len(new)) + status_lost and status_lost > 0


def test_delayed_commands_reach_the_plant_late_and_count_when_released():
    rows, task, _ = run_lockstep([_fault("delayed", start_s=1.0, latency_s=0.5)], ticks=32)
    frames = [r[0] for r in rows]
    applied = [r[1] for r in rows]
    assert frames[:8] == [2 * (k + 1) for k in range(8)] and applied[:8] == list(range(8))
    assert frames[8:12] == [16] * 4 and applied[8:12] == [7] * 4  # 0.5 s = 4 ticks held
    assert frames[12:] == [2 * (k - 3) for k in range(12, 32)]
    assert applied[12:] == [k - 4 for k in range(12, 32)]
    st = task.stats()
    # commands of ticks 8..31 and the stop pair; status of the steps read at ticks 8..31
    assert st["faults"]["frames_delayed"] == 2 * 25 + 2 * 24
    assert st["faults"]["frames_dropped"] == 0


def test_slow_keeps_one_transmission_in_factor():
    rows, task, _ = run_lockstep([_fault("slow", factor=4)], ticks=32)
    applied = [r[1] for r in rows]
    # transmission j (the command of tick j - 1) goes out when j % 4 == 0
    expect = [max((j for j in range(k + 1) if (j + 1) % 4 == 0), default=None)
              for k in range(32)]
    assert applied == expect and applied[:8] == [None, None, None, 3, 3, 3, 3, 7]
    assert [r[0] for r in rows] == [2 * ((k + 1) // 4) for k in range(32)]
    assert task.stats()["status_received"] == 2 * (31 // 4)  # 31 status pairs read


def test_garbage_in_counter_bytes_never_stalls_the_frame_count_barrier():
    """30 % of the frames get a bit flipped, both directions: flipped Counter bytes leave
    the shafts on different counters (the old counter-equality barrier had no answer) and
    show in the plant's gap/duplicate statistics; the frame count passes every tick, and
    the run is the same per seed."""
    f = [_fault("garbage", rate=0.3)]
    rows, task, node = run_lockstep(f, ticks=96, seed=5)
    again, _, node2 = run_lockstep(f, ticks=96, seed=5)
    assert rows == again and node.counters() == node2.counters()
    assert [r[0] for r in rows] == [2 * (k + 1) for k in range(96)]  # nothing lost
    st = task.stats()["faults"]
    assert st["frames_dropped"] == 0 and 0.2 < st["bits_flipped"] / (4 * 96) < 0.4
    c = node.counters()["commands"]
    assert sum(c[s]["lost"] + c[s]["duplicates"] for s in c) > 0  # the corruption shows
    assert c["port"]["received"] == c["stbd"]["received"] == 96
    assert any(r[1] is None for r in rows)  # shafts left on different counters


def test_garbage_flips_one_bit_per_frame_in_both_directions():
    from drivers.motor_can import MotorCodec
    from firmware_sim.tasks.motor import MotorOutputTask

    ch = f"test-motor-garbage-{id(object())}"
    task = MotorOutputTask(MAPS, can={"interface": "virtual", "channel": ch}, mode="lockstep",
                           status_timeout_s=1.0, can_faults=[_fault("garbage", rate=1.0)])
    node = can.Bus(interface="virtual", channel=ch)
    codec = MotorCodec()
    try:
        task.setup()
        out = task.iterate(Tick(0, 0.0, T, 0), {"n_cmd": Sample(5.0, 1, 0, 0.0, True)})
        got = [node.recv(1.0) for _ in range(2)]
        for m, shaft, v in zip(got, ("port", "stbd"), out["prop_voltage"], strict=True):
            clean = codec.encode_command(shaft, v, 0)
            flips = sum(bin(a ^ b).count("1") for a, b in zip(m.data, clean.data, strict=True))
            assert m.arbitration_id == clean.arbitration_id and flips == 1
        for shaft in ("port", "stbd"):
            node.send(codec.encode_status(shaft, 4.0, 2.0, 0, 0))
        out = task.iterate(Tick(1, T, T, 0), {"n_cmd": Sample(5.0, 2, 1, T, True)})
        assert task.stats()["faults"]["bits_flipped"] == 6  # 2 x 2 commands + 2 status
        assert task.stats()["status_arrived"] == 2
    finally:
        task.teardown()
        node.shutdown()


def test_bad_can_fault_specs_are_refused():
    from firmware_sim.tasks.motor import MotorOutputTask

    with pytest.raises(ValueError, match="not a CAN link fault"):
        MotorOutputTask(MAPS, can_faults=[{"kind": "off", "target": "dvl"}])
    with pytest.raises(ValueError, match="not a CAN link fault"):
        MotorOutputTask(MAPS, can_faults=[{"kind": "stuck", "target": "can"}])
