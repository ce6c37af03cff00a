"""The versioned binary payload encoding of every plant <-> firmware/runner Zenoh message.

This module sits in drivers/, below both the plant process (plant/server.py) and the
firmware/HIL side (hil/plant_client.py, hil/device_bridge.py): the plant and the firmware
meet only through these bytes.

Encoding (version 4): little-endian, packed (no padding), one message per Zenoh payload,
language-neutral (a C ``struct`` or Python ``struct`` reads it from the table below; not
pickle: decoding cannot execute code).  Every payload starts with a 4-byte envelope::

    offset 0  2 bytes  magic b"PH" (0x50 0x48)
    offset 2  uint8    v     payload version, :data:`WIRE_VERSION`
    offset 3  uint8    kind  message kind code (:data:`KIND_CODES`)

and the fields of that kind follow in the order of the table, each of one of these types:

=========  ======================================================================
type       bytes
=========  ======================================================================
``int``    int64 (8)
``float``  float64 IEEE 754 (8); NaN and infinities are refused both ways
``bool``   uint8 (1): 0 false, 1 true (anything else refused)
``int?``   uint8 present flag (0/1) + int64 (9; the int64 is 0 when absent, null)
``str``    uint16 length n + n bytes of UTF-8 (2 + n)
``T[n]``   n values of T in a row (no count on the wire: n is fixed by the version)
=========  ======================================================================

Strings come last in every kind, so the numeric fields sit at the fixed offsets of the
table (counted from the start of the payload, envelope included).  A payload with another
``v`` is refused with :class:`WireVersionError`, whose message names both versions
("peer speaks payload version 2, this side speaks version 3"); so is the JSON of a
version-1/2 peer (recognised by its ``{"schema": "phoenix-hil", "v": ...}``), and the
plant answers such a request with an ``error`` message of code ``version`` so the peer
learns it too.  Within one version the layout of each kind is exact: a payload that is
too short or too long, a value of the wrong type or out of range raises
:class:`WireError` naming the kind and the field.  Any change of fields bumps the
version (v1: JSON with the 8-bit ``command_seq`` in ``step_request``; v2: JSON with
``command_frames``; v3: this binary layout of the v2 fields; v4: ``truth`` gains
``rates_body``, the 6-DOF vehicle's body rates).

Units SI unless the name says otherwise; frames: NED is north-east-down about the seabed
origin of the scenario; body is x forward (surge), y starboard, z down; angles in degrees,
heading true, nautical "to" direction of the bow.

``hello`` (code 1; plant -> anyone, reply of the ``info`` queryable)::

    offset  type      field
         4  int       pid              plant process id
        12  float     control_period_s one lockstep step, s
        20  float     internal_dt_s    integration step, s
        28  int       step             steps done
        36  float     t                s of simulated time
        44  int       seed             seed of the scenario served
        52  str       vehicle
         +  str       mode             "realtime" | "lockstep"
         +  str       can_channel      key of the CAN-over-Zenoh channel
         +  str       scenario         name of the scenario served (a runner can refuse a
                                       plant that serves another scenario or seed)
         +  str       zid              the plant session's zenoh id (a client sees the
                                       link to it close)

``step_request`` (code 2; runner -> plant, payload of a get on ``step``)::

    offset  type      field
         4  int       step             the number asked for: the plant's last step + 1
        12  int?      command_frames   cumulative CAN command frames (MOTOR_CMD_* and
                                       THRUSTER_CMD) that left the execution side's CAN
                                       fault layer before this step; the plant waits until
                                       its CAN node has received at least that many,
                                       whatever their content (a frame in flight cannot slip
                                       past the step, a lost or corrupted one never blocks
                                       it); null: no wait
      (21 bytes)

``step_reply`` (code 3; plant -> runner)::

    offset  type      field
         4  int       step             the step just completed (the frame counter: a lost
                                       or doubled step is visible)
        12  float     t                s, sim time after it
        20  int       command_frames   command frames the plant's CAN node had received
        28  int?      command_seq      counter of the motor command applied during the step
                                       if both shafts' latest commands carry the same one
                                       (diagnostics only)
      (37 bytes)

``truth`` (code 4; plant -> subscribers, on ``truth`` every control period)::

    offset  type      field
         4  float     t                s
        12  int       step
        20  float[5]  state            X m, u_r m/s, F m/s^2, n_port rev/s, n_stbd rev/s
        60  float[2]  voltage_v        applied port/stbd shaft voltage, V
        76  float[2]  shaft_current_a  A
        92  float[3]  position_ned     m; down = depth
       116  float     heading_deg
       124  float     pitch_deg
       132  float     roll_deg
       140  float     u_f              m/s, water-particle velocity along the hull (the
                                       surge disturbance)
       148  float[3]  water_particle_velocity_ned  m/s, waves + current at the vehicle
       172  float[3]  ground_velocity_body         m/s, vehicle over ground, body axes
       196  float[3]  water_velocity_body          m/s, the water relative to the vehicle
                                                   in body axes (what the ADV sees)
       220  float     depth_m
       228  float     altitude_m       above the seabed
       236  float     temperature_c
       244  float     salinity_ppt
       252  float     battery_v
       260  bool      leak
       261  float[3]  rates_body       rad/s, p, q, r (roll, pitch, yaw rate, body axes;
                                       zero where the vehicle model has no such motion)
       285  str[2]    shaft_failure    "none" | "stopped" | "freewheel" ... per shaft

  With the surge model, ``state`` is its [X, u_r, F, n_port, n_stbd]; with the 6-DOF
  model (plant.sixdof) the same quantities of the 6-DOF state: X the displacement along
  the scenario's station axis, u_r the surge speed through the water, F = F_port + F_stbd;
  position, attitude, body velocities and rates are the 6-DOF vehicle's own.
  heading/pitch/roll, the three velocity/altitude/depth fields, temperature_c,
  salinity_ppt, battery_v and leak are exactly the fields of
  :class:`drivers.truth.InstrumentTruth`.

``voltage`` (code 5; any -> plant, on ``cmd/voltage``: shaft voltages without CAN)::

    offset  type      field
         4  float[2]  voltage_v        V
        20  int       seq
      (28 bytes)

``error`` (code 6; plant -> requester, as a query error reply)::

    offset  type      field
         4  int?      expected
        13  int?      got
        22  str       code             "version" | "step" | "schema" | "timeout" | "state"
         +  str       message
"""

