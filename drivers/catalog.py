"""Which device emulators exist: name -> class, found lazily.

Each module in :data:`DEVICE_MODULES` is imported on first use and every concrete
:class:`~drivers.device.DeviceEmulator` subclass it defines is registered under its ``name``
attribute (which must be unique). A module that does not exist yet is skipped, so the
catalog grows as device modules land without edits here.
"""

from __future__ import annotations

import importlib
import inspect
from functools import cache

from drivers.device import DeviceEmulator

#: modules that define emulators, in the order ``devices serve`` starts them
DEVICE_MODULES: tuple[str, ...] = (
    "drivers.dvl", "drivers.adv", "drivers.adv_device", "drivers.tcm2", "drivers.tcm2_device",
    "drivers.aux", "drivers.aux_device", "drivers.sonar")


@cache
def emulators() -> dict[str, type[DeviceEmulator]]:
    """All emulator classes by device name (imports the device modules once)."""
    found: dict[str, type[DeviceEmulator]] = {}
    for modname in DEVICE_MODULES:
        try:
            module = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue
            raise
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if (issubclass(cls, DeviceEmulator) and cls.__module__ == modname
                    and not inspect.isabstract(cls)):
                if cls.name in found and found[cls.name] is not cls:
                    raise RuntimeError(f"device name {cls.name!r} defined twice: "
                                       f"{found[cls.name].__qualname__} and {cls.__qualname__}")
                found[cls.name] = cls
    return found


def emulator_class(name: str) -> type[DeviceEmulator]:
    """The emulator called ``name``; ValueError listing the known names otherwise."""
    table = emulators()
    if name not in table:
        raise ValueError(f"unknown device {name!r}; known: {', '.join(sorted(table)) or 'none'}")
    return table[name]
