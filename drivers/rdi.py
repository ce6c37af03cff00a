"""Pieces shared by the RDI WorkHorse output formats (PD0, PD4/PD5, PD6) and the emulator.

Quantisation helpers that refuse out-of-range values (nothing silently clips), the RDI byte
checksum, coordinate-frame codes and the Janus beam geometry.

Frames (RDI conventions, WorkHorse manuals):

* beam: radial velocity along each of the 4 beams, positive toward the transducer;
* instrument: X, Y, Z of the transducer head (Z up for a down-looking unit); Phoenix's head
  is taken as mounted with Y forward and X starboard, so with heading alignment EA = 0 the
  instrument frame equals the ship frame;
* ship: X starboard ("transverse"), Y forward ("longitudinal"), Z up ("normal");
* earth: X east, Y north, Z up.

Sign conventions: PD0 reports the BOTTOM's velocity relative to the instrument (the bottom
seems to move: a vehicle going forward at 1 m/s reads Y = -1 m/s); PD4, PD5 and PD6 report
the INSTRUMENT's velocity over the bottom (Y = +1 m/s). The same measurement yields both by
negation (see :func:`drivers.pd0.from_measurement` and :func:`drivers.pd4.from_measurement`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from drivers.codec import byte_sum

BAD_VELOCITY = -32768  #: int16 marker of a bad velocity (mm/s fields)

#: EX coordinate-transform codes (bits 4-3 of the EX byte)
FRAME_BEAM, FRAME_INSTRUMENT, FRAME_SHIP, FRAME_EARTH = 0, 1, 2, 3
FRAME_NAMES = {FRAME_BEAM: "beam", FRAME_INSTRUMENT: "instrument", FRAME_SHIP: "ship",
               FRAME_EARTH: "earth"}

BEAM_ANGLE_DEG = 30.0  #: WHN-1200 Janus beam angle from vertical


def checksum(data: bytes | bytearray | memoryview) -> int:
    """RDI checksum: sum of the bytes mod 65536."""
    return byte_sum(data) & 0xFFFF


def quantise(value: float, quantum: float, lo: int, hi: int, name: str) -> int:
    """round(value / quantum) as an int in [lo, hi]; ValueError naming ``name`` otherwise."""
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    n = round(value / quantum)
    if not lo <= n <= hi:
        raise ValueError(f"{name} = {value} out of the field's range "
                         f"[{lo * quantum:g}, {hi * quantum:g}]")
    return n


def quantise_velocity(value: float, name: str, quantum: float = 1e-3) -> int:
    """m/s -> int16 mm/s; NaN -> the bad marker -32768."""
    if math.isnan(value):
        return BAD_VELOCITY
    return quantise(value, quantum, -32767, 32767, name)


def velocity_from_raw(raw: int, quantum: float = 1e-3) -> float:
    """int16 mm/s -> m/s; the bad marker -> NaN."""
    return math.nan if raw == BAD_VELOCITY else raw * quantum


def quantise_range_cm(value: float, name: str, hi: int = 0xFFFF) -> int:
    """m -> cm (unsigned); NaN (no bottom) -> 0, the 'bad' range."""
    if math.isnan(value):
        return 0
    n = quantise(value, 0.01, 0, hi, name)
    if n == 0:
        raise ValueError(f"{name} = {value} m rounds to 0 cm, which means 'bad' on the wire")
    return n


def range_from_cm(raw: int) -> float:
    """cm -> m; 0 (bad) -> NaN."""
    return math.nan if raw == 0 else raw * 0.01


def check_len(values: Sequence[object], n: int, name: str) -> None:
    if len(values) != n:
        raise ValueError(f"{name} must have {n} values, got {len(values)}")


def janus_matrix(beam_angle_deg: float = BEAM_ANGLE_DEG) -> np.ndarray:
    """4x4 beam -> instrument (X, Y, Z, error) matrix of a 4-beam Janus head (RDI's
    transformation: a = 1/(2 sin), b = 1/(4 cos), d = a / sqrt(2); X = a (b1 - b2),
    Y = a (b4 - b3), Z = b (b1 + b2 + b3 + b4), error = d (b1 + b2 - b3 - b4)).
    Beam velocities positive toward the transducer; geometry of :func:`beam_unit_vectors`.
    """
    th = math.radians(beam_angle_deg)
    a = 1.0 / (2.0 * math.sin(th))
    b = 1.0 / (4.0 * math.cos(th))
    d = a / math.sqrt(2.0)
    return np.array([[a, -a, 0.0, 0.0],
                     [0.0, 0.0, -a, a],
                     [b, b, b, b],
                     [d, d, -d, -d]])


def beam_unit_vectors(beam_angle_deg: float = BEAM_ANGLE_DEG) -> np.ndarray:
    """(4, 3) unit vectors of the beams in the instrument frame, pointing away from the
    transducer toward the bottom, consistent with :func:`janus_matrix`: for a velocity V of
    the bottom relative to the instrument, beam i reads b_i = -V . e_i and
    ``janus_matrix() @ b`` returns (V, 0)."""
    s, c = math.sin(math.radians(beam_angle_deg)), math.cos(math.radians(beam_angle_deg))
    return np.array([[-s, 0.0, -c], [s, 0.0, -c], [0.0, s, -c], [0.0, -s, -c]])


def ship_to_earth(heading_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """3x3 rotation of a ship-frame vector (starboard, forward, up) into (east, north, up).

    Heading clockwise from north, pitch bow up positive, roll starboard down positive.
    """
    h, p, r = (math.radians(x) for x in (heading_deg, pitch_deg, roll_deg))
    ch, sh, cp, sp, cr, sr = math.cos(h), math.sin(h), math.cos(p), math.sin(p), \
        math.cos(r), math.sin(r)
    # body axes (stbd, fwd, up) expressed in ENU: R = Rz(-h) Rx(p) Ry(r)
    rz = np.array([[ch, sh, 0.0], [-sh, ch, 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    ry = np.array([[cr, 0.0, sr], [0.0, 1.0, 0.0], [-sr, 0.0, cr]])
    return rz @ rx @ ry


def alignment(ea_deg: float) -> np.ndarray:
    """3x3 rotation of an instrument-frame vector into the ship frame for a heading
    alignment EA (deg, instrument forward axis rotated clockwise from the ship's)."""
    a = math.radians(ea_deg)
    ca, sa = math.cos(a), math.sin(a)
    return np.array([[ca, sa, 0.0], [-sa, ca, 0.0], [0.0, 0.0, 1.0]])


def body_to_ship(v_body: Sequence[float]) -> np.ndarray:
    """Vehicle body (forward, starboard, down) -> RDI ship (starboard, forward, up)."""
    return np.array([v_body[1], v_body[0], -v_body[2]], dtype=float)
