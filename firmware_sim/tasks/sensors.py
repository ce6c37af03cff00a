"""The Phoenix's sensor acquisition tasks (QNX mission side), one per instrument.

Each opens its serial port by pyserial URL through the instrument's host driver
(:mod:`drivers.dvl_host`, :mod:`drivers.host_adv`, :mod:`drivers.host_tcm2`,
:mod:`drivers.host_aux`) and writes decoded values to the bus; the bus field's stamp (tick
time) is the time of the sample's arrival at the task. A measurement field is written only
in a tick in which a new record arrived, so a reader knows a sample is fresh when the
field's ``tick`` equals the current tick (zero-order hold otherwise). Several records in one
tick (realtime, a late tick): the newest wins. Byte handling and the lockstep contract:
:mod:`firmware_sim.tasks.serial_sensor`.

Frames: body axes (forward, starboard, down), m/s; angles in degrees (heading magnetic,
which the scenario's zero declination makes true).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from firmware_sim.bus import Sample
from firmware_sim.model import finite
from firmware_sim.task import Tick
from firmware_sim.tasks.serial_sensor import LINK_NAMES, Link, SerialSensorTask, host_link, names

#: raw bytes per tick kept per link (a PD0 ensemble is 213 bytes; 9600 baud moves 120 per tick)
CAPACITY = {"dvl": 512, "adv": 128, "tcm2": 128, "depth": 64, "leak": 64, "battery": 64}


def _tp(rate_hz: float) -> str:
    """RDI ``TPmm:ss.hh`` for a ping rate (Hz)."""
    s = 1.0 / rate_hz
    mm, ss = divmod(s, 60.0)
    return f"TP{int(mm):02d}:{ss:05.2f}"


class DvlTask(SerialSensorTask):
    """RDI WorkHorse Navigator: bottom-track velocity of the vehicle over the ground.

    Writes ``dvl_vel_body`` (m/s, body axes, NaN without bottom lock), ``dvl_valid`` (bottom
    lock), ``dvl_altitude_m`` (m). Configures PD0 output at ``rate_hz`` (TP) in command mode.
    """

    produces = names(("dvl",), ("dvl_vel_body", "dvl_valid", "dvl_altitude_m"))

    def __init__(self, url: str, rate_hz: float = 2.0, output_format: str = "PD0",
                 baud: int = 9600, **kw: Any) -> None:
        super().__init__(**kw)
        if not rate_hz > 0:
            raise ValueError(f"rate_hz: must be > 0, got {rate_hz!r}")
        self.url, self.rate_hz, self.output_format, self.baud = url, rate_hz, output_format, baud

    def open_links(self) -> list[Link]:
        from drivers.dvl_host import DvlHost

        host = DvlHost(self.url, baud=self.baud, output_format=self.output_format,
                       commands=[_tp(self.rate_hz)])
        if self.configure:
            host.configure(thread=False)
        return [host_link("dvl", host, LINK_NAMES.index("dvl"), CAPACITY["dvl"])]

    def measure(self, records: Mapping[str, list], tick: Tick,
                inputs: Mapping[str, Sample]) -> dict[str, Any]:
        recs = records["dvl"]
        if not recs:
            return {}
        s = recs[-1]
        return {"dvl_vel_body": np.asarray(s.velocity_body, float), "dvl_valid": s.valid,
                "dvl_altitude_m": float(s.altitude_m)}


class AdvTask(SerialSensorTask):
    """SonTek ADVOcean: water velocity relative to the probe (``adv_vel_body``, m/s, body
    axes; the vehicle's relative velocity u_r is minus its x component). Configures binary
    output, ``rate_hz`` and the velocity range (cm/s) in command mode."""

    produces = names(("adv",), ("adv_vel_body",))

    def __init__(self, url: str, rate_hz: float = 6.0, velocity_range_cm_s: int = 50,
                 baud: int = 9600, **kw: Any) -> None:
        super().__init__(**kw)
        self.url, self.rate_hz, self.range, self.baud = url, rate_hz, int(velocity_range_cm_s), baud

    def open_links(self) -> list[Link]:
        from drivers import adv
        from drivers.host_adv import AdvHost

        host = AdvHost(self.url, baud=self.baud)
        if self.configure:
            host.configure(out_format="BINARY", sample_rate_hz=self.rate_hz,
                           velocity_range_cm_s=self.range, thread=False)
        else:
            host.decoder = adv.make_decoder("BINARY", self.range)
        return [host_link("adv", host, LINK_NAMES.index("adv"), CAPACITY["adv"])]

    def measure(self, records: Mapping[str, list], tick: Tick,
                inputs: Mapping[str, Sample]) -> dict[str, Any]:
        recs = records["adv"]
        if not recs:
            return {}
        return {"adv_vel_body": np.asarray(recs[-1].velocity_m_s, float)}


class CompassTask(SerialSensorTask):
    """PrecisionNav TCM2: heading, pitch, roll (deg). Configures ``rate_hz`` and standard
    output, then ``go``."""

    produces = names(("tcm2",), ("compass_heading_deg", "compass_pitch_deg",
                                 "compass_roll_deg"))

    def __init__(self, url: str, rate_hz: float = 8.0, baud: int = 9600, **kw: Any) -> None:
        super().__init__(**kw)
        self.url, self.rate_hz, self.baud = url, rate_hz, baud

    def open_links(self) -> list[Link]:
        from drivers.host_tcm2 import Tcm2Host

        host = Tcm2Host(self.url, baud=self.baud)
        if self.configure:
            host.configure(rate_hz=self.rate_hz, output="t", thread=False)
        return [host_link("tcm2", host, LINK_NAMES.index("tcm2"), CAPACITY["tcm2"])]

    def measure(self, records: Mapping[str, list], tick: Tick,
                inputs: Mapping[str, Sample]) -> dict[str, Any]:
        recs = [r for r in records["tcm2"] if r.heading_deg is not None]
        if not recs:
            return {}
        w = recs[-1]
        nan = math.nan
        return {"compass_heading_deg": float(w.heading_deg),
                "compass_pitch_deg": nan if w.pitch_deg is None else float(w.pitch_deg),
                "compass_roll_deg": nan if w.roll_deg is None else float(w.roll_deg)}


class AuxTask(SerialSensorTask):
    """Depth cell, leak detector and battery monitor (three ports, one task): ``depth_m``
    (m, positive down; NaN over range), ``leak`` (bool), ``battery_v`` (V)."""

    produces = names(("depth", "leak", "battery"), ("depth_m", "leak", "battery_v"))

    def __init__(self, urls: Mapping[str, str], rates_hz: Mapping[str, float] | None = None,
                 baud: int = 9600, **kw: Any) -> None:
        super().__init__(**kw)
        missing = [n for n in ("depth", "leak", "battery") if n not in urls]
        if missing:
            raise ValueError(f"urls: missing port(s) for {missing}")
        self.urls = dict(urls)
        self.rates = {"depth": 2.0, "leak": 1.0, "battery": 1.0, **(rates_hz or {})}
        self.baud = baud

    def open_links(self) -> list[Link]:
        from drivers.host_aux import AuxHost

        links = []
        for n in ("depth", "leak", "battery"):
            host = AuxHost(self.urls[n], baud=self.baud)
            if self.configure:
                host.configure(rate_hz=self.rates[n], thread=False)
            links.append(host_link(n, host, LINK_NAMES.index(n), CAPACITY[n]))
        return links

    def measure(self, records: Mapping[str, list], tick: Tick,
                inputs: Mapping[str, Sample]) -> dict[str, Any]:
        from drivers import aux

        out: dict[str, Any] = {}
        for r in records["depth"]:
            if isinstance(r, aux.DepthReading):
                out["depth_m"] = float(r.depth_m) if r.valid else math.nan
        for r in records["leak"]:
            if isinstance(r, aux.LeakReading):
                out["leak"] = bool(r.leak)
        for r in records["battery"]:
            if isinstance(r, aux.BatteryReading):
                out["battery_v"] = float(r.volts)
        return out


def fresh(s: Sample, tick: Tick) -> bool:
    """A field written in this very tick (a new sample), not a held one."""
    return s.valid and s.tick == tick.number


def fresh_finite(s: Sample, tick: Tick, keys: Sequence[int] = ()) -> bool:
    """Fresh and finite (all elements, or the given indices)."""
    if not fresh(s, tick):
        return False
    v = s.value
    if not keys or type(v) is float or type(v) is int or type(v) is bool:
        return finite(v)  # the whole value (a scalar field's sample has no elements)
    if type(v) is np.ndarray:  # a few elements of a vector field
        return all(math.isfinite(v[k]) for k in keys)
    return finite(np.asarray(v, float)[list(keys)])