from __future__ import annotations

import json
import math
import operator
import struct
from collections.abc import Mapping
from typing import Any

SCHEMA_NAME = "phoenix-hil"
WIRE_VERSION = 4
"""Payload version spoken by this build. Bump on any change of kinds, fields or layout."""

MAGIC = b"PH"
_ENVELOPE = struct.Struct("<2sBB")

# type specs: "int", "float", "str", "bool", "<t>[n]" fixed-length list, "int?" nullable;
# the order is the order on the wire (strings last: the numbers sit at fixed offsets)
KINDS: dict[str, dict[str, str]] = {
    "hello": {
        "pid": "int",
        "control_period_s": "float",
        "internal_dt_s": "float",
        "step": "int",
        "t": "float",
        "seed": "int",
        "vehicle": "str",
        "mode": "str",
        "can_channel": "str",
        "scenario": "str",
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
        "rates_body": "float[3]",
        "shaft_failure": "str[2]",
    },
    "voltage": {"voltage_v": "float[2]", "seq": "int"},
    "error": {"expected": "int?", "got": "int?", "code": "str", "message": "str"},
}

KIND_CODES: dict[str, int] = {k: i for i, k in enumerate(KINDS, start=1)}
"""The ``kind`` byte of the envelope of each message kind."""
_KIND_OF_CODE = {c: k for k, c in KIND_CODES.items()}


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


_FLOAT_TYPES = (float, int)


def _check_scalar(base: str, value: Any, where: str) -> Any:
    """``value`` as a plain value of type ``base``; WireError naming ``where`` otherwise."""
    t = type(value)
    if base == "float" and t in _FLOAT_TYPES and math.isfinite(value):  # the common case
        return float(value)
    if hasattr(value, "item") and not isinstance(value, list | tuple):
        value = value.item()  # numpy scalar
    if base == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise WireError(f"{where}: expected an integer, got {value!r}")
        if not -(2 ** 63) <= value < 2 ** 63:
            raise WireError(f"{where}: {value} does not fit an int64")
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
        if len(value.encode()) > 0xFFFF:
            raise WireError(f"{where}: string of {len(value.encode())} bytes (max 65535)")
        return value
    if base == "bool":
        if not isinstance(value, bool):
            raise WireError(f"{where}: expected true/false, got {value!r}")
        return value
    raise AssertionError(f"bad type spec {base!r}")  # pragma: no cover - schema bug


def _parse_spec(spec: str) -> tuple[str, int | None, bool]:
    """``"float[3]"`` -> ("float", 3, False); ``"int?"`` -> ("int", None, True)."""
    nullable = spec.endswith("?")
    spec = spec[:-1] if nullable else spec
    if spec.endswith("]"):
        base, n = spec[:-1].split("[")
        return base, int(n), nullable
    return spec, None, nullable


