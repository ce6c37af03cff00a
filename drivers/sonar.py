"""An ST725-like mechanically scanning sonar: its serial framing (sans-IO codec) and a head
emulator that returns intensities from point targets.

The Tritech ST725 on Phoenix (phoenix-facts sec. 8): 725 kHz, beam 2.5 deg (horizontal)
x 24 deg, 128 range bins (64 for ranges <= 10 m), e.g. 20 m range in ~15 cm bins,
mechanical steps of 0.9, 1.8 or 3.6 deg; returns above 10 count as high. Bearings are
counted, as on Tritech heads, in 1/16 gradian units (6400 per turn: 0.9 deg = 16 units).

Frame layout of one ping (this project's documented framing, "ST725-like", little-endian):

    offset size field
    0      2    sync b"@S" (0x40 0x53)
    2      2    total frame length L = 16 + nbins bytes (uint16)
    4      1    message type 0x02 (head data)
    5      1    nbins (64 or 128)
    6      2    bearing, 1/16 gradian units, 0..6399, clockwise from the bow (uint16)
    8      2    range setting, decimetres (uint16)
    10     2    step size, 1/16 gradian units (16, 32, 64) (uint16)
    12     2    ping counter (uint16, wraps)
    14     n    nbins intensity bytes, bin i centred at (i + 0.5) range / nbins
    14+n   2    checksum: sum of bytes 4 .. 13+n, mod 65536 (uint16)

:class:`SonarDecoder` (a :class:`drivers.codec.BinaryFrameDecoder`) resynchronises on the
sync word after garbage and rejects frames with a bad checksum, type or bin count.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from drivers.codec import BinaryFrameDecoder, FrameError, byte_sum

SYNC = b"@S"
MSG_HEAD_DATA = 0x02
UNITS_PER_TURN = 6400
STEPS_DEG = {0.9: 16, 1.8: 32, 3.6: 64}
BEAM_WIDTH_DEG = 2.5
_HEAD = struct.Struct("<2sHBBHHHH")


@dataclass(frozen=True)
class Ping:
    """One decoded ping: bearing [deg, clockwise from the bow], range setting [m], step
    [deg], counter, intensities (nbins,) uint8."""

    bearing_deg: float
    range_m: float
    step_deg: float
    counter: int
    intensity: np.ndarray

    @property
    def nbins(self) -> int:
        return int(self.intensity.size)

    @property
    def bin_m(self) -> float:
        return self.range_m / self.nbins


def encode_ping(bearing_units: int, range_dm: int, step_units: int, counter: int,
                intensity: np.ndarray) -> bytes:
    """One frame (module docstring) from raw fields."""
    data = np.asarray(intensity, dtype=np.uint8).tobytes()
    if len(data) not in (64, 128):
        raise ValueError(f"intensity: need 64 or 128 bins, got {len(data)}")
    head = _HEAD.pack(SYNC, 16 + len(data), MSG_HEAD_DATA, len(data),
                      bearing_units % UNITS_PER_TURN, range_dm, step_units, counter & 0xFFFF)
    body = head[4:] + data
    return head[:4] + body + struct.pack("<H", byte_sum(body) & 0xFFFF)


class SonarDecoder(BinaryFrameDecoder[Ping]):
    """Stream decoder of sonar head-data frames (bytes in, :class:`Ping` out)."""

    sync = SYNC
    header_len = 6

    def frame_length(self, header: bytes | bytearray) -> int | None:
        length = int.from_bytes(header[2:4], "little")
        return length if length in (16 + 64, 16 + 128) and header[5] + 16 == length else None

    def parse(self, frame: bytes) -> Ping:
        _, length, mtype, nb, bearing, rng_dm, step, counter = _HEAD.unpack_from(frame)
        if mtype != MSG_HEAD_DATA:
            raise FrameError(f"message type 0x{mtype:02x}")
        body = frame[4:-2]
        if byte_sum(body) & 0xFFFF != int.from_bytes(frame[-2:], "little"):
            raise FrameError("checksum")
        if bearing >= UNITS_PER_TURN or rng_dm == 0:
            raise FrameError("bearing or range out of range")
        return Ping(bearing * 360.0 / UNITS_PER_TURN, rng_dm / 10.0, step * 360.0 / UNITS_PER_TURN,
                    counter, np.frombuffer(frame[14:14 + nb], dtype=np.uint8).copy())


@dataclass(frozen=True)
class Target:
    """A reflector at (north, east) [m], echo strength 0-255 at the beam axis, radius [m]."""

    north_m: float
    east_m: float
    strength: float = 120.0
    radius_m: float = 0.3


class SonarHead:
    """The emulated head on a vehicle at (north, east) [m] with heading [deg true].

    ``range_m`` (<= 10 m uses 64 bins unless ``nbins`` says otherwise), ``step_deg`` one of
    0.9 / 1.8 / 3.6. Intensity of a target: strength x Gaussian beam pattern (2.5 deg full
    width at half power) x a range spread over its radius, plus speckle background
    (exponential, mean ``noise_mean``) and isolated specks (probability ``speck_rate`` per
    cell, value 40-120) - all drawn from ``rng``.
    """

    def __init__(self, targets: list[Target], range_m: float = 20.0, step_deg: float = 0.9,
                 nbins: int | None = None, rng: np.random.Generator | None = None,
                 noise_mean: float = 2.0, speck_rate: float = 2e-3) -> None:
        if step_deg not in STEPS_DEG:
            raise ValueError(f"step_deg: one of 0.9, 1.8, 3.6, got {step_deg!r}")
        if not 1.0 <= range_m <= 100.0:
            raise ValueError(f"range_m: 1..100 m, got {range_m!r}")
        self.nbins = nbins or (64 if range_m <= 10.0 else 128)
        if self.nbins not in (64, 128):
            raise ValueError(f"nbins: 64 or 128, got {nbins!r}")
        self.targets, self.range_m, self.step_deg = list(targets), float(range_m), step_deg
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.noise_mean, self.speck_rate = noise_mean, speck_rate
        self.counter = 0

    @property
    def bin_m(self) -> float:
        return self.range_m / self.nbins

    def intensities(self, bearing_deg: float, north: float, east: float,
                    heading_deg: float) -> np.ndarray:
        """(nbins,) uint8 returns of one ping at ``bearing_deg`` from the bow."""
        r = (np.arange(self.nbins) + 0.5) * self.bin_m
        out = self.rng.exponential(self.noise_mean, self.nbins)
        sigma_b = BEAM_WIDTH_DEG / (2.0 * math.sqrt(2.0 * math.log(2.0)))
        for t in self.targets:
            dn, de = t.north_m - north, t.east_m - east
            rng_t = math.hypot(dn, de)
            rel = (math.degrees(math.atan2(de, dn)) - heading_deg - bearing_deg + 180.0) % 360.0
            rel -= 180.0
            beam = math.exp(-0.5 * (rel / sigma_b) ** 2)
            if beam < 1e-3:
                continue
            width = max(t.radius_m, 0.5 * self.bin_m)
            out += t.strength * beam * np.exp(-0.5 * ((r - rng_t) / width) ** 2)
        specks = self.rng.random(self.nbins) < self.speck_rate
        out[specks] += self.rng.uniform(40.0, 120.0, int(specks.sum()))
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)

    def sweep(self, north: float = 0.0, east: float = 0.0, heading_deg: float = 0.0) -> bytes:
        """A full turn of pings (360 / step of them) as the frames on the serial line."""
        step_u = STEPS_DEG[self.step_deg]
        frames = []
        for b in range(0, UNITS_PER_TURN, step_u):
            data = self.intensities(b * 360.0 / UNITS_PER_TURN, north, east, heading_deg)
            frames.append(encode_ping(b, int(round(self.range_m * 10)), step_u, self.counter,
                                      data))
            self.counter += 1
        return b"".join(frames)
