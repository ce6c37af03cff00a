"""Plant process over Zenoh: lockstep numbering, refusals, versions, motor link, truth."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import zenoh

from drivers import plant_link as wire
from drivers.can_zenoh import ZenohBus
from drivers.motor_can import MotorCommander
from drivers.zenoh_config import loopback_endpoint, open_session
from hil.plant_client import PlantClient, PlantUnreachable, StepError, instrument_truth
from plant import propulsion, vehicle
from plant.server import PlantCore, PlantServer, plant_keys
from plant.world import World, still_water_field

CURRENT = (-0.1, 0.0, 0.0)  # 0.1 m/s setting south, vehicle heading north


@pytest.fixture
def plant():
    """A lockstep plant served from a thread of this process; yields (server, endpoint)."""
    ep = loopback_endpoint()
    core = PlantCore(World(water=still_water_field(CURRENT)), 0.125, substeps=4)
    stop = threading.Event()
    server = PlantServer(core, mode="lockstep", listen=(ep,), barrier_timeout_s=1.0)
    with server:
        th = threading.Thread(target=server.serve, args=(stop,), daemon=True)
        th.start()
        try:
            yield server, ep
        finally:
            stop.set()
            th.join(10.0)
    assert not th.is_alive()


def test_lockstep_steps_are_numbered_and_match_the_model(plant):
    server, ep = plant
    with PlantClient(ep) as c:
        assert c.hello["mode"] == "lockstep" and c.hello["step"] == 0
        assert c.hello["control_period_s"] == 0.125 and c.hello["internal_dt_s"] == 0.03125
        feed = c.subscribe_truth()
        c.send_voltages([12.0, 12.0])
        deadline = time.monotonic() + 5
        while server._direct_voltage is None and time.monotonic() < deadline:
            time.sleep(0.01)
        for k in range(1, 9):
            r = c.step()
            assert (r["step"], r["t"]) == (k, pytest.approx(0.125 * k))
        msgs = [feed.get(5.0) for _ in range(8)]
    assert [m["step"] for m in msgs] == list(range(1, 9))
    # the same 8 periods integrated directly with plant.vehicle
    ref = np.zeros(5)
    for k in range(8):
        ref = vehicle.step(ref, [12.0, 12.0], 0.125 * k, 0.125,
                           lambda t: (CURRENT[0], 0.0), substeps=4)
    np.testing.assert_allclose(msgs[-1]["state"], ref, rtol=1e-12, atol=1e-12)
    last = msgs[-1]
    u_g = ref[vehicle.U_R] + CURRENT[0]
    assert last["u_f"] == pytest.approx(CURRENT[0])
    np.testing.assert_allclose(last["ground_velocity_body"], [u_g, 0, 0], atol=1e-12)
    np.testing.assert_allclose(last["water_velocity_body"], [-ref[vehicle.U_R], 0, 0],
                               atol=1e-12)
    it = instrument_truth(last)
    assert it.t == pytest.approx(1.0) and it.altitude_m == pytest.approx(35.0)


def test_duplicate_and_skipped_steps_are_refused(plant):
    server, ep = plant
    with PlantClient(ep) as c:
        c.step()
        c.step()
        with pytest.raises(StepError, match="duplicate step 2.*expects step 3") as e:
            c.step(2)
        assert (e.value.code, e.value.expected, e.value.got) == ("step", 3, 2)
        with pytest.raises(StepError, match=r"step 6 skips ahead.*expects step 3 \(steps 3..5"):
            c.step(6)
        assert c.info()["step"] == 2, "a refused step moved the plant"
        assert c.step()["step"] == 3
    assert [(x["expected"], x["got"]) for x in server.step_errors] == [(3, 2), (3, 6)]


def test_client_with_other_payload_version_is_refused_naming_versions(plant):
    _, ep = plant
    with PlantClient(ep, wire_version=1) as c:  # a runner speaking version 1
        with pytest.raises(StepError, match=r"version 1, this side speaks version 4") as e:
            c.step()
        assert e.value.code == "version"


def test_plant_with_other_payload_version_is_refused_naming_versions():
    """A fake 'plant' of version 99 (token + info queryable): the client refuses it."""
    ep = loopback_endpoint()
    keys = plant_keys("phoenix")
    hello = {"vehicle": "phoenix", "mode": "lockstep", "pid": 1, "control_period_s": 0.125,
             "internal_dt_s": 0.0625, "step": 0, "t": 0.0, "can_channel": keys.can_motor,
             "scenario": "station-keep", "seed": 1, "zid": "0"}
    with open_session(listen=[ep]) as s:
        q = s.declare_queryable(keys.info, lambda query: query.reply(
            keys.info, wire.encode("hello", hello, version=99)))
        tok = s.liveliness().declare_token(keys.alive)
        try:
            with pytest.raises(wire.WireVersionError, match="version 99.*version 4"):
                PlantClient(ep).open()
        finally:
            tok.undeclare()
            q.undeclare()


def test_unreachable_endpoint_fails_clearly_within_5s():
    ep = loopback_endpoint()  # nothing listens there
    t0 = time.monotonic()
    with pytest.raises(PlantUnreachable, match=f"no plant at {ep} within 3 s.*Unable to connect"):
        PlantClient(ep).open()
    assert time.monotonic() - t0 < 5.0


def test_motor_can_barrier_and_steady_speed(plant):
    """Voltage commands over CAN reach the propulsion model; the reported shaft speed
    settles at plant.propulsion's steady speed for each shaft."""
    server, ep = plant
    volts = [20.0, 20.0]
    with PlantClient(ep) as c, ZenohBus(server.keys.can_motor, connect=[ep]) as bus:
        cmd = MotorCommander(bus)
        # frames put before the plant's subscriber is known would be dropped: wait for it
        assert bus.wait_for_peers(5.0)
        status = []
        for k in range(40):  # 5 s = 25 motor time constants
            seq = cmd.send(volts)
            r = c.step(command_frames=2 * (k + 1))  # the pair sent so far
            assert r["command_seq"] == seq and r["command_frames"] == 2 * (k + 1)
        deadline = time.monotonic() + 5
        while len(status) < 2 and time.monotonic() < deadline:
            m = bus.recv(0.5)
            if m is None:
                continue
            st = cmd.on_message(m)
            if st is not None and st.counter == 39:
                status.append(st)
        # a command that never comes: the barrier times out with a clear error
        with pytest.raises(StepError, match="command frame 81 did not arrive.*80 command "
                                            "frames received") as e:
            c.step(command_frames=81)
        assert e.value.code == "timeout" and (e.value.expected, e.value.got) == (81, 80)
        # a negative count is no count: refused by name, the plant does not move
        with pytest.raises(StepError, match="command_frames: must be >= 0") as e:
            c.step(41, command_frames=-1)
        assert e.value.code == "schema" and server.core.step_count == 40
    assert {s.shaft for s in status} == {"port", "stbd"}
    for st in status:
        shaft = propulsion.PORT if st.shaft == "port" else propulsion.STARBOARD
        n_ss = float(propulsion.steady_shaft_speed(20.0, shaft))
        assert st.speed_rps == pytest.approx(n_ss, abs=2e-3)
        assert st.cmd_counter == seq
    assert server.motor.cmd_seq["port"].lost == 0


