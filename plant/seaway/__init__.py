"""plant.seaway: the wave field and current the vehicle swims in.

Conventions used throughout the package (and at every public API surface):

* SI units; angular frequency omega [rad/s]; g = 9.81 m/s^2 (:data:`dispersion.G`).
* Earth frame NED: north [m], east [m], depth [m] positive down from still-water level;
  velocities and accelerations are returned as (..., 3) arrays (N, E, D).
* Wave directions are nautical "from", degrees true (clockwise from north, where the waves
  come from) at the API; internally radians. A sea "from 270" travels toward the east.
* Currents are given as the direction they flow "toward", degrees true.
* Linear (Airy) finite-depth kinematics; 0 <= depth <= water_depth is enforced.

Modules: :mod:`dispersion`, :mod:`spectra`, :mod:`spreading`, :mod:`synthesis`
(:class:`Seaway`), :mod:`record` (buoy records -> sub-surface velocity), :mod:`current`,
:mod:`encounter`. The Rayleigh amplitude statistics live in :mod:`plant.seaway.rayleigh`.
"""

from plant.seaway.current import SteadyCurrent
from plant.seaway.dispersion import (
    G,
    deep_water_wavelength,
    depth_regime,
    group_speed,
    phase_speed,
    shallow_limit_depth,
    shallow_limit_period,
    shallow_water_wavelength,
    wavelength,
    wavenumber,
)
from plant.seaway.encounter import encounter_frequency, relative_wave_angle
from plant.seaway.record import (
    load_spotter_csv,
    velocity_from_displacements,
    velocity_from_elevation,
)
from plant.seaway.spectra import SPECTRA, moments, spectrum
from plant.seaway.spreading import cos2s, direction_bins
from plant.seaway.synthesis import Kinematics, Seaway

__all__ = [
    "G",
    "SPECTRA",
    "Kinematics",
    "Seaway",
    "SteadyCurrent",
    "cos2s",
    "deep_water_wavelength",
    "depth_regime",
    "direction_bins",
    "encounter_frequency",
    "group_speed",
    "load_spotter_csv",
    "moments",
    "phase_speed",
    "relative_wave_angle",
    "shallow_limit_depth",
    "shallow_limit_period",
    "shallow_water_wavelength",
    "spectrum",
    "velocity_from_displacements",
    "velocity_from_elevation",
    "wavelength",
    "wavenumber",
]
