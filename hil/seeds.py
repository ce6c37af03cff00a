"""The random streams one run seed splits into, in one place.

``SeedSequence(seed)`` child 0 draws the sea (a spectrum's random phases, or the start
offset inside a recorded sea: :mod:`hil.world`), child 1 the in-process study's sensor
noise (:mod:`hil.study`; the in-process drills' emulators too), child 2 the device
bridge's emulators (one grandchild per device, :mod:`hil.device_bridge`). A stream is
``SeedSequence(seed, spawn_key=(child,))``, the same as ``SeedSequence(seed).spawn(n)[child]``
for any n > child, so every side draws the same numbers from the same seed in any process.
"""

from __future__ import annotations

import numpy as np

SEA, SENSOR_NOISE, DEVICES = 0, 1, 2
"""The children of a run seed (see the module docstring)."""


def stream(seed: int, child: int) -> np.random.SeedSequence:
    """Child ``child`` (:data:`SEA`, :data:`SENSOR_NOISE`, :data:`DEVICES`) of ``seed``."""
    return np.random.SeedSequence(int(seed), spawn_key=(int(child),))


def sea_rng(seed: int) -> np.random.Generator:
    """The generator that draws the sea of ``seed``."""
    return np.random.default_rng(stream(seed, SEA))


def noise_rng(seed: int) -> np.random.Generator:
    """The generator of the in-process sensor noise of ``seed``."""
    return np.random.default_rng(stream(seed, SENSOR_NOISE))