def _check_value(parsed: tuple[str, int | None, bool], value: Any, where: str) -> Any:
    base, n, nullable = parsed
    if nullable and value is None:
        return None
    if n is not None:
        if hasattr(value, "tolist"):
            value = value.tolist()
        if not isinstance(value, list | tuple) or len(value) != n:
            raise WireError(f"{where}: expected a list of {n} values, got {value!r}")
        if base == "float" and all(type(v) is float and math.isfinite(v) for v in value):
            return list(value)  # the common case, without a message per element
        return [_check_scalar(base, v, f"{where}[{i}]") for i, v in enumerate(value)]
    return _check_scalar(base, value, where)


_PARSED = {kind: [(name, _parse_spec(t), f"{kind}.{name}") for name, t in spec.items()]
           for kind, spec in KINDS.items()}
"""Per kind: (field, parsed type spec, name for messages), parsed once."""


def check(kind: str, fields: Mapping[str, Any]) -> dict[str, Any]:
    """Validate ``fields`` against the schema of ``kind``; return them as plain values."""
    parsed = _PARSED.get(kind)
    if parsed is None:
        raise WireError(f"unknown message kind {kind!r}; known: {', '.join(KINDS)}")
    if len(fields) != len(parsed) or any(name not in fields for name, _, _ in parsed):
        spec = KINDS[kind]
        missing = [k for k in spec if k not in fields]
        unknown = [k for k in fields if k not in spec]
        if missing:
            raise WireError(f"{kind}: missing field(s) {', '.join(missing)}")
        raise WireError(f"{kind}: unknown field(s) {', '.join(unknown)}")
    return {name: _check_value(p, fields[name], where) for name, p, where in parsed}


def _split(spec: str) -> tuple[str, int | None]:
    """``"float[3]"`` -> ("float", 3); ``"int?"`` -> ("int?", None)."""
    if spec.endswith("]"):
        base, n = spec[:-1].split("[")
        return base, int(n)
    return spec, None


_CODE = {"int": "q", "float": "d", "bool": "B", "int?": "Bq"}


class _Layout:
    """The packed layout of one kind: the numeric fields as one ``struct.Struct`` right
    after the envelope, then the strings (uint16 length + UTF-8) in order."""

    def __init__(self, kind: str, spec: Mapping[str, str]) -> None:
        self.kind = kind
        self.numbers: list[tuple[str, str, int | None]] = []
        self.strings: list[tuple[str, int | None]] = []
        fmt = "<"
        for name, t in spec.items():
            base, n = _split(t)
            if base == "str":
                self.strings.append((name, n))
                continue
            assert not self.strings, f"{kind}.{name}: numbers before strings"
            self.numbers.append((name, base, n))
            fmt += _CODE[base] * (n or 1)
        self.struct = struct.Struct(fmt)
        self.offsets: dict[str, int] = {}
        off = _ENVELOPE.size
        for name, base, n in self.numbers:
            self.offsets[name] = off
            off += struct.calcsize("<" + _CODE[base]) * (n or 1)
        # unpack's plan: (name, base, n, first index in the flat tuple), and the indices of
        # every float, checked in one pass
        self._plan: list[tuple[str, str, int | None, int]] = []
        floats: list[int] = []
        i = 0
        for name, base, n in self.numbers:
            self._plan.append((name, base, n, i))
            width = 2 if base == "int?" else n or 1
            if base == "float":
                floats += range(i, i + width)
            i += width
        self._floats = None if not floats else operator.itemgetter(*floats) \
            if len(floats) > 1 else (lambda flat, j=floats[0]: (flat[j],))

    def pack(self, body: Mapping[str, Any], head: bytes) -> bytes:
        flat: list[Any] = []
        for name, base, n in self.numbers:
            v = body[name]
            if base == "int?":
                flat += (0, 0) if v is None else (1, v)
            elif n is None:
                flat.append(v)
            else:
                flat += v
        parts = [head, self.struct.pack(*flat)]
        for name, n in self.strings:
            for text in ([body[name]] if n is None else body[name]):
                raw = text.encode()
                parts += [len(raw).to_bytes(2, "little"), raw]
        return b"".join(parts)

    def unpack(self, buf: bytes) -> dict[str, Any]:
        kind, size = self.kind, len(buf)
        off = _ENVELOPE.size
        if size < off + self.struct.size:
            raise WireError(f"{kind}: payload of {size} bytes, the numeric fields alone need "
                            f"{off + self.struct.size}")
        flat = self.struct.unpack_from(buf, off)
        off += self.struct.size
        finite = self._floats is None or all(map(math.isfinite, self._floats(flat)))
        out: dict[str, Any] = {}
        for name, base, n, i in self._plan:
            if base == "int?":
                flag, v = flat[i], flat[i + 1]
                if flag not in (0, 1):
                    raise WireError(f"{kind}.{name}: present flag {flag} is neither 0 nor 1")
                out[name] = v if flag else None
                continue
            if n is None:
                v = flat[i]
                if base == "float" and not finite and not math.isfinite(v):
                    raise WireError(f"{kind}.{name}: expected finite numbers, got {[v]!r}")
                if base == "bool":
                    if v not in (0, 1):
                        raise WireError(f"{kind}.{name}: boolean byte {[v]!r} is neither 0 "
                                        f"nor 1")
                    v = bool(v)
                out[name] = v
                continue
            vals = list(flat[i:i + n])
            if base == "float" and not finite and not all(map(math.isfinite, vals)):
                raise WireError(f"{kind}.{name}: expected finite numbers, got {vals!r}")
            if base == "bool":
                if any(v not in (0, 1) for v in vals):
                    raise WireError(f"{kind}.{name}: boolean byte {vals!r} is neither 0 nor 1")
                vals = [bool(v) for v in vals]
            out[name] = vals
        for name, n in self.strings:
            texts = []
            for _ in range(n or 1):
                if off + 2 > size:
                    raise WireError(f"{kind}.{name}: payload ends at byte {size} before the "
                                    f"string's length")
                length = int.from_bytes(buf[off:off + 2], "little")
                off += 2
                if off + length > size:
                    raise WireError(f"{kind}.{name}: string of {length} bytes runs past the "
                                    f"payload's end ({size} bytes)")
                try:
                    texts.append(buf[off:off + length].decode())
                except UnicodeDecodeError as exc:
                    raise WireError(f"{kind}.{name}: not UTF-8: {exc}") from None
                off += length
            out[name] = texts[0] if n is None else texts
        if off != size:
            raise WireError(f"{kind}: {size - off} trailing bytes after the last field")
        return out


