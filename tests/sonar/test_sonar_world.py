"""The sonar as an instrument of the world: reflectors placed in the scenario
(``[[world.targets]]``), the emulator on its serial line measuring them from the vehicle's
pose in the truth, the bridge's optional device, and the scenario's validation."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from drivers.host_sonar import SonarHost
from drivers.sonar import SonarDecoder, SonarEmulator
from drivers.truth import InstrumentTruth, Reflector
from firmware_sim.sonar import SweepAssembler, find_targets
from hil.cli import main
from hil.device_bridge import make_devices
from hil.firmware_params import device_settings
from hil.scenario import from_dict, load
from hil.world import world_from_scenario, world_targets

POSE = (100.0, -40.0, 6.0)
HEADING = 30.0
PLACED = [(108.0, -35.0), (94.0, -30.0), (99.0, -52.0)]


def _truth(t: float) -> InstrumentTruth:
    return InstrumentTruth(t=t, position_ned=POSE, heading_deg=HEADING, depth_m=POSE[2])


def _stream(emu: SonarEmulator, t1: float, period: float = 0.125) -> list[tuple[float, bytes]]:
    out = []
    for k in range(1, int(round(t1 / period)) + 1):
        emu.set_truth(_truth(k * period))
        out.append((k * period, emu.poll(k * period)))
    return out


def test_the_emulator_measures_the_worlds_reflectors_from_the_truths_pose():
    emu = SonarEmulator({"targets": [[n, e, POSE[2], 0.3, 0.5] for n, e in PLACED],
                         "step_deg": 1.8}, np.random.default_rng(4))
    chunks = _stream(emu, 7.0)
    period = emu.ping_period_s()
    assert period == pytest.approx(2 * 20.0 / 1500.0 + 0.005)  # 31.7 ms at 20 m
    pings = SonarDecoder().feed(b"".join(c for _, c in chunks))
    # every ping due by the tick is on the line (several per 0.125 s tick), none dropped;
    # the schedule starts at the first poll with a truth (0.125 s)
    assert len(pings) == int((7.0 - 0.125) / period) and len({len(c) for _, c in chunks}) > 1
    assert [p.counter for p in pings] == list(range(len(pings)))
    asm = SweepAssembler()
    turns = [x for x in (asm.add(p) for p in pings) if x is not None]
    assert len(turns) == 1 and asm.partial == 0  # 200 pings from the bow
    b, img, r = turns[0]
    res = find_targets(b, img, r, POSE[:2], HEADING)
    assert len(res.targets) == 3
    bin_m = 20.0 / 128
    for n, e in PLACED:
        t = min(res.targets, key=lambda x: math.hypot(x.north_m - n, x.east_m - e))
        dn, de = n - POSE[0], e - POSE[1]
        assert abs(t.range_m - math.hypot(dn, de)) <= bin_m
        assert abs((t.bearing_true_deg - math.degrees(math.atan2(de, dn)) + 180) % 360
                   - 180) <= 1.8


def test_a_reflector_off_the_vertical_beam_is_not_seen():
    """24 deg vertical beam: 8 m below the head at 8 m range (45 deg down) gives nothing."""
    emu = SonarEmulator({"targets": [[108.0, -40.0, POSE[2] + 8.0, 0.3, 1.0],
                                     [92.0, -40.0, POSE[2] - 0.5, 0.3, 1.0]],
                         "step_deg": 3.6, "speck_rate": 0.0}, np.random.default_rng(5))
    pings = SonarDecoder().feed(b"".join(c for _, c in _stream(emu, 4.0)))
    turn = next(x for x in map(SweepAssembler().add, pings) if x is not None)
    res = find_targets(*turn, POSE[:2], HEADING)
    assert [round(t.north_m) for t in res.targets] == [92]


def test_commands_on_the_line_and_the_host_driver():
    emu = SonarEmulator({}, np.random.default_rng(0))
    emu.set_truth(_truth(0.0))
    assert emu.receive(b"RANGE 8\r", 0.0) == b"\r\nOK\r\n" and emu.head.nbins == 64
    assert emu.receive(b"STEP 2\r", 0.0).startswith(b"\r\nERR step")
    assert emu.receive(b"RANGE 500\r", 0.0).startswith(b"\r\nERR range")
    assert emu.receive(b"STOP\r", 0.0) == b"\r\nOK\r\n" and emu.poll(1.0) == b""
    emu.bearing_units = 999
    assert emu.receive(b"GO\r", 1.0) == b"\r\nOK\r\n"
    p = SonarDecoder().feed(emu.poll(1.0 + emu.ping_period_s()))
    assert len(p) == 1 and p[0].bearing_deg == 0.0 and p[0].nbins == 64 and p[0].range_m == 8
    # the host finds the answer behind binary frames (the head streams while it listens)
    assert re.search(SonarHost.ok_pattern, emu.poll(1.1) + emu.receive(b"STOP\r", 1.1))
    assert re.search(SonarHost.err_pattern, b"\x01@S\x90" + emu.receive(b"STEP 7\r", 1.1))
    with pytest.raises(ValueError, match=r"targets\[0\]: reflectivity"):
        SonarEmulator({"targets": [[1, 2, 3, 0.3, 2.0]]}, np.random.default_rng(0))


def test_sweep_assembler_drops_a_turn_cut_short():
    emu = SonarEmulator({"step_deg": 3.6}, np.random.default_rng(1))
    pings = SonarDecoder().feed(b"".join(c for _, c in _stream(emu, 7.0)))
    assert len(pings) > 200
    del pings[30]  # a frame lost on the line in the first turn
    asm = SweepAssembler()
    done = [x for x in map(asm.add, pings) if x is not None]
    assert asm.partial == 1 and len(done) == (len(pings) - 99) // 100


SCENARIO = {"sea": {"kind": "none", "water_depth_m": 20.0},
            "vehicle": {"depth_m": 6.0, "north_m": 100.0, "east_m": -40.0},
            "devices": {"sonar": {"enabled": True}},
            "world": {"targets": [{"north_m": 108.0, "east_m": -35.0},
                                  {"north_m": 94.0, "east_m": -30.0, "depth_m": 9.0,
                                   "radius_m": 0.5, "reflectivity": 0.9}]}}


def test_targets_are_objects_of_the_plants_world_and_the_sonars():
    s = from_dict(SCENARIO)
    refl = world_targets(s)
    assert refl == (Reflector(108.0, -35.0, 6.0, 0.3, 0.5), Reflector(94.0, -30.0, 9.0, 0.5, 0.9))
    assert world_from_scenario(s).targets == refl  # the plant process's world
    assert device_settings(s)["sonar"]["targets"] == [r.as_list() for r in refl]


def test_the_sonar_is_off_by_default_and_changes_no_other_device():
    s = load("station-keep")
    assert not s.devices.sonar.enabled and "sonar" not in device_settings(s)
    plain = make_devices({}, 7)
    with_sonar = make_devices({"sonar": {}}, 7)
    assert list(plain) == ["dvl", "adv", "tcm2", "depth", "leak", "battery"]
    assert list(with_sonar) == [*plain, "sonar"]
    for n in plain:  # the same noise generators as without the sonar
        assert plain[n].rng.integers(1 << 62) == with_sonar[n].rng.integers(1 << 62)


@pytest.mark.parametrize("table,msg", [
    ("[[world.targets]]\nnorth_m = 1.0\nradius_m = 0.0\n", "world.targets[0].radius_m"),
    ("[[world.targets]]\nnorth_m = 1.0\n[[world.targets]]\nreflectivity = 1.5\n",
     "world.targets[1].reflectivity"),
    ("[[world.targets]]\ndepth_m = 45.0\n", "world.targets[0].depth_m"),
    ("[[world.targets]]\nradius = 1.0\n", "world.targets[0]: unknown field(s) radius"),
    ("[world]\ntargets = 3\n", "world.targets: expected a list of tables"),
    ("[devices.sonar]\nenabled = true\nstep_deg = 2.0\n", "devices.sonar.step_deg"),
    ("[devices.sonar]\nrange_m = 0.5\n", "devices.sonar.range_m"),
])
def test_bad_target_or_sonar_config_exits_2_naming_the_field(tmp_path, capsys, table, msg):
    p = tmp_path / "bad.toml"
    p.write_text('name = "bad"\n' + table)
    with pytest.raises(SystemExit) as exc:
        main(["run", str(p), "--lockstep", "--out", str(tmp_path / "out")])
    assert exc.value.code == 2 and msg in capsys.readouterr().err
    assert not (tmp_path / "out" / "pids.json").exists()  # nothing was started


def test_the_firmware_task_configures_the_head_and_publishes_centroids_north_east():
    """The sonar task (realtime mode) on a pty to the emulator paced at 115200 baud: the
    host driver's set-up dialogue (STOP, RANGE 10, STEP 3.6, GO) while the head streams,
    turns assembled from the decoded pings, clusters referred to the pose from the bus
    (origin + nav_x along the station axis, compass heading)."""
    import time

    from drivers.pty import DeviceRunner, PtyPort
    from firmware_sim.bus import Sample
    from firmware_sim.task import Tick
    from firmware_sim.tasks.sonar import SonarTask

    placed = [(POSE[0] + 6.0, POSE[1] + 2.0), (POSE[0] - 3.0, POSE[1] - 5.0)]
    emu = SonarEmulator({"targets": [[n, e, POSE[2], 0.3, 0.6] for n, e in placed]},
                        np.random.default_rng(8))
    port = PtyPort()
    runner = DeviceRunner(emu, port, truth=_truth).start()
    x, a = 2.0, math.radians(30.0)  # the vehicle 2 m along its axis (heading 30) from the origin
    origin = (POSE[0] - x * math.cos(a), POSE[1] - x * math.sin(a))
    task = SonarTask(port.path, range_m=10.0, step_deg=3.6, origin_ne=origin,
                     axis_heading_deg=30.0, mode="realtime")
    inputs = {"nav_x": Sample(x, 1, 0, 0.0, True),
              "compass_heading_deg": Sample(HEADING, 1, 0, 0.0, True)}
    outs = []
    try:
        task.setup()
        for k in range(48):  # 6 s: 100 pings of 18.3 ms a turn
            time.sleep(0.125)
            outs.append(task.iterate(Tick(k, k * 0.125, 0.125, 0), inputs))
    finally:
        task.teardown()
        runner.stop()
        port.close()
    assert emu.head.range_m == 10.0 and emu.head.nbins == 64 and emu.head.step_deg == 3.6
    turns = [o for o in outs if "sonar_targets_ne" in o]
    assert len(turns) >= 1 and sum(o["sonar_raw_n"] for o in outs) > 0
    last = turns[-1]
    assert last["sonar_n_targets"] == 2 and last["sonar_rejected_small"] >= 0
    assert np.allclose(last["sonar_pose"], (*POSE[:2], HEADING))
    found = last["sonar_targets_ne"]
    assert np.all(np.isnan(found[2:]))
    for n, e in placed:
        assert min(math.hypot(f[0] - n, f[1] - e) for f in found[:2]) <= 10.0 / 64 + 0.05
