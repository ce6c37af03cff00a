"""drivers.can_zenoh: python-can over Zenoh - order, no self-echo, Notifier, entry point."""

from __future__ import annotations

import struct
import subprocess
import sys
import textwrap
import time

import can
import pytest

from drivers import can_zenoh
from drivers.zenoh_config import loopback_endpoint

CHANNEL = "test/can/bus"


def _link(sender: can.BusABC, receiver: can.BusABC, timeout: float = 5.0) -> None:
    """Send probe frames until one arrives (zenoh drops frames for not-yet-known subscribers)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        sender.send(can.Message(arbitration_id=0x7FF, data=b"probe", is_extended_id=False))
        msg = receiver.recv(0.1)
        if msg is not None and msg.arbitration_id == 0x7FF:
            while receiver.recv(0.05) is not None:  # drain further probes
                pass
            return
    raise AssertionError("buses did not link within the timeout")


@pytest.fixture
def pair():
    ep = loopback_endpoint()
    a = can_zenoh.ZenohBus(CHANNEL, listen=[ep])
    b = can.Bus(interface="zenoh", channel=CHANNEL, connect=ep)  # through the entry point
    try:
        _link(a, b)
        _link(b, a)
        yield a, b
    finally:
        a.shutdown()
        b.shutdown()


def test_entry_point_registered():
    assert "zenoh" in can.interfaces.VALID_INTERFACES
    assert can.interfaces.BACKENDS["zenoh"] == ("drivers.can_zenoh", "ZenohBus")


def test_frame_layout_and_round_trip():
    msg = can.Message(arbitration_id=0x1ABCDE, is_extended_id=True, data=b"\x01\x02\x03",
                      timestamp=12.5)
    raw = can_zenoh.encode_frame(msg)
    assert raw[:4] == bytes([1, 0b1, 3, 0])
    assert struct.unpack_from("<I", raw, 4)[0] == 0x1ABCDE
    assert struct.unpack_from("<d", raw, 8)[0] == 12.5
    assert raw[16:] == b"\x01\x02\x03"
    back = can_zenoh.decode_frame(raw)
    assert back.equals(msg, timestamp_delta=None)
    with pytest.raises(ValueError, match="frame version 9, this side speaks version 1"):
        can_zenoh.decode_frame(bytes([9]) + raw[1:])
    with pytest.raises(ValueError, match="8-byte limit"):
        can_zenoh.encode_frame(can.Message(arbitration_id=1, data=bytes(9), check=False))


def test_ordered_no_self_echo_and_filters(pair):
    a, b = pair
    for i in range(200):
        a.send(can.Message(arbitration_id=0x100, data=struct.pack("<I", i), is_extended_id=False))
    got = [b.recv(5.0) for _ in range(200)]
    assert [struct.unpack("<I", m.data)[0] for m in got] == list(range(200))
    assert a.recv(0.2) is None, "a node heard its own frames"
    b.set_filters([{"can_id": 0x200, "can_mask": 0x7FF}])
    a.send(can.Message(arbitration_id=0x100, data=b"x", is_extended_id=False))
    a.send(can.Message(arbitration_id=0x200, data=b"y", is_extended_id=False))
    m = b.recv(5.0)
    assert m.arbitration_id == 0x200 and bytes(m.data) == b"y"


def test_receive_own_messages_option():
    ep = loopback_endpoint()
    with can_zenoh.ZenohBus(CHANNEL, listen=[ep], receive_own_messages=True) as bus:
        bus.send(can.Message(arbitration_id=5, data=b"me", is_extended_id=False))
        m = bus.recv(2.0)
        assert m is not None and bytes(m.data) == b"me"


def test_notifier_and_send_periodic(pair):
    a, b = pair
    reader = can.BufferedReader()
    notifier = can.Notifier(b, [reader])
    try:
        task = a.send_periodic(can.Message(arbitration_id=0x42, data=b"\x00",
                                           is_extended_id=False), period=0.01)
        frames = []
        deadline = time.monotonic() + 10.0
        while len(frames) < 10 and time.monotonic() < deadline:
            m = reader.get_message(0.5)
            if m is not None:
                frames.append(m)
        task.stop()
    finally:
        notifier.stop()
    assert len(frames) >= 10 and all(m.arbitration_id == 0x42 for m in frames)


def test_other_frame_version_refused_naming_versions(pair):
    a, b = pair
    a._pub.put(bytes([2, 0, 0, 0]) + bytes(12))
    with pytest.raises(can.CanOperationError, match="version 2, this side speaks version 1"):
        b.recv(5.0)
    assert b.counters()["frames_rejected"] == 1


def test_bad_channel_and_unusable_endpoint():
    with pytest.raises(ValueError, match="channel"):
        can_zenoh.ZenohBus("bad//key")
    ep = loopback_endpoint()
    with can_zenoh.ZenohBus(CHANNEL, listen=[ep]):
        with pytest.raises(can.CanInitializationError, match="Address already in use"):
            can_zenoh.ZenohBus(CHANNEL, listen=[ep])


def test_bus_from_config_defaults_to_zenoh_and_swaps_by_configuration():
    with can_zenoh.bus_from_config({"channel": CHANNEL, "listen": [loopback_endpoint()]}) as bus:
        assert isinstance(bus, can_zenoh.ZenohBus)
    # another python-can interface by configuration alone (socketcan on the vehicle;
    # `virtual` here, as vcan is not available on this machine)
    with can_zenoh.bus_from_config({"interface": "virtual", "channel": "cfg"}) as a, \
            can_zenoh.bus_from_config({"interface": "virtual", "channel": "cfg"}) as b:
        assert not isinstance(a, can_zenoh.ZenohBus)
        a.send(can.Message(arbitration_id=0x101, data=b"\x01", is_extended_id=False))
        assert b.recv(2.0).arbitration_id == 0x101


ECHO = textwrap.dedent("""
    import sys, can
    bus = can.Bus(interface="zenoh", channel=sys.argv[1], connect=sys.argv[2])
    try:
        print("ready", flush=True)
        while True:
            m = bus.recv(10.0)
            if m is None:
                break
            if m.arbitration_id == 0x7FF:
                bus.send(can.Message(arbitration_id=0x7FF, data=b"probe", is_extended_id=False))
                continue
            if bytes(m.data) == b"stop":
                break
            bus.send(can.Message(arbitration_id=m.arbitration_id + 1, data=m.data,
                                 is_extended_id=False))
    finally:
        bus.shutdown()
