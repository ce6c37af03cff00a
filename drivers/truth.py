"""What the world looks like to the instruments at one instant, and a scripted source of it.

Frames: body axes are (forward, starboard, down) of the vehicle; angles in degrees,
heading true north 0-360 clockwise, pitch positive bow up, roll positive starboard down.
The plant (issue 2) will publish :class:`InstrumentTruth`; until then
:class:`ScriptedTruth` provides a smooth deterministic trajectory for ``devices serve``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np


def _vec3(name: str, value: object) -> np.ndarray:
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.shape != (3,):
        raise ValueError(f"{name} must have 3 components (body x, y, z), got shape {arr.shape}")
    x, y, z = arr.tolist()  # math on 3 floats: cheaper than a numpy reduction
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class InstrumentTruth:
    """True state seen by the instruments at time ``t``.

    t: s (simulation time). ground_velocity_body: m/s, vehicle over the bottom, body axes.
    water_velocity_body: m/s, the water relative to the vehicle at the ADV's remote volume,
    body axes. altitude_m: m above the bottom (DVL transducer). depth_m: m below the
    surface. heading_deg: true, [0, 360). pitch_deg, roll_deg: deg. temperature_c: deg C.
    salinity_ppt: ppt. leak: a leak detector reads wet. battery_v: V. position_ned: m,
    the vehicle's (north, east, down) about the scenario origin (what a sonar scan is
    referred to; the plant's ``position_ned``).
    """

    t: float
    ground_velocity_body: np.ndarray = field(default_factory=lambda: np.zeros(3))
    water_velocity_body: np.ndarray = field(default_factory=lambda: np.zeros(3))
    altitude_m: float = 5.0
    depth_m: float = 2.0
    heading_deg: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    temperature_c: float = 14.0
    salinity_ppt: float = 33.5
    leak: bool = False
    battery_v: float = 24.0
    position_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "ground_velocity_body",
                           _vec3("ground_velocity_body", self.ground_velocity_body))
        object.__setattr__(self, "water_velocity_body",
                           _vec3("water_velocity_body", self.water_velocity_body))
        object.__setattr__(self, "position_ned", _vec3("position_ned", self.position_ned))
        for name in _SCALARS:
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ValueError(f"InstrumentTruth.{name} must be finite, got {v}")
            object.__setattr__(self, name, v)
        if self.altitude_m < 0.0:
            raise ValueError(f"altitude_m must be >= 0 (above the bottom), got {self.altitude_m}")
        if not 0.0 <= self.heading_deg < 360.0:
            raise ValueError(f"heading_deg must be in [0, 360), got {self.heading_deg}")
        object.__setattr__(self, "leak", bool(self.leak))

    def as_row(self) -> dict[str, float]:
        """Flat dict for CSV (vectors as _x/_y/_z; leak as 0/1)."""
        row: dict[str, float] = {"t": self.t}
        for name in ("ground_velocity_body", "water_velocity_body"):
            for axis, v in zip("xyz", getattr(self, name), strict=True):
                row[f"{name}_{axis}"] = float(v)
        for name in ("altitude_m", "depth_m", "heading_deg", "pitch_deg", "roll_deg",
                     "temperature_c", "salinity_ppt"):
            row[name] = getattr(self, name)
        row["leak"] = float(self.leak)
        row["battery_v"] = self.battery_v
        return row


@dataclass(frozen=True)
class Reflector:
    """A fixed object of the world that echoes sound (a sonar target): its centre at
    (``north_m``, ``east_m``, ``depth_m``) m, NED about the scenario origin (depth below
    the still-water level), ``radius_m`` m, and ``reflectivity`` in (0, 1]: the echo on
    the beam axis as a fraction of a sonar head's full scale. Objects of the plant's
    world (:class:`plant.world.World` ``targets``); the sonar emulator
    (:mod:`drivers.sonar`) measures them from the vehicle's pose in the truth."""

    north_m: float
    east_m: float
    depth_m: float
    radius_m: float = 0.3
    reflectivity: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = float(getattr(self, f.name))
            if not math.isfinite(v):
                raise ValueError(f"{f.name}: must be finite, got {v!r}")
            object.__setattr__(self, f.name, v)
        if self.depth_m < 0.0:
            raise ValueError(f"depth_m: must be >= 0 (below the surface), got {self.depth_m}")
        if not self.radius_m > 0.0:
            raise ValueError(f"radius_m: must be > 0, got {self.radius_m}")
        if not 0.0 < self.reflectivity <= 1.0:
            raise ValueError(f"reflectivity: must be in (0, 1], got {self.reflectivity}")

    def as_list(self) -> list[float]:
        """[north, east, depth, radius, reflectivity] (a device setting in JSON)."""
        return [self.north_m, self.east_m, self.depth_m, self.radius_m, self.reflectivity]


_SCALARS = tuple(f.name for f in fields(InstrumentTruth) if f.name not in (
    "ground_velocity_body", "water_velocity_body", "leak", "position_ned"))
"""The float fields of :class:`InstrumentTruth` (checked finite in its ``__post_init__``)."""


@dataclass(frozen=True)
class ScriptedTruth:
    """A slow deterministic trajectory: sinusoidal surge about a mean, steady heading with a
    small yaw wobble, gentle pitch/roll, wave orbital water velocity at the ADV.

    Units as :class:`InstrumentTruth`; periods in s. Call it with t (s).
    """

    surge_mean: float = 0.0
    surge_amplitude: float = 0.2
    surge_period: float = 20.0
    sway_amplitude: float = 0.03
    heave_amplitude: float = 0.02
    wave_orbital_amplitude: float = 0.15
    wave_period: float = 8.0
    current_body: tuple[float, float, float] = (-0.1, 0.0, 0.0)
    heading_deg: float = 90.0
    heading_wobble_deg: float = 2.0
    pitch_amplitude_deg: float = 1.5
    roll_amplitude_deg: float = 2.0
    altitude_m: float = 4.0
    altitude_swing_m: float = 0.3
    depth_m: float = 2.0
    temperature_c: float = 14.0
    salinity_ppt: float = 33.5
    battery_v: float = 24.0
    battery_drain_v_per_h: float = 0.5

    def __call__(self, t: float) -> InstrumentTruth:
        w = 2 * math.pi / self.surge_period
        ww = 2 * math.pi / self.wave_period
        u = self.surge_mean + self.surge_amplitude * math.sin(w * t)
        v = self.sway_amplitude * math.sin(0.5 * w * t + 0.7)
        wz = self.heave_amplitude * math.cos(ww * t)
        ground = (u, v, wz)
        orb = self.wave_orbital_amplitude
        cx, cy, cz = self.current_body
        water = (cx - u + orb * math.cos(ww * t), cy - v, cz - wz + orb * math.sin(ww * t))
        heading = (self.heading_deg + self.heading_wobble_deg * math.sin(0.3 * w * t)) % 360.0
        return InstrumentTruth(
            t=t,
            ground_velocity_body=ground,
            water_velocity_body=water,
            altitude_m=self.altitude_m + self.altitude_swing_m * math.sin(0.5 * ww * t),
            depth_m=self.depth_m - self.altitude_swing_m * math.sin(0.5 * ww * t),
            heading_deg=heading,
            pitch_deg=self.pitch_amplitude_deg * math.sin(ww * t + 0.3),
            roll_deg=self.roll_amplitude_deg * math.sin(ww * t + 1.1),
            temperature_c=self.temperature_c,
            salinity_ppt=self.salinity_ppt,
            leak=False,
            battery_v=self.battery_v - self.battery_drain_v_per_h * t / 3600.0,
        )
