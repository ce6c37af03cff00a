"""THRUSTER_CMD (drivers/motor.dbc 0x103): bit layout by hand, round trip, strict ranges,
and the codec ignoring foreign frames."""

from __future__ import annotations

import can
import cantools
import pytest

from drivers.motor_can import DBC_PATH, THRUSTERS, MotorCodec, ThrusterCommand


@pytest.fixture
def codec():
    return MotorCodec()


def test_layout_bytes_by_hand() -> None:
    msg = cantools.database.load_file(str(DBC_PATH)).get_message_by_name("THRUSTER_CMD")
    sig = {s.name: (s.start, s.length, s.is_signed, s.scale, s.byte_order)
           for s in msg.signals}
    assert sig == {"BowVoltage": (0, 16, True, 0.001, "little_endian"),
                   "SternVoltage": (16, 16, True, 0.001, "little_endian"),
                   "Enable": (32, 1, False, 1, "little_endian"),
                   "Counter": (40, 8, False, 1, "little_endian")}
    # 1.5 V = 1500 mV = 0x05dc, -2.25 V = -2250 mV = 0xf736 (int16 LE), enable, counter 7
    assert msg.encode({"BowVoltage": 1.5, "SternVoltage": -2.25, "Enable": 1, "Counter": 7}
                      ) == bytes.fromhex("dc0536f70107")


def test_round_trip_and_id(codec) -> None:
    assert THRUSTERS == ("bow", "stern")
    for volts, counter, enable in (((24.0, -24.0), 0, True), ((-0.001, 13.337), 255, False)):
        m = codec.encode_thruster(volts, counter, enable)
        assert m.arbitration_id == codec.thruster_id == 0x103 and not m.is_extended_id
        got = codec.decode_thruster(m)
        assert got == ThrusterCommand(volts, enable, counter)
    # the motor decoders do not take it, and it does not take theirs
    m = codec.encode_thruster((1.0, 1.0), 3)
    assert codec.decode_command(m) is None and codec.decode_status(m) is None
    assert codec.decode_thruster(codec.encode_command("port", 1.0, 3)) is None
    assert codec.decode_thruster(can.Message(arbitration_id=0x103, is_extended_id=True,
                                             data=m.data)) is None


@pytest.mark.parametrize("volts,counter,name", [((31.0, 0.0), 0, "BowVoltage"),
                                                ((0.0, -30.5), 0, "SternVoltage"),
                                                ((0.0, 0.0), 256, "Counter")])
def test_out_of_range_is_refused_not_clipped(codec, volts, counter, name) -> None:
    with pytest.raises(ValueError, match=name):
        codec.encode_thruster(volts, counter)


def test_wrong_length_names_it(codec) -> None:
    with pytest.raises(ValueError, match=r"\[bow, stern\]"):
        codec.encode_thruster([1.0, 2.0, 3.0], 0)