def test_step_overtaking_its_command_frames_waits_for_them_then_applies_them(plant):
    """A step request that reaches the plant before its CAN command frames is served as
    soon as they arrive (waiting in the queryable's thread, counted as such), with those
    frames applied; its reply, status frames and truth all come, in that step."""
    server, ep = plant
    with PlantClient(ep) as c, ZenohBus(server.keys.can_motor, connect=[ep]) as bus:
        cmd = MotorCommander(bus)
        feed = c.subscribe_truth()
        assert bus.wait_for_peers(5.0)
        seq = cmd.send([12.0, 12.0])
        assert c.step(command_frames=2)["command_seq"] == seq
        waited = server.steps_waited_for_frames
        late = threading.Timer(0.3, lambda: cmd.send([-8.0, 6.0]))
        t0 = time.monotonic()
        late.start()
        try:
            r = c.step(command_frames=4)  # sent now: the frames leave 0.3 s later
        finally:
            late.join()
        assert time.monotonic() - t0 >= 0.25  # it did wait for them ...
        assert r["command_frames"] == 4 and r["command_seq"] == (seq + 1) % 256
        assert server.steps_waited_for_frames == waited + 1  # ... and says so
        m = feed.get(5.0)
        while m is not None and m["step"] < 2:
            m = feed.get(5.0)
        assert m is not None and m["step"] == 2
        assert m["voltage_v"] == pytest.approx([-8.0, 6.0], abs=1e-9)
        status = {}
        deadline = time.monotonic() + 5
        while len(status) < 2 and time.monotonic() < deadline:
            frame = bus.recv(0.5)
            st = None if frame is None else cmd.on_message(frame)
            if st is not None and st.counter == 1:
                status[st.shaft] = st
        assert set(status) == {"port", "stbd"}
        assert all(st.cmd_counter == (seq + 1) % 256 for st in status.values())
    assert server.summary()["steps_served"] == 2


