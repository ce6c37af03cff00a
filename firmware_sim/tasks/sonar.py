"""The scanning-sonar task (mission computer): the ST725-like head's serial line -> host
driver -> pings -> complete turns -> thresholded clusters -> target centroids north/east
on the bus (dissertation Appendix D; the algorithm is :mod:`firmware_sim.sonar`).

The task configures the head (``RANGE``, ``STEP``, ``GO``: turns start at the bow) through
:class:`drivers.host_sonar.SonarHost`, decodes every tick's bytes
(:mod:`firmware_sim.tasks.serial_sensor`: link ``sonar``, index ``len(LINK_NAMES)`` of
``link_expect``, after the six station-keeping lines), assembles turns
(:class:`firmware_sim.sonar.SweepAssembler`) and reduces each complete one with the
vehicle's pose at the tick that completed it, from the bus (never the plant's truth):
position = ``origin_ne`` + ``nav_x`` along ``axis_heading_deg`` (the navigation task's
dead-reckoned station-axis position; the Phoenix navigates only along it), heading =
``compass_heading_deg`` (deg true; the scenario's declination is zero).

Fields written when a turn completes: ``sonar_targets_ne`` ((MAX_TARGETS, 2) m north/east,
nearest first, NaN-padded), ``sonar_n_targets``, ``sonar_rejected_small``,
``sonar_rejected_large`` (clusters of that turn outside the size limits), ``sonar_pose``
(north m, east m, heading deg true used), ``sonar_sweeps`` (complete turns, cumulative),
``sonar_sweeps_partial`` (turns cut short, cumulative).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from firmware_sim.bus import Sample
from firmware_sim.schema import Field
from firmware_sim.sonar import (
    DEFAULT_MAX_CELLS,
    DEFAULT_MIN_CELLS,
    DEFAULT_THRESHOLD,
    SweepAssembler,
    find_targets,
)
from firmware_sim.task import Tick
from firmware_sim.tasks.serial_sensor import LINK_NAMES, Link, SerialSensorTask, host_link, names

SONAR_LINK_INDEX = len(LINK_NAMES)
"""The sonar's element of ``link_expect`` (after the six station-keeping lines)."""
CAPACITY = 2048
"""Raw bytes per tick kept (115200 baud moves 1440 per 0.125 s tick)."""
MAX_TARGETS = 16

SONAR_FIELDS: tuple[Field, ...] = (
    Field("sonar_targets_ne", "f8", (MAX_TARGETS, 2), "m", "sonar",
          "sonar target centroids (north, east) of the last complete turn, nearest first, "
          "NaN-padded"),
    Field("sonar_n_targets", "i4", (), "", "sonar", "targets found in the last turn"),
    Field("sonar_rejected_small", "i4", (), "", "sonar",
          "clusters of the last turn below the size limit (noise specks)"),
    Field("sonar_rejected_large", "i4", (), "", "sonar",
          "clusters of the last turn above the size limit (walls, seabed)"),
    Field("sonar_pose", "f8", (3,), "m, m, deg", "sonar",
          "vehicle north, east and heading (true) the last turn was referred to"),
    Field("sonar_sweeps", "i8", (), "", "sonar", "complete sonar turns (cumulative)"),
    Field("sonar_sweeps_partial", "i8", (), "", "sonar",
          "sonar turns cut short and dropped (cumulative)"),
)


class SonarTask(SerialSensorTask):
    """The sonar line and its clusters (module docstring). ``range_m``, ``step_deg``: the
    head's settings; ``threshold``, ``min_cells``, ``max_cells``: the cluster
    identification's; ``origin_ne`` (m) and ``axis_heading_deg`` (deg true): the station
    axis the navigation's ``nav_x`` runs along."""

    produces = names(("sonar",), tuple(f.name for f in SONAR_FIELDS))
    consumes = ("nav_x", "compass_heading_deg")

    def __init__(self, url: str, range_m: float = 20.0, step_deg: float = 1.8,
                 threshold: float = DEFAULT_THRESHOLD, min_cells: int = DEFAULT_MIN_CELLS,
                 max_cells: int = DEFAULT_MAX_CELLS, origin_ne: Sequence[float] = (0.0, 0.0),
                 axis_heading_deg: float = 0.0, baud: int = 115200, **kw: Any) -> None:
        super().__init__(**kw)
        from drivers.sonar import check_head

        check_head(float(range_m), float(step_deg))
        self.url, self.range_m, self.step_deg, self.baud = url, float(range_m), \
            float(step_deg), int(baud)
        self.limits = {"threshold": float(threshold), "min_cells": int(min_cells),
                       "max_cells": int(max_cells)}
        self.origin = (float(origin_ne[0]), float(origin_ne[1]))
        a = math.radians(float(axis_heading_deg))
        self.axis = (math.cos(a), math.sin(a))
        self.turns = SweepAssembler()

    def open_links(self) -> list[Link]:
        from drivers.host_sonar import SonarHost

        host = SonarHost(self.url, baud=self.baud)
        if self.configure:
            host.configure(range_m=self.range_m, step_deg=self.step_deg, thread=False)
        return [host_link("sonar", host, SONAR_LINK_INDEX, CAPACITY)]

    def _discard_leftovers(self, link: Link) -> None:
        """Nothing to drop: the dialogue consumed its answers and the head streams without
        pause after ``GO`` (the base class's wait for quiet would never end); in realtime
        the first run drops what streamed before it, as for every line."""

    def pose(self, inputs: Mapping[str, Sample]) -> tuple[float, float, float] | None:
        """(north m, east m, heading deg true) from the bus, None before both are known."""
        x, hd = inputs.get("nav_x"), inputs.get("compass_heading_deg")
        if x is None or hd is None or not (x.valid and hd.valid):
            return None
        xv, hv = float(x.value), float(hd.value)
        if not (math.isfinite(xv) and math.isfinite(hv)):
            return None
        return self.origin[0] + xv * self.axis[0], self.origin[1] + xv * self.axis[1], hv

    def measure(self, records: Mapping[str, list], tick: Tick,
                inputs: Mapping[str, Sample]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for ping in records["sonar"]:
            turn = self.turns.add(ping)
            pose = self.pose(inputs)
            if turn is None or pose is None:
                continue
            bearings, img, rng_m = turn
            res = find_targets(bearings, img, rng_m, pose[:2], pose[2], **self.limits)
            ne = np.full((MAX_TARGETS, 2), np.nan)
            for i, t in enumerate(res.targets[:MAX_TARGETS]):
                ne[i] = (t.north_m, t.east_m)
            out.update(sonar_targets_ne=ne, sonar_n_targets=len(res.targets),
                       sonar_rejected_small=res.rejected_small,
                       sonar_rejected_large=res.rejected_large,
                       sonar_pose=np.array(pose, float))
        if records["sonar"]:
            out.update(sonar_sweeps=self.turns.complete,
                       sonar_sweeps_partial=self.turns.partial)
        return out
