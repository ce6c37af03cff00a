"""drivers.plant_link: versioned binary payloads at documented offsets, exact layouts, versions
named on refusal."""

from __future__ import annotations

import json
import math
import re
import struct

import pytest

from drivers import plant_link as wire


def _truth():
    return {
        "t": 1.5, "step": 12, "state": [0.1, -0.1, 0.02, 3.0, 3.1], "voltage_v": [10.0, 11.0],
        "shaft_current_a": [1.0, 1.2], "shaft_failure": ["none", "stopped"],
        "position_ned": [0.1, 0.0, 10.0], "heading_deg": 0.0, "pitch_deg": 0.0,
        "roll_deg": 0.0, "u_f": -0.1, "water_particle_velocity_ned": [-0.1, 0.0, 0.01],
        "ground_velocity_body": [-0.2, 0.0, 0.0], "water_velocity_body": [0.1, 0.0, 0.01],
        "depth_m": 10.0, "altitude_m": 35.0, "temperature_c": 14.0, "salinity_ppt": 33.5,
        "battery_v": 24.0, "leak": False, "rates_body": [0.01, -0.02, 0.03],
    }


SAMPLES = {
    "truth": _truth(),
    "step_request": {"step": 3, "command_frames": None},
    "step_reply": {"step": 3, "t": 0.375, "command_frames": 8, "command_seq": 7},
    "voltage": {"voltage_v": [1.0, -2.0], "seq": 4},
    "error": {"code": "step", "message": "x \u00b0", "expected": 4, "got": None},
    "hello": {"vehicle": "phoenix", "mode": "lockstep", "pid": 1, "control_period_s": 0.125,
              "internal_dt_s": 0.0625, "step": 0, "t": 0.0, "can_channel": "a/b",
              "scenario": "x", "seed": 1, "zid": "abc"},
}


def test_round_trip_every_kind_is_binary_with_envelope():
    assert set(SAMPLES) == set(wire.KINDS)
    for kind, fields in SAMPLES.items():
        payload = wire.encode(kind, fields)
        assert payload[:4] == b"PH" + bytes([wire.WIRE_VERSION, wire.KIND_CODES[kind]])
        back = wire.decode(payload, kind)
        assert back.pop("kind") == kind
        assert back == fields


def test_truth_is_packed_at_the_documented_offsets():
    """The truth message read with plain ``struct`` at the docstring's offsets (what a C or
    other-language peer does): 285 bytes of numbers, then the two failure strings."""
    payload = wire.encode("truth", _truth())
    assert len(payload) == 285 + (2 + 4) + (2 + 7)
    assert struct.unpack_from("<d", payload, 4) == (1.5,)
    assert struct.unpack_from("<q", payload, 12) == (12,)
    assert struct.unpack_from("<5d", payload, 20) == (0.1, -0.1, 0.02, 3.0, 3.1)
    assert struct.unpack_from("<3d", payload, 196) == (0.1, 0.0, 0.01)
    assert struct.unpack_from("<d", payload, 252) == (24.0,)
    assert payload[260] == 0  # leak false
    assert struct.unpack_from("<3d", payload, 261) == (0.01, -0.02, 0.03)
    assert payload[285:] == b"\x04\x00none\x07\x00stopped"


def test_docstring_tables_match_the_layout():
    """Every numeric field's offset in the module docstring is the one the code packs at
    (the table is the language-neutral specification)."""
    doc = wire.__doc__
    for kind in wire.KINDS:
        section = doc.split(f"``{kind}`` (code {wire.KIND_CODES[kind]};", 1)[1]
        section = section.split("\n``", 1)[0]
        table = {m.group(3): int(m.group(1)) for m in re.finditer(
            r"^\s+(\d+)\s+(\S+)\s+(\w+)", section, re.M)
            if not m.group(2).startswith("str")}
        assert table == wire.offsets(kind), kind
        size = re.search(r"\((\d+) bytes\)", section)
        if size:  # kinds without strings state their size
            assert int(size.group(1)) == len(wire.encode(kind, SAMPLES[kind])), kind


def test_a_hand_packed_step_request_decodes():
    """A peer that packs with struct alone (no phoenix-hil code) is understood."""
    raw = struct.pack("<2sBBqBq", b"PH", wire.WIRE_VERSION, 2, 41, 1, 96)
    assert wire.decode(raw, "step_request") == {"kind": "step_request", "step": 41,
                                                "command_frames": 96}
    raw = struct.pack("<2sBBqBq", b"PH", wire.WIRE_VERSION, 2, 41, 0, 0)
    assert wire.decode(raw)["command_frames"] is None


def test_other_version_refused_naming_both():
    payload = wire.encode("step_request", {"step": 1, "command_frames": None}, version=7)
    with pytest.raises(wire.WireVersionError, match=r"version 7.*version 4") as e:
        wire.decode(payload)
    assert e.value.peer_version == 7 and e.value.local_version == wire.WIRE_VERSION


