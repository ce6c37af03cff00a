"""An ST725-like mechanically scanning sonar: its serial framing (sans-IO codec), the
head's echo model over the world's reflectors, and its device emulator on a serial line.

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

The emulated head (:class:`SonarHead`, echo model) and the device (:class:`SonarEmulator`,
``sonar`` in :mod:`drivers.catalog`): the line runs at 115200 baud 8N1 (project choice; a
128-bin frame takes 12.5 ms). The head pings continuously, one step per ping, clockwise
from the bow; a ping takes the two-way travel time of its range (sound speed 1500 m/s)
plus 5 ms of head processing, or the frame's time on the line if that is longer (20 m:
31.7 ms, 200 pings a turn at 1.8 deg = 6.3 s). Every ping is measured from the truth of
its time: the vehicle's ``position_ned`` and ``heading_deg`` and the world's reflectors
(``targets`` setting: the :class:`drivers.truth.Reflector` s of the plant's world, as
[north, east, depth, radius, reflectivity] lists). Commands (ASCII, end with CR, not
echoed, answered CR LF ``OK`` or CR LF ``ERR <text>``, so that the answer begins a line
after the binary frames; the head listens while it streams, like the
aux devices): ``RANGE r`` (m, 1-100; bins 64 up to 10 m, 128 beyond), ``STEP s`` (deg,
0.9 / 1.8 / 3.6), ``STOP``, ``GO`` (start a new turn at the bow), ``ID?``.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.codec import BinaryFrameDecoder, FrameError, byte_sum
from drivers.device import CommandError, CommandShell, DeviceEmulator
from drivers.truth import Reflector

SYNC = b"@S"
MSG_HEAD_DATA = 0x02
UNITS_PER_TURN = 6400
STEPS_DEG = {0.9: 16, 1.8: 32, 3.6: 64}
BEAM_WIDTH_DEG = 2.5
"""Horizontal beam width (full width at half power), deg."""
VERTICAL_BEAM_DEG = 24.0
"""Vertical beam width (full width at half power), deg."""
SOUND_SPEED_MPS = 1500.0
PROCESS_S = 0.005
"""Head processing time per ping, s (project choice)."""
MAX_BURST = 64
"""Pings one poll may emit (a caller more than that far behind restarts the schedule)."""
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


def _fwhm_sigma(fwhm_deg: float) -> float:
    return fwhm_deg / (2.0 * math.sqrt(2.0 * math.log(2.0)))


def bins_for(range_m: float, nbins: int | None = None) -> int:
    """Range bins of a range setting: 64 up to 10 m, 128 beyond (unless ``nbins``)."""
    n = nbins or (64 if range_m <= 10.0 else 128)
    if n not in (64, 128):
        raise ValueError(f"nbins: 64 or 128, got {nbins!r}")
    return n


def check_head(range_m: float, step_deg: float) -> None:
    """ValueError naming the setting if the head cannot be set so."""
    if step_deg not in STEPS_DEG:
        raise ValueError(f"step_deg: one of 0.9, 1.8, 3.6, got {step_deg!r}")
    if not 1.0 <= range_m <= 100.0:
        raise ValueError(f"range_m: 1..100 m, got {range_m!r}")


class SonarHead:
    """The emulated head's echo model over ``targets`` (:class:`drivers.truth.Reflector`).

    ``range_m`` (<= 10 m uses 64 bins unless ``nbins`` says otherwise), ``step_deg`` one of
    0.9 / 1.8 / 3.6. Intensity of a reflector at slant range R: 255 x reflectivity x the
    Gaussian beam pattern (2.5 deg horizontal, 24 deg vertical full width at half power,
    off-axis angles from the vehicle's heading and its horizontal plane) x a range spread
    of standard deviation max(radius, half a bin) about R, plus speckle background
    (exponential, mean ``noise_mean``) and isolated specks (probability ``speck_rate`` per
    cell, value 40-120) - all drawn from ``rng``. Bins measure slant range.
    """

    def __init__(self, targets: Sequence[Reflector], range_m: float = 20.0,
                 step_deg: float = 0.9, nbins: int | None = None,
                 rng: np.random.Generator | None = None, noise_mean: float = 2.0,
                 speck_rate: float = 2e-3) -> None:
        check_head(range_m, step_deg)
        self.nbins = bins_for(range_m, nbins)
        self.targets, self.range_m, self.step_deg = list(targets), float(range_m), step_deg
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.noise_mean, self.speck_rate = noise_mean, speck_rate
        self.counter = 0

    @property
    def bin_m(self) -> float:
        return self.range_m / self.nbins

    def intensities(self, bearing_deg: float, position_ned: Sequence[float],
                    heading_deg: float) -> np.ndarray:
        """(nbins,) uint8 returns of one ping at ``bearing_deg`` from the bow, the head at
        ``position_ned`` (m) on a vehicle heading ``heading_deg`` (deg true)."""
        north, east, down = (float(v) for v in position_ned)
        r = (np.arange(self.nbins) + 0.5) * self.bin_m
        out = self.rng.exponential(self.noise_mean, self.nbins)
        sig_h, sig_v = _fwhm_sigma(BEAM_WIDTH_DEG), _fwhm_sigma(VERTICAL_BEAM_DEG)
        for t in self.targets:
            dn, de, dd = t.north_m - north, t.east_m - east, t.depth_m - down
            horiz = math.hypot(dn, de)
            rel = (math.degrees(math.atan2(de, dn)) - heading_deg - bearing_deg + 180.0) % 360.0
            rel -= 180.0
            elev = math.degrees(math.atan2(dd, horiz))
            beam = math.exp(-0.5 * ((rel / sig_h) ** 2 + (elev / sig_v) ** 2))
            if beam < 1e-3:
                continue
            width = max(t.radius_m, 0.5 * self.bin_m)
            out += 255.0 * t.reflectivity * beam * np.exp(
                -0.5 * ((r - math.hypot(horiz, dd)) / width) ** 2)
        specks = self.rng.random(self.nbins) < self.speck_rate
        out[specks] += self.rng.uniform(40.0, 120.0, int(specks.sum()))
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)

    def frame(self, bearing_units: int, position_ned: Sequence[float],
              heading_deg: float) -> bytes:
        """One ping's frame at ``bearing_units`` (1/16 gradian) from the bow."""
        data = self.intensities(bearing_units * 360.0 / UNITS_PER_TURN, position_ned,
                                heading_deg)
        f = encode_ping(bearing_units, int(round(self.range_m * 10)), STEPS_DEG[self.step_deg],
                        self.counter, data)
        self.counter += 1
        return f

    def sweep(self, position_ned: Sequence[float] = (0.0, 0.0, 0.0),
              heading_deg: float = 0.0) -> bytes:
        """A full turn of pings (360 / step of them) as the frames on the serial line."""
        return b"".join(self.frame(b, position_ned, heading_deg)
                        for b in range(0, UNITS_PER_TURN, STEPS_DEG[self.step_deg]))


def reflectors(items: Sequence[Any]) -> list[Reflector]:
    """Reflectors from [north, east, depth, radius, reflectivity] lists (a device setting),
    mappings of the same names, or Reflectors; ValueError naming the item."""
    out = []
    for i, it in enumerate(items):
        try:
            if isinstance(it, Reflector):
                out.append(it)
            elif isinstance(it, Mapping):
                out.append(Reflector(**it))
            else:
                out.append(Reflector(*it))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"targets[{i}]: {exc}") from None
    return out


