"""Checks of device-emulator settings: a bad value raises ValueError naming the device and
the setting (``"tcm2: mag_noise_ut -1 must be >= 0"``); nothing is clipped."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any


def require_numbers(device: str, settings: Mapping[str, Any], positive: Iterable[str] = (),
                    nonnegative: Iterable[str] = ()) -> None:
    """Every key in ``positive`` must hold a finite number > 0, every key in
    ``nonnegative`` one >= 0 (units are the settings' own, e.g. uT, deg, m)."""
    for keys, ok, bound in ((positive, lambda x: x > 0.0, "> 0"),
                            (nonnegative, lambda x: x >= 0.0, ">= 0")):
        for key in keys:
            value = settings[key]
            try:
                x = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{device}: {key} {value!r} must be a number") from None
            if not (math.isfinite(x) and ok(x)):
                raise ValueError(f"{device}: {key} {value!r} must be {bound}")
