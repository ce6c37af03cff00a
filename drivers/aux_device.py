"""Depth cell, leak detector and battery monitor emulators (sentences: :mod:`drivers.aux`).

Line 9600 baud 8N1.  Like the TCM2 these devices listen while they stream (no separate
command mode).  Commands end with CR (LF ignored), are case-insensitive and not echoed;
answers ``OK`` or ``ERR <text>`` (no ``$``, so stream decoders skip them):

=========== =====================================================================
``RATE r``  output rate, Hz, 0.1 .. 50; ``RATE?`` answers ``RATE <r>``
``STOP``    halt output
``GO``      stream at the rate
``S?``      one sentence now
``ID?``     ``<device name> (emulated)``
=========== =====================================================================

Measurement models (project choices; Phoenix's sensors are not specified beyond their
existence): depth = truth.depth_m + N(0, ``noise_m``), reported over range (status ``V``,
value = ``full_scale_m``) beyond the full scale; leak = truth.leak (``wet_probes`` probes wet
when it is); battery = truth.battery_v + N(0, ``noise_v``), never below 0.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping
from typing import Any

import numpy as np

from drivers import aux
from drivers.device import CommandError, CommandShell, DeviceEmulator
from drivers.settings import require_numbers

RATE_RANGE_HZ = (0.1, 50.0)


class AuxEmulator(DeviceEmulator):
    """Common behaviour of the three aux devices: command set, rate, one sentence per sample.

    Subclasses set ``name``, ``DEFAULTS`` (with ``rate_hz``) and implement :meth:`reading`.
    """

    DEFAULTS: Mapping[str, Any] = {**DeviceEmulator.DEFAULTS, "rate_hz": 1.0}
    FORMATS: Mapping[str, Mapping[str, Any]] = {"nmea": {}}

    def __init__(self, config: Mapping[str, Any] | None, rng: np.random.Generator) -> None:
        super().__init__(config, rng)
        try:
            self.settings["rate_hz"] = self._rate(str(self.settings["rate_hz"]))
        except CommandError as exc:
            raise ValueError(f"{self.name}: rate_hz {exc}") from None
        require_numbers(self.name, self.settings,
                        positive=[k for k in ("full_scale_m",) if k in self.settings],
                        nonnegative=[k for k in self.settings if k.startswith("noise_")])
        if not 1 <= int(self.settings.get("wet_probes", 1)) <= 9:
            raise ValueError(f"{self.name}: wet_probes {self.settings['wet_probes']!r} "
                             "must be in [1, 9]")
        self.shell = CommandShell(
            {"RATE?": lambda a: f"RATE {self.settings['rate_hz']:g}", "RATE": self._cmd_rate,
             "STOP": self._cmd_stop, "GO": self._cmd_go, "S?": self._cmd_one,
             "ID?": lambda a: f"{self.name} (emulated)"},
            prompt=b"", echo=False, error=lambda msg: f"ERR {msg}")

    @staticmethod
    def _rate(arg: str) -> float:
        lo, hi = RATE_RANGE_HZ
        try:
            rate = float(arg)
        except ValueError:
            raise CommandError(f"{arg!r} is not a rate in Hz") from None
        if not lo <= rate <= hi:
            raise CommandError(f"{arg!r} outside [{lo:g}, {hi:g}] Hz")
        return rate

    def on_data_while_pinging(self, data: bytes, t: float) -> bytes:
        assert self.shell is not None
        return self.shell.feed(data)

    def _cmd_rate(self, arg: str) -> str:
        self.settings["rate_hz"] = self._rate(arg)
        if self.pinging:
            self._next_ping = self.t_last + self.ping_period_s()
        return "OK"

    def _cmd_stop(self, arg: str) -> str:
        self.stop()
        return "OK"

    def _cmd_go(self, arg: str) -> str:
        self.start()  # at the time of the command (t_last)
        return "OK"

    def _cmd_one(self, arg: str) -> str:
        if self.truth is None:
            raise CommandError("no measurement yet")
        return aux.encode(self.reading()).decode("ascii").rstrip()

    def ping_period_s(self) -> float:
        return 1.0 / float(self.settings["rate_hz"])

    @abstractmethod
    def reading(self) -> aux.AuxReading:
        """One measurement of the current truth."""

    @abstractmethod
    def encoded(self, reading: aux.AuxReading) -> dict[str, float]:
        """The physical values a reading carries (for capture's truth.csv)."""

    def _ping(self, t: float) -> bytes:
        r = self.reading()
        frame = aux.encode(r)
        self._record(t, len(frame), self.encoded(r))
        return frame


class DepthEmulator(AuxEmulator):
    """Depth cell: depth below the surface, m (see module docstring)."""

    name = "depth"
    DEFAULTS: Mapping[str, Any] = {**AuxEmulator.DEFAULTS, "rate_hz": 10.0, "noise_m": 0.01,
                                   "full_scale_m": 100.0}

    def reading(self) -> aux.DepthReading:
        assert self.truth is not None
        fs = float(self.settings["full_scale_m"])
        d = self.truth.depth_m + self.rng.normal(0.0, float(self.settings["noise_m"]))
        if d > fs:
            return aux.DepthReading(round(fs, 3), valid=False)
        return aux.DepthReading(round(d, 3))

    def encoded(self, reading: aux.AuxReading) -> dict[str, float]:
        assert isinstance(reading, aux.DepthReading)
        return {"depth_m": reading.depth_m if reading.valid else float("nan")}


class LeakEmulator(AuxEmulator):
    """Leak detector: water detected or dry."""

    name = "leak"
    DEFAULTS: Mapping[str, Any] = {**AuxEmulator.DEFAULTS, "wet_probes": 1}

    def reading(self) -> aux.LeakReading:
        assert self.truth is not None
        leak = self.truth.leak
        return aux.LeakReading(leak, int(self.settings["wet_probes"]) if leak else 0)

    def encoded(self, reading: aux.AuxReading) -> dict[str, float]:
        assert isinstance(reading, aux.LeakReading)
        return {"leak": float(reading.leak)}


class BatteryEmulator(AuxEmulator):
    """Battery monitor: main bus voltage, V."""

    name = "battery"
    DEFAULTS: Mapping[str, Any] = {**AuxEmulator.DEFAULTS, "noise_v": 0.02}

    def reading(self) -> aux.BatteryReading:
        assert self.truth is not None
        v = self.truth.battery_v + self.rng.normal(0.0, float(self.settings["noise_v"]))
        return aux.BatteryReading(round(max(0.0, v), 2))

    def encoded(self, reading: aux.AuxReading) -> dict[str, float]:
        assert isinstance(reading, aux.BatteryReading)
        return {"battery_v": reading.volts}