def test_plant_death_is_seen_by_the_client():
    ep = loopback_endpoint()
    core = PlantCore(World(), 0.125, 2)
    server = PlantServer(core, listen=(ep,))
    server.open()
    try:
        c = PlantClient(ep).open()
    except BaseException:
        server.close()
        raise
    try:
        server.close()
        assert c.wait_lost(2.0)
    finally:
        c.close()


def test_realtime_paces_to_the_wall_clock():
    ep = loopback_endpoint()
    core = PlantCore(World(), 0.125, 2)
    got = []
    with PlantServer(core, mode="realtime", listen=(ep,)) as server, \
            open_session(connect=[ep]) as s:
        sub = s.declare_subscriber(server.keys.truth,
                                   lambda smp: got.append((time.monotonic(), smp)))
        t0 = time.monotonic()
        server.serve(threading.Event(), duration_s=1.0)
        wall = time.monotonic() - t0
        sub.undeclare()
        with PlantClient(ep) as c:
            with pytest.raises(StepError, match="realtime"):
                c.step()
    assert core.step_count == 8
    assert 0.95 < wall < 1.5
    summary = server.summary()
    assert summary["ticks"] == 8 and summary["lateness_p99_ms"] < 100
    assert all(isinstance(x[1], zenoh.Sample) for x in got)


def test_physical_faults_act_on_schedule_and_show_in_truth_and_status():
    from hil.faults import parse_cli
    from plant.propulsion import ShaftFailure

    faults = (parse_cli("shaft_stopped:target=shaft_stbd,start_s=0.5", 0),
              parse_cli("leak:target=hull,start_s=0.25,duration_s=0.25", 1),
              parse_cli("adv_noise:target=adv", 2))  # not the plant's: ignored
    held = (0.0, 0.0, 0.0, 8.0, 8.0)
    core = PlantCore(World(faults=faults, initial_state=held), 0.125, substeps=4)
    ref = np.array(held)
    leaks, failed = [], []
    for k in range(16):
        core.advance([12.0, 12.0])
        stopped = 0.125 * k >= 0.5
        ref = vehicle.step(ref, [12.0, 12.0], 0.125 * k, 0.125,
                           failures=(ShaftFailure.NONE,
                                     ShaftFailure.STOPPED if stopped else ShaftFailure.NONE),
                           substeps=4)
        tr = core.truth()
        leaks.append(tr["leak"])
        failed.append(tr["shaft_failure"][1])
    np.testing.assert_allclose(core.state, ref, rtol=1e-12)
    assert core.state[vehicle.N_STBD] < 0.01 < core.state[vehicle.N_PORT]
    # truth k is at t = 0.125 (k + 1): the leak is on for 0.25 <= t < 0.5
    assert leaks[:4] == [False, True, True, False] and not any(leaks[4:])
    assert failed[:3] == ["none"] * 3 and set(failed[3:]) == {"stopped"}


def test_stopped_shaft_reported_on_can(plant):
    server, ep = plant
    from hil.faults import parse_cli

    server.core.world = World(water=still_water_field(CURRENT),
                              faults=(parse_cli("shaft_stopped:target=shaft_port", 0),))
    with PlantClient(ep) as c, ZenohBus(server.keys.can_motor, connect=[ep]) as bus:
        cmd = MotorCommander(bus)
        assert bus.wait_for_peers(5.0)
        cmd.send([10.0, 10.0])
        c.step(command_frames=2)
        got = {}
        deadline = time.monotonic() + 5
        while len(got) < 2 and time.monotonic() < deadline:
            m = bus.recv(0.5)
            st = cmd.on_message(m) if m is not None else None
            if st is not None:
                got[st.shaft] = st
    assert got["port"].fault == "stopped" and got["stbd"].fault == "none"
    assert got["port"].current_a == pytest.approx(10.0, abs=0.01)  # stall: V / R_a
