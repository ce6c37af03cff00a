"""drivers/motor.dbc + drivers.motor_can + plant.motor_node: layouts, counters, the node."""

from __future__ import annotations

import can
import cantools
import numpy as np
import pytest

from drivers.motor_can import DBC_PATH, MotorCodec, MotorCommander, SequenceCheck
from plant import propulsion
from plant.motor_node import MotorNode, armature_current


@pytest.fixture
def codec():
    return MotorCodec()


def test_dbc_ids_and_layouts():
    db = cantools.database.load_file(str(DBC_PATH))
    ids = {m.name: (m.frame_id, m.length) for m in db.messages}
    assert ids == {"MOTOR_CMD_PORT": (0x101, 4), "MOTOR_CMD_STBD": (0x102, 4),
                   "THRUSTER_CMD": (0x103, 6), "VTHRUSTER_CMD": (0x104, 6),
                   "FIN_CMD": (0x105, 8),
                   "MOTOR_STATUS_PORT": (0x181, 8), "MOTOR_STATUS_STBD": (0x182, 8)}
    cmd = db.get_message_by_name("MOTOR_CMD_PORT")
    # 12.5 V = 12500 mV little-endian int16, enable bit, counter 7 in byte 3
    assert cmd.encode({"Voltage": 12.5, "Enable": 1, "Counter": 7}) == bytes.fromhex("d4300107")
    st = db.get_message_by_name("MOTOR_STATUS_STBD")
    sig = {s.name: (s.start, s.length, s.is_signed, s.scale) for s in st.signals}
    assert sig["ShaftSpeed"] == (0, 16, True, 0.001)
    assert sig["Current"] == (16, 16, True, 0.01)
    assert sig["Counter"] == (40, 8, False, 1)


def test_command_and_status_round_trip(codec):
    for shaft in ("port", "stbd"):
        for v in (-24.0, -0.001, 0.0, 7.321, 24.0):
            m = codec.encode_command(shaft, v, counter=200, enable=True)
            c = codec.decode_command(m)
            assert (c.shaft, c.enable, c.counter) == (shaft, True, 200)
            assert c.voltage_v == pytest.approx(v, abs=5e-4)
            assert codec.decode_status(m) is None
        s = codec.decode_status(codec.encode_status(shaft, -9.876, 12.34, 5, 255, "freewheel"))
        assert (s.shaft, s.cmd_counter, s.counter, s.fault) == (shaft, 5, 255, "freewheel")
        assert s.speed_rps == pytest.approx(-9.876, abs=5e-4)
        assert s.current_a == pytest.approx(12.34, abs=5e-3)
    assert codec.decode_command(can.Message(arbitration_id=0x555, data=bytes(4))) is None


def test_out_of_range_is_refused_not_clipped(codec):
    with pytest.raises(Exception, match="Voltage"):
        codec.encode_command("port", 31.0, counter=0)
    with pytest.raises(ValueError, match="shaft"):
        codec.encode_command("bow", 1.0, counter=0)
    with pytest.raises(ValueError, match="fault"):
        codec.encode_status("port", 1.0, 1.0, 0, 0, "melted")


def test_sequence_check_counts_gaps_and_duplicates():
    seq = SequenceCheck()
    for c in (250, 251, 253, 253, 254, 0, 3):
        seq.update(c)
    assert seq.counters() == {"received": 7, "lost": 1 + 1 + 2, "duplicates": 1}


def test_motor_node_applies_commands_and_reports():
    """Commander -> node over an in-process python-can bus; node output vs plant.propulsion."""
    with can.Bus(interface="virtual", channel="m", receive_own_messages=False) as exec_bus, \
            can.Bus(interface="virtual", channel="m") as motor_bus:
        shafts = (propulsion.PORT, propulsion.STARBOARD)
        node = MotorNode(motor_bus, shafts)
        cmd = MotorCommander(exec_bus)
        seq = cmd.send([20.0, -12.0])
        assert node.poll(1.0) >= 1
        node.poll(0.2)
        assert node.has_received(2) and node.last_command_counter() == seq
        np.testing.assert_allclose(node.voltages(), [20.0, -12.0], atol=1e-3)
        n_ss = [float(propulsion.steady_shaft_speed(v, s))
                for v, s in zip([20.0, -12.0], shafts, strict=True)]
        amps = node.report(n_ss)
        for _ in range(2):
            st = cmd.on_message(exec_bus.recv(1.0))
            i = ("port", "stbd").index(st.shaft)
            assert st.speed_rps == pytest.approx(n_ss[i], abs=1e-3)
            assert st.current_a == pytest.approx(amps[i], abs=0.01)
            assert st.cmd_counter == seq
        # current of the DC motor: (V - n/K)/R, positive driving ahead, zero unloaded
        assert amps[0] > 0 > amps[1]
        assert float(armature_current(10.0, 10.0 * shafts[0].gain_rps_per_volt,
                                      shafts[0])) == pytest.approx(0.0)
        # a disabled command coasts (0 V)
        exec_bus.send(MotorCodec().encode_command("port", 15.0, counter=seq + 1, enable=False))
        node.poll(1.0)
        assert node.voltages()[0] == 0.0


def test_checked_encoding_gives_strict_cantools_bytes_and_refuses_nan(codec):
    """MotorCodec checks the DBC ranges itself and encodes unchecked: the bytes of every
    frame must be cantools' strict encoding's, and NaN (which cantools' range check lets
    through) is refused naming the signal."""
    import numpy as np

    rng = np.random.default_rng(4)
    for m in codec.db.messages:
        for _ in range(300):
            vals = {g.name: (int(rng.integers(g.minimum, g.maximum + 1))
                             if g.conversion.scale == 1 and g.conversion.offset == 0
                             else float(rng.uniform(g.minimum, g.maximum)))
                    for g in m.signals}
            assert codec._encode(m, vals) == m.encode(vals, strict=True)
    with pytest.raises(ValueError, match="MOTOR_CMD_PORT.*Voltage"):
        codec.encode_command("port", float("nan"), counter=0)
    with pytest.raises(ValueError, match="Counter"):
        codec.encode_command("stbd", 1.0, counter=256)