_LAYOUTS = {k: _Layout(k, spec) for k, spec in KINDS.items()}


def offsets(kind: str) -> dict[str, int]:
    """Byte offset of each numeric field of ``kind`` in its payload (envelope included)."""
    return dict(_LAYOUTS[kind].offsets)


def encode(kind: str, fields: Mapping[str, Any], *, version: int = WIRE_VERSION) -> bytes:
    """Encode one message of ``kind`` (fields checked first). ``version`` is for tests."""
    body = check(kind, fields)
    return _LAYOUTS[kind].pack(body, _ENVELOPE.pack(MAGIC, version, KIND_CODES[kind]))


def _refuse_json(raw: bytes) -> None:
    """A JSON payload of a version-1/2 peer: refused by its version (or as garbage)."""
    try:
        obj = json.loads(raw)
    except (UnicodeDecodeError, ValueError):
        obj = None
    if isinstance(obj, dict) and obj.get("schema") == SCHEMA_NAME:
        raise WireVersionError(obj.get("v"), where=f"{obj.get('kind', '?')} message")
    raise WireError(f"payload is not a {SCHEMA_NAME} message (neither the {MAGIC!r} "
                    f"envelope nor the JSON of an older version)")


def decode(payload: bytes | bytearray | memoryview, kind: str | None = None) -> dict[str, Any]:
    """Decode and check one message; ``kind`` (if given) must match.

    Returns the fields plus ``"kind"``.  Raises :class:`WireVersionError` for another
    version and :class:`WireError` for anything else that is wrong.
    """
    raw = bytes(payload)
    if raw[:1] == b"{":
        _refuse_json(raw)
    if len(raw) < _ENVELOPE.size or raw[:2] != MAGIC:
        raise WireError(f"payload is not a {SCHEMA_NAME} message (no {MAGIC!r} envelope: "
                        f"{raw[:8]!r}...)")
    _, version, code = _ENVELOPE.unpack_from(raw)
    got = _KIND_OF_CODE.get(code)
    if version != WIRE_VERSION:
        raise WireVersionError(version, where=f"{got or '?'} message")
    if got is None:
        raise WireError(f"unknown message kind code {code}; known: "
                        + ", ".join(f"{c} {k}" for k, c in KIND_CODES.items()))
    if kind is not None and got != kind:
        raise WireError(f"expected a {kind!r} message, got {got!r}")
    return {"kind": got, **_LAYOUTS[got].unpack(raw)}
