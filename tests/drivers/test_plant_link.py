"""drivers.plant_link: versioned JSON payloads, exact field sets, versions named on refusal."""

from __future__ import annotations

import json
import math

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
        "battery_v": 24.0, "leak": False,
    }


def test_round_trip_every_kind_is_json_with_envelope():
    samples = {
        "truth": _truth(),
        "step_request": {"step": 3, "command_frames": None},
        "step_reply": {"step": 3, "t": 0.375, "command_frames": 8, "command_seq": 7},
        "voltage": {"voltage_v": [1.0, -2.0], "seq": 4},
        "error": {"code": "step", "message": "x", "expected": 4, "got": 6},
        "hello": {"vehicle": "phoenix", "mode": "lockstep", "pid": 1, "control_period_s": 0.125,
                  "internal_dt_s": 0.0625, "step": 0, "t": 0.0, "can_channel": "a/b",
                  "scenario": "x", "seed": 1, "zid": "abc"},
    }
    assert set(samples) == set(wire.KINDS)
    for kind, fields in samples.items():
        payload = wire.encode(kind, fields)
        obj = json.loads(payload)
        assert (obj["schema"], obj["v"], obj["kind"]) == ("phoenix-hil", wire.WIRE_VERSION, kind)
        back = wire.decode(payload, kind)
        assert back.pop("kind") == kind
        assert back == fields


def test_other_version_refused_naming_both():
    payload = wire.encode("step_request", {"step": 1, "command_frames": None}, version=7)
    with pytest.raises(wire.WireVersionError, match=r"version 7.*version 2") as e:
        wire.decode(payload)
    assert e.value.peer_version == 7 and e.value.local_version == wire.WIRE_VERSION


def test_version_1_step_request_is_refused_by_version_and_its_field_by_name():
    """Version 2 replaced the 8-bit ``command_seq`` of a step request with the frame count
    ``command_frames``: a version-1 peer is refused for its version (not misread), and the
    old field under version 2 is an unknown field, named."""
    assert wire.WIRE_VERSION == 2
    v1 = json.dumps({"schema": "phoenix-hil", "v": 1, "kind": "step_request", "step": 1,
                     "command_seq": 0}).encode()
    with pytest.raises(wire.WireVersionError, match=r"version 1.*version 2"):
        wire.decode(v1)
    with pytest.raises(wire.WireError, match="step_request: missing field.*command_frames"):
        wire.decode(v1.replace(b'"v":1', b'"v":2').replace(b'"v": 1', b'"v": 2'))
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
    with pytest.raises(wire.WireError, match="expected a 'truth' message"):
        wire.decode(wire.encode("voltage", {"voltage_v": [0, 0], "seq": 1}), "truth")


def test_garbage_and_pickle_refused():
    import pickle

    with pytest.raises(wire.WireError, match="not phoenix-hil JSON"):
        wire.decode(pickle.dumps({"schema": "phoenix-hil", "v": 1}))
    with pytest.raises(wire.WireError, match="not a phoenix-hil message"):
        wire.decode(b'{"v": 1, "kind": "voltage"}')
