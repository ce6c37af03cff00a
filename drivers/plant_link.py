"""The versioned payload encoding of every plant <-> firmware/runner Zenoh message.

Encoding: one UTF-8 JSON object per Zenoh payload (RFC 8259; NaN and infinities are
refused, so every number on the wire is finite).  Every object carries an envelope::

    {"schema": "phoenix-hil", "v": 2, "kind": "<kind>", <fields of that kind>}

``v`` is :data:`WIRE_VERSION`.  A payload with another ``v`` is refused with
:class:`WireVersionError`, whose message names both versions ("peer speaks payload
version 1, this side speaks version 2"); the plant answers such a request with an
``error`` message of code ``version`` so the peer learns it too.  Within one version the
field set of each kind is exact: a missing or unknown field, or a value of the wrong type,
raises :class:`WireError` naming the kind and the field.  Any change of fields bumps the
version.  (Not pickle: a peer on another host or language can decode it, and decoding
cannot execute code.)

Kinds and fields (version 2; version 1 had ``command_seq``, an 8-bit CAN counter, in
``step_request`` where version 2 has ``command_frames``, and no ``command_frames`` in
``step_reply``).  Units SI unless the name says otherwise; frames: NED is
north-east-down about the seabed origin of the scenario; body is x forward (surge),
y starboard, z down; angles in degrees, heading true, nautical "to" direction of the bow.

``hello`` (plant -> anyone, reply of the ``info`` queryable)
    vehicle (str), mode (str: "realtime"|"lockstep"), pid (int), control_period_s (float,
    one lockstep step), internal_dt_s (float, integration step), step (int, steps done),
    t (float, s of simulated time), can_channel (str, key of the CAN-over-Zenoh channel),
    scenario (str, name of the scenario served), seed (int, its seed): a runner can refuse
    a plant that serves another scenario or seed; zid (str, the plant session's zenoh id,
    so a client sees the link to it close).
``step_request`` (runner -> plant, payload of a get on ``step``)
    step (int, the number this request asks for: plant's last step + 1),
    command_frames (int | null: the cumulative number of CAN command frames - MOTOR_CMD_*
    and THRUSTER_CMD - that left the execution side's CAN fault layer before this step; the
    plant waits until its CAN node has received at least that many, whatever their content,
    so a frame still in flight cannot slip past the step while a frame the link lost or a
    corrupted one never blocks it; null: no wait).
``step_reply`` (plant -> runner)
    step (int, the step just completed), t (float, s, sim time after it),
    command_frames (int: command frames the plant's CAN node had received when it stepped),
    command_seq (int | null: the counter of the motor command applied during the step, if
    both shafts' latest commands carry the same one; diagnostics only).
``truth`` (plant -> subscribers, published on ``truth`` every control period)
    t (float, s), step (int), state (float[5]: X m, u_r m/s, F m/s^2, n_port rev/s,
    n_stbd rev/s), voltage_v (float[2]: applied port/stbd shaft voltage, V),
    shaft_current_a (float[2], A), shaft_failure (str[2]: "none"|"stopped"|"freewheel"...),
    position_ned (float[3], m; down = depth), heading_deg, pitch_deg, roll_deg (float),
    u_f (float, m/s, water-particle velocity along the hull: the surge disturbance),
    water_particle_velocity_ned (float[3], m/s, waves + current at the vehicle),
    ground_velocity_body (float[3], m/s, vehicle over ground in body axes),
    water_velocity_body (float[3], m/s, the water relative to the vehicle in body axes:
    what the ADV sees), depth_m, altitude_m (above the seabed), temperature_c,
    salinity_ppt, battery_v (float), leak (bool).  The last eleven are exactly the fields
    of :class:`drivers.truth.InstrumentTruth`.
``voltage`` (any -> plant, on ``cmd/voltage``: shaft voltages without CAN, e.g. tests)
    voltage_v (float[2], V), seq (int).
``error`` (plant -> requester, as a query error reply)
    code (str: "version", "step", "schema", "timeout", "state"), message (str),
    expected (int | null), got (int | null).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

SCHEMA_NAME = "phoenix-hil"
WIRE_VERSION = 2
"""Payload version spoken by this build. Bump on any change of kinds or fields."""

ENVELOPE = ("schema", "v", "kind")

# type specs: "int", "float", "str", "bool", "<t>[n]" fixed-length list, "<t>?" nullable
KINDS: dict[str, dict[str, str]] = {
    "hello": {
        "vehicle": "str",
        "mode": "str",
        "pid": "int",
        "control_period_s": "float",
        "internal_dt_s": "float",
        "step": "int",
        "t": "float",
        "can_channel": "str",
        "scenario": "str",
        "seed": "int",
        "zid": "str",
    },
    "step_request": {"step": "int", "command_frames": "int?"},
    "step_reply": {"step": "int", "t": "float", "command_frames": "int", "command_seq": "int?"},
    "truth": {
        "t": "float",
        "step": "int",
        "state": "float[5]",
        "voltage_v": "float[2]",
        "shaft_current_a": "float[2]",
        "shaft_failure": "str[2]",
        "position_ned": "float[3]",
        "heading_deg": "float",
        "pitch_deg": "float",
        "roll_deg": "float",
        "u_f": "float",
        "water_particle_velocity_ned": "float[3]",
        "ground_velocity_body": "float[3]",
        "water_velocity_body": "float[3]",
        "depth_m": "float",
        "altitude_m": "float",
        "temperature_c": "float",
        "salinity_ppt": "float",
        "battery_v": "float",
        "leak": "bool",
    },
    "voltage": {"voltage_v": "float[2]", "seq": "int"},
    "error": {"code": "str", "message": "str", "expected": "int?", "got": "int?"},
}


class WireError(ValueError):
    """A payload that is not a valid message of the expected kind (names kind and field)."""


class WireVersionError(WireError):
    """A peer speaking another payload version; names both versions."""

    def __init__(self, peer_version: Any, local_version: int = WIRE_VERSION, where: str = ""):
        self.peer_version = peer_version
        self.local_version = local_version
        prefix = f"{where}: " if where else ""
        super().__init__(
            f"{prefix}peer speaks payload version {peer_version!r}, this side speaks "
            f"version {local_version} ({SCHEMA_NAME} wire schema); refusing the peer"
        )


def _check_scalar(base: str, value: Any, where: str) -> Any:
    if base == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise WireError(f"{where}: expected an integer, got {value!r}")
        return value
    if base == "float":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise WireError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise WireError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if base == "str":
        if not isinstance(value, str):
            raise WireError(f"{where}: expected a string, got {value!r}")
        return value
    if base == "bool":
        if not isinstance(value, bool):
            raise WireError(f"{where}: expected true/false, got {value!r}")
        return value
    raise AssertionError(f"bad type spec {base!r}")  # pragma: no cover - schema bug


def _check_value(spec: str, value: Any, where: str) -> Any:
    if spec.endswith("?"):
        return None if value is None else _check_value(spec[:-1], value, where)
    if spec.endswith("]"):
        base, n = spec[:-1].split("[")
        if hasattr(value, "tolist"):
            value = value.tolist()
        if not isinstance(value, list | tuple) or len(value) != int(n):
            raise WireError(f"{where}: expected a list of {n} values, got {value!r}")
        return [_check_scalar(base, v, f"{where}[{i}]") for i, v in enumerate(value)]
    if hasattr(value, "item") and not isinstance(value, list | tuple):
        value = value.item()  # numpy scalar
    return _check_scalar(spec, value, where)


def check(kind: str, fields: Mapping[str, Any]) -> dict[str, Any]:
    """Validate ``fields`` against the schema of ``kind``; return them as plain values."""
    if kind not in KINDS:
        raise WireError(f"unknown message kind {kind!r}; known: {', '.join(KINDS)}")
    spec = KINDS[kind]
    missing = [k for k in spec if k not in fields]
    unknown = [k for k in fields if k not in spec]
    if missing:
        raise WireError(f"{kind}: missing field(s) {', '.join(missing)}")
    if unknown:
        raise WireError(f"{kind}: unknown field(s) {', '.join(unknown)}")
    return {k: _check_value(t, fields[k], f"{kind}.{k}") for k, t in spec.items()}


def encode(kind: str, fields: Mapping[str, Any], *, version: int = WIRE_VERSION) -> bytes:
    """Encode one message of ``kind`` (fields checked first). ``version`` is for tests."""
    body = check(kind, fields)
    envelope = {"schema": SCHEMA_NAME, "v": version, "kind": kind}
    return json.dumps({**envelope, **body}, allow_nan=False, separators=(",", ":")).encode()


def decode(payload: bytes | bytearray | memoryview, kind: str | None = None) -> dict[str, Any]:
    """Decode and check one message; ``kind`` (if given) must match.

    Returns the fields plus ``"kind"``.  Raises :class:`WireVersionError` for another
    version and :class:`WireError` for anything else that is wrong.
    """
    try:
        obj = json.loads(bytes(payload))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise WireError(f"payload is not {SCHEMA_NAME} JSON: {exc}") from None
    if not isinstance(obj, dict) or obj.get("schema") != SCHEMA_NAME:
        raise WireError(f"payload is not a {SCHEMA_NAME} message (schema field missing or wrong)")
    if obj.get("v") != WIRE_VERSION:
        raise WireVersionError(obj.get("v"), where=f"{obj.get('kind', '?')} message")
    got = obj.get("kind")
    if kind is not None and got != kind:
        raise WireError(f"expected a {kind!r} message, got {got!r}")
    body = {k: v for k, v in obj.items() if k not in ENVELOPE}
    return {"kind": got, **check(str(got), body)}