def test_json_of_versions_1_and_2_is_refused_by_version():
    """The JSON payloads of the older versions (v1 had the 8-bit ``command_seq`` in a step
    request, v2 the frame count ``command_frames``) are refused for their version, named,
    not misread as binary."""
    assert wire.WIRE_VERSION == 4
    v1 = json.dumps({"schema": "phoenix-hil", "v": 1, "kind": "step_request", "step": 1,
                     "command_seq": 0}).encode()
    with pytest.raises(wire.WireVersionError, match=r"version 1.*version 4"):
        wire.decode(v1)
    v2 = json.dumps({"schema": "phoenix-hil", "v": 2, "kind": "step_request", "step": 1,
                     "command_frames": None}).encode()
    with pytest.raises(wire.WireVersionError, match=r"step_request message: peer speaks "
                                                    r"payload version 2.*version 4"):
        wire.decode(v2)
    with pytest.raises(wire.WireError, match=r"step_request\.command_frames.*integer"):
        wire.encode("step_request", {"step": 1, "command_frames": 2.5})
    with pytest.raises(wire.WireError, match="step_reply: missing field.*command_frames"):
        wire.encode("step_reply", {"step": 1, "t": 0.125, "command_seq": None})


def test_field_errors_name_kind_and_field():
    t = _truth()
    t.pop("leak")
    with pytest.raises(wire.WireError, match="truth: missing field.*leak"):
        wire.encode("truth", t)
    with pytest.raises(wire.WireError, match="unknown field.*extra"):
        wire.encode("voltage", {"voltage_v": [0, 0], "seq": 1, "extra": 1})
    with pytest.raises(wire.WireError, match=r"voltage\.voltage_v"):
        wire.encode("voltage", {"voltage_v": [0.0], "seq": 1})
    with pytest.raises(wire.WireError, match=r"truth\.state\[2\].*finite"):
        wire.encode("truth", {**_truth(), "state": [0, 0, math.nan, 0, 0]})
    with pytest.raises(wire.WireError, match=r"step_request\.step.*integer"):
        wire.encode("step_request", {"step": True, "command_frames": None})
    with pytest.raises(wire.WireError, match=r"step_request\.step.*int64"):
        wire.encode("step_request", {"step": 2 ** 63, "command_frames": None})
    with pytest.raises(wire.WireError, match="expected a 'truth' message"):
        wire.decode(wire.encode("voltage", {"voltage_v": [0, 0], "seq": 1}), "truth")


def test_corrupt_payloads_refused_naming_the_field():
    good = wire.encode("truth", _truth())
    nan = bytearray(good)
    nan[20:28] = struct.pack("<d", math.nan)
    with pytest.raises(wire.WireError, match=r"truth\.state: expected finite"):
        wire.decode(bytes(nan))
    # a scalar float, and the one float of a kind (each checked in decode's single pass)
    reply = {"step": 1, "t": 0.125, "command_frames": 2, "command_seq": 1}
    for kind, fields, name in (("truth", _truth(), "heading_deg"), ("step_reply", reply, "t")):
        raw = bytearray(wire.encode(kind, fields))
        at = wire.offsets(kind)[name]
        raw[at:at + 8] = struct.pack("<d", math.inf)
        with pytest.raises(wire.WireError, match=rf"{kind}\.{name}: expected finite"):
            wire.decode(bytes(raw))
    bad_bool = bytearray(good)
    bad_bool[260] = 7
    with pytest.raises(wire.WireError, match=r"truth\.leak: boolean byte"):
        wire.decode(bytes(bad_bool))
    with pytest.raises(wire.WireError, match="truth: payload of 100 bytes"):
        wire.decode(good[:100])
    with pytest.raises(wire.WireError, match=r"truth\.shaft_failure: string of 7 bytes runs"):
        wire.decode(good[:-1])
    with pytest.raises(wire.WireError, match="truth: 1 trailing bytes"):
        wire.decode(good + b"\0")
    flag = bytearray(wire.encode("step_request", {"step": 1, "command_frames": 3}))
    flag[12] = 2
    with pytest.raises(wire.WireError, match=r"step_request\.command_frames: present flag"):
        wire.decode(bytes(flag))
    with pytest.raises(wire.WireError, match="unknown message kind code 99"):
        wire.decode(b"PH" + bytes([wire.WIRE_VERSION, 99]))


def test_garbage_and_pickle_refused():
    import pickle

    with pytest.raises(wire.WireError, match="not a phoenix-hil message"):
        wire.decode(pickle.dumps({"schema": "phoenix-hil", "v": 1}))
    with pytest.raises(wire.WireError, match="not a phoenix-hil message"):
        wire.decode(b'{"v": 1, "kind": "voltage"}')
    with pytest.raises(wire.WireError, match="not a phoenix-hil message"):
        wire.decode(b"PH")
