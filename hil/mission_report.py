"""The report of a flown mission: leg outcomes, arrival errors, the track (north/east) plot.

Inputs are plain arrays, so the full-stack run (hil.runner: the plant's truth positions
and the firmware's dead-reckoned ``nav_xy`` per tick) and the in-process flight
(hil.mission_loop) share it. Frames: the mission's reference frame (x along
``reference_deg`` true, y to starboard) for the legs; the plot is north/east (m, true),
the truth relative to where the vehicle started.

:func:`leg_outcomes`: one row per leg - kind, target, what ended it (arrived, timeout,
elapsed; None if the run ended first), the time it took (s), the navigated distance to
the target at the end (m; the firmware's own arrival test) and the TRUE distance there
(m, the plant's position at that time: the navigation error included).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def reference_to_ne(x: np.ndarray, y: np.ndarray, reference_deg: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Reference-frame (x, y) m -> (north, east) m."""
    a = math.radians(reference_deg)
    x, y = np.asarray(x, float), np.asarray(y, float)
    return x * math.cos(a) - y * math.sin(a), x * math.sin(a) + y * math.cos(a)


def ne_to_reference(n: np.ndarray, e: np.ndarray, reference_deg: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(north, east) m -> reference-frame (x, y) m."""
    a = math.radians(reference_deg)
    n, e = np.asarray(n, float), np.asarray(e, float)
    return n * math.cos(a) + e * math.sin(a), -n * math.sin(a) + e * math.cos(a)


def leg_outcomes(mission: Any, events: Sequence[dict], t: np.ndarray, x_true: np.ndarray,
                 y_true: np.ndarray) -> list[dict[str, Any]]:
    """One dict per leg (module docstring); truth (x, y) per time ``t`` (s), reference
    frame."""
    rows = []
    for i, leg in enumerate(mission.legs):
        start = next((e for e in events if e["leg"] == i and e["what"] == "started"), None)
        end = next((e for e in events if e["leg"] == i and e["what"] in
                    ("arrived", "timeout", "elapsed")), None)
        row: dict[str, Any] = {"leg": i, "line": mission.lines[i], "kind": leg.kind,
                               "target": None if leg.kind == "time" else [leg.x_m, leg.y_m],
                               "outcome": None if end is None else end["what"],
                               "duration_s": None, "nav_distance_m": None,
                               "true_distance_m": None, "end_true_xy": None}
        if start is not None and end is not None:
            row["duration_s"] = end["t_s"] - start["t_s"]
            if t.size:
                j = int(np.clip(np.searchsorted(t, end["t_s"]), 0, t.size - 1))
                row["end_true_xy"] = [float(x_true[j]), float(y_true[j])]
                if leg.kind != "time":
                    row["nav_distance_m"] = end["distance_m"]
                    row["true_distance_m"] = float(math.hypot(x_true[j] - leg.x_m,
                                                              y_true[j] - leg.y_m))
        rows.append(row)
    return rows


def summary(mission: Any, reference_deg: float, events: Sequence[dict], t: np.ndarray,
            x_true: np.ndarray, y_true: np.ndarray, x_nav: np.ndarray, y_nav: np.ndarray
            ) -> dict[str, Any]:
    """The ``mission`` section of a run summary: name, reference, shortest_turn, legs
    (:func:`leg_outcomes`), counts, completed (every waypoint arrived, the last leg
    ended), the final navigation error (m) and the events."""
    legs = leg_outcomes(mission, events, t, x_true, y_true)
    nav_err = float(math.hypot(x_nav[-1] - x_true[-1], y_nav[-1] - y_true[-1])) \
        if t.size else None
    wp = [r for r in legs if r["kind"] == "waypoint"]
    return {"name": mission.name, "source": mission.source, "reference_deg": reference_deg,
            "shortest_turn": mission.shortest_turn, "legs": legs,
            "arrived": sum(r["outcome"] == "arrived" for r in wp),
            "timed_out": [r["leg"] for r in legs if r["outcome"] == "timeout"],
            "completed": all(r["outcome"] in ("arrived", "elapsed") for r in legs),
            "final_nav_error_m": nav_err, "events": list(events)}


def plot_track(mission: Any, reference_deg: float, x_true: np.ndarray, y_true: np.ndarray,
               x_nav: np.ndarray, y_nav: np.ndarray, path: Path, title: str = "") -> Path:
    """North/east track: truth, dead reckoning, the waypoints with their watch circles,
    timed-out targets marked."""
    import matplotlib.pyplot as plt

    from hil.plots import save_figure

    fig, ax = plt.subplots(figsize=(7, 7))
    n, e = reference_to_ne(x_true, y_true, reference_deg)
    ax.plot(e, n, "k-", lw=0.9, label="vehicle (truth)")
    n, e = reference_to_ne(x_nav, y_nav, reference_deg)
    ax.plot(e, n, "b--", lw=0.8, label="dead reckoning")
    for leg in mission.legs:
        if leg.kind == "time":
            continue
        wn, we = reference_to_ne(np.array([leg.x_m]), np.array([leg.y_m]), reference_deg)
        ax.plot(we, wn, "r+" if leg.kind == "waypoint" else "gs", ms=8)
        if leg.kind == "waypoint":
            ax.add_patch(plt.Circle((float(we[0]), float(wn[0])), leg.watch_circle_m / 2,
                                    fill=False, color="r", lw=0.6))
    ax.set_aspect("equal")
    ax.set_xlabel("East (m)")
    ax.set_ylabel("North (m)")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, lw=0.3)
    ax.set_title(title or mission.name)
    return save_figure(fig, path)


def run_track(run: Any) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                 np.ndarray]:
    """(reference deg, t s, truth x, y and nav x, y m in the mission's reference frame) per
    tick of a :class:`hil.runner.HilRun` with both, the truth relative to the start (the
    reference frame's origin)."""
    m, series = run.cfg.mission, run.series
    ref = run.s.vehicle.heading_deg if m.reference_deg is None else m.reference_deg
    ticks = sorted(set(series.position) & set(series.nav))
    if not ticks:
        e = np.zeros(0)
        return ref, e, e, e, e, e
    p0 = series.position[min(series.position)]
    pos = np.array([series.position[k] for k in ticks]) - p0
    nav = np.array([series.nav[k] for k in ticks])
    x, y = ne_to_reference(pos[:, 0], pos[:, 1], ref)
    return ref, np.array(ticks) * run.loop.period, x, y, nav[:, 0], nav[:, 1]


def run_summary(run: Any) -> dict[str, Any]:
    """:func:`summary` of a :class:`hil.runner.HilRun` (the manager's events from its
    file, removed afterwards when the run has no output folder)."""
    path = run.stack.mission_events
    try:
        events = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except OSError:
        events = []
    if not run.cfg.out_dir:
        path.unlink(missing_ok=True)
    ref, t, x, y, xn, yn = run_track(run)
    return summary(run.cfg.mission, ref, events, t, x, y, xn, yn)