class SonarEmulator(DeviceEmulator):
    """The scanning sonar on a serial line (module docstring): settings ``range_m``,
    ``step_deg``, ``nbins`` (0: by the range), ``noise_mean``, ``speck_rate`` and
    ``targets`` (the world's reflectors)."""

    name = "sonar"
    DEFAULTS: Mapping[str, Any] = {**DeviceEmulator.DEFAULTS, "baud": 115200, "range_m": 20.0,
                                   "step_deg": 1.8, "nbins": 0, "noise_mean": 2.0,
                                   "speck_rate": 2e-3, "targets": ()}
    max_burst = MAX_BURST  # every ping due by a poll (several per control period)

    def __init__(self, config: Mapping[str, Any] | None, rng: np.random.Generator) -> None:
        super().__init__(config, rng)
        st = self.settings
        try:
            self.head = SonarHead(reflectors(st["targets"]), float(st["range_m"]),
                                  float(st["step_deg"]), int(st["nbins"]) or None, rng,
                                  float(st["noise_mean"]), float(st["speck_rate"]))
        except ValueError as exc:
            raise ValueError(f"sonar: {exc}") from None
        self.bearing_units = 0
        self.shell = CommandShell(
            {"RANGE": self._cmd_range, "STEP": self._cmd_step, "STOP": self._cmd_stop,
             "GO": self._cmd_go, "ID?": lambda a: "ST725-like sonar (emulated)"},
            prompt=b"", echo=False, error=lambda msg: f"ERR {msg}")

    def on_data_while_pinging(self, data: bytes, t: float) -> bytes:
        """Commands while streaming: each answer starts on a line of its own (CR LF first),
        since it follows binary frames on the line."""
        assert self.shell is not None
        out = self.shell.feed(data)
        return b"\r\n" + out if out else out

    def _cmd_range(self, arg: str) -> str:
        try:
            r = float(arg)
            check_head(r, self.head.step_deg)
        except ValueError:
            raise CommandError(f"range {arg!r}: 1..100 m") from None
        self.head.range_m, self.head.nbins = r, bins_for(r, int(self.settings["nbins"]) or None)
        return "OK"

    def _cmd_step(self, arg: str) -> str:
        try:
            s = float(arg)
            check_head(self.head.range_m, s)
        except ValueError:
            raise CommandError(f"step {arg!r}: 0.9, 1.8 or 3.6 deg") from None
        self.head.step_deg = s
        return "OK"

    def _cmd_stop(self, arg: str) -> str:
        self.stop()
        return "OK"

    def _cmd_go(self, arg: str) -> str:
        self.bearing_units = 0
        self.start()
        return "OK"

    def ping_period_s(self) -> float:
        h = self.head
        line = (16 + h.nbins) * self.bits_per_byte / self.baud
        return max(2.0 * h.range_m / SOUND_SPEED_MPS + PROCESS_S, line)

    def _ping(self, t: float) -> bytes:
        assert self.truth is not None
        b = self.bearing_units
        frame = self.head.frame(b, self.truth.position_ned, self.truth.heading_deg)
        self.bearing_units = (b + STEPS_DEG[self.head.step_deg]) % UNITS_PER_TURN
        self._record(t, len(frame), {"bearing_deg": b * 360.0 / UNITS_PER_TURN})
        return frame