""")


def test_two_processes_in_order_round_trip():
    ep = loopback_endpoint()
    with can_zenoh.ZenohBus(CHANNEL, listen=[ep]) as bus:
        child = subprocess.Popen([sys.executable, "-c", ECHO, CHANNEL, ep],
                                 stdout=subprocess.PIPE, text=True)
        try:
            assert child.stdout.readline().strip() == "ready"
            _link(bus, bus, timeout=10.0)  # probes come back from the echo node
            n = 300
            rtt = []
            for i in range(n):  # ping-pong: RTT
                t0 = time.perf_counter()
                bus.send(can.Message(arbitration_id=0x100, data=struct.pack("<I", i),
                                     is_extended_id=False))
                m = bus.recv(5.0)
                rtt.append(time.perf_counter() - t0)
                assert m.arbitration_id == 0x101 and struct.unpack("<I", m.data)[0] == i
            for i in range(n):  # burst: order kept both ways
                bus.send(can.Message(arbitration_id=0x200, data=struct.pack("<I", i),
                                     is_extended_id=False))
            back = [bus.recv(5.0) for _ in range(n)]
            assert [struct.unpack("<I", m.data)[0] for m in back] == list(range(n))
            assert all(m.arbitration_id == 0x201 for m in back)
            bus.send(can.Message(arbitration_id=0x300, data=b"stop", is_extended_id=False))
            assert child.wait(10.0) == 0
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
    rtt.sort()
    print(f"CAN-over-zenoh RTT between processes: median {1e3 * rtt[n // 2]:.3f} ms, "
          f"p99 {1e3 * rtt[int(0.99 * n)]:.3f} ms")


def test_shutdown_closes_own_session_only():
    ep = loopback_endpoint()
    from drivers.zenoh_config import open_session

    s = open_session(listen=[ep])
    try:
        bus = can_zenoh.ZenohBus(CHANNEL, session=s)
        bus.shutdown()
        assert not s.is_closed()
        with pytest.raises(can.CanOperationError, match="shut down"):
            bus.send(can.Message(arbitration_id=1))
    finally:
        s.close()
