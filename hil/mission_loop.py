"""A mission flown in-process (fast, deterministic): the firmware's mission tasks called
tick by tick on sensor samples made from the 6-DOF plant, no processes.

What it composes (nothing new is modelled here):

* plant: plant.sixdof (the 6-DOF Phoenix) stepped at the 8 Hz tick with 2 RK4 substeps,
  still water or a steady current; the motor volts from the firmware's voltage maps
  (fitted on hil.runner.motor_maps as the motor task fits them), both rudders at the
  heading autopilot's angle, both planes at the depth autopilot's;
* sensors: the DVL's bottom-track velocity (body, 2 Hz, white noise 3 mm/s: RDI
  short-term figure), the depth cell (2 Hz), the heading and pitch words (8 Hz, 0.1 deg
  resolution as the TCM2's; the heading plus a directional-gyro bias ``gyro_bias_deg``:
  the gyro reads true + bias);
* firmware: MissionNavigationTask, MissionTask, HeadingTask (law "smc") and DepthTask
  exactly as the executive runs them (their ``iterate`` with
  :class:`firmware_sim.bus.Sample` s, in the executive's order); the mission's shaft speed
  goes to the voltage maps; with a station leg MissionDccTask (the DCC holding the point,
  the AR model fitted as hil.runner.dcc_params fits it; ADV 6 Hz with 5 mm/s white noise:
  the vendor's 1 % of the 50 cm/s range) commands the shafts instead.
  No CAN, serial bytes or device emulators (``phoenix-hil run --mission`` has them).
  The flight ends 5 s after the mission does.

Positions: m in the mission's reference frame (x along ``reference_deg``, y to
starboard), the truth relative to the start; true north/east for the plot: (x, y)
rotated by the reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hil.heading_hold import autopilot_design
from hil.mission import Mission

PERIOD_S = 0.125


@dataclass(frozen=True)
class Flight:
    """A flown mission: t (s), truth x, y (m, reference frame), heading (deg true,
    unwrapped), nav x, y (m, the firmware's dead reckoning), rudder (rad), mission leg
    index per tick, the manager's events (dicts) and the depth (m) per tick."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading_deg: np.ndarray
    nav_x: np.ndarray
    nav_y: np.ndarray
    rudder: np.ndarray
    leg: np.ndarray
    events: list[dict[str, Any]]
    depth_m: np.ndarray


def fly(mission: Mission, *, reference_deg: float | None = None, shortest: bool | None = None,
        duration_s: float | None = None, seed: int = 1, current_mps: float = 0.0,
        current_to_deg: float = 0.0, gyro_bias_deg: float = 0.0, depth_m: float = 1.0
        ) -> Flight:
    """Fly ``mission`` (``shortest``/``duration_s`` override the file's) from rest at
    ``depth_m``, heading the reference; module docstring."""
    from firmware_sim.bus import Sample
    from firmware_sim.control.voltage_map import VoltageMap
    from firmware_sim.task import Tick
    from firmware_sim.tasks.depth import DepthTask
    from firmware_sim.tasks.heading import HeadingTask
    from firmware_sim.tasks.mission import MissionDccTask, MissionNavigationTask, MissionTask
    from hil import scenario as scen
    from hil.firmware_params import dcc_params, motor_maps
    from hil.heading_hold import depth_design
    from plant import sixdof as sd

    ref = float(mission.reference_deg if reference_deg is None else reference_deg)
    short = mission.shortest_turn if shortest is None else shortest
    dur = mission.run_duration_s() if duration_s is None else duration_s
    rng = np.random.default_rng(seed)
    ap = autopilot_design()
    dd = depth_design()
    nav = MissionNavigationTask(reference_deg=ref, offset_deg=mission.offset_deg,
                                offset_sign=mission.offset_sign)
    man = MissionTask(**mission.firmware_params(ref))
    hdg = HeadingTask(ap["design"], ap["thrusters"], law="smc", rudder=ap["rudder"],
                      shortest_turn=short, reference_deg=ref, offset_deg=mission.offset_deg,
                      offset_sign=mission.offset_sign)
    dep = DepthTask(dd["design"], dd["thrusters"])
    sc = scen.load(mission.scenario)
    maps = {k: VoltageMap.fit(v["voltages"], v["speeds"], 3, 24.0)
            for k, v in motor_maps(sc).items()}
    station = any(lg.kind == "station" for lg in mission.legs)
    dcc = MissionDccTask(reference_deg=ref, **dcc_params(sc)) if station else None
    a_cur = math.radians(current_to_deg)
    water = sd.steady_current([current_mps * math.cos(a_cur), current_mps * math.sin(a_cur),
                               0.0])
    y = sd.initial_state(down=depth_m, attitude=(0.0, 0.0, math.radians(ref)))
    bus: dict[str, Sample] = {}

    def put(k: int, out: dict[str, Any]) -> None:
        for name, v in out.items():
            old = bus.get(name)
            bus[name] = Sample(v, (old.seq if old else 0) + 2, k, k * PERIOD_S, True)

    def get(name: str) -> Sample:
        return bus.get(name, Sample(None, 0, -1, 0.0, False))

    def run(task, k: int, extra: tuple[str, ...] = ()) -> None:
        tick = Tick(k, k * PERIOD_S, PERIOD_S, 0)
        put(k, task.iterate(tick, {n: get(n) for n in (*task.consumes, *extra)}))

    put(0, {"safety_use": np.ones(4, bool)})
    n_ticks = int(round(dur / PERIOD_S))
    rows = np.empty((n_ticks, 9))
    done_at = None
    for k in range(n_ticks):
        t = k * PERIOD_S
        psi, theta = float(y[sd.PSI]), float(y[sd.THETA])
        if k % 4 == 0:  # DVL 2 Hz, depth cell 2 Hz
            noise = rng.normal(0.0, 0.003, 3)
            put(k, {"dvl_vel_body": y[sd.U:sd.W + 1] + noise, "dvl_valid": True,
                    "depth_m": float(y[sd.DOWN])})
        if k % 4 in (0, 1, 3) and dcc is not None:  # ADV 6 Hz: water relative to the probe
            put(k, {"adv_vel_body": -sd.relative_velocity(y, water[0])
                    + rng.normal(0.0, 0.005, 3)})
        heading_word = round((math.degrees(psi) + gyro_bias_deg) % 360.0, 1) % 360.0
        put(k, {"compass_heading_deg": heading_word,
                "compass_pitch_deg": round(math.degrees(theta), 1)})
        run(nav, k)
        run(man, k)
        if man.manager.state in ("done", "aborted") and done_at is None:
            done_at = t
        if done_at is not None and t > done_at + 5.0:
            rows = rows[:k]
            break
        if dcc is not None:
            run(dcc, k)
        run(hdg, k, HeadingTask.MISSION_CONSUMES)
        run(dep, k)
        n = float(get("n_cmd" if dcc is not None else "mission_n_cmd").value)
        n = 0.0 if not math.isfinite(n) else n
        delta = float(get("rudder_cmd_rad").value)
        plane = float(get("plane_cmd_rad").value)
        volts = [float(maps[s].voltage(n)[0]) for s in ("port", "stbd")]
        act = sd.actuators(*volts, lateral_v=get("thruster_cmd_v").value,
                           vertical_v=get("vthruster_cmd_v").value,
                           rudders_rad=(delta, delta), planes_rad=(plane, plane))
        xy = get("nav_xy").value
        rows[k] = (t, y[sd.NORTH], y[sd.EAST], math.degrees(psi), xy[0], xy[1], delta,
                   get("mission_leg").value, y[sd.DOWN])
        y = sd.step(y, act, water, dt=PERIOD_S, t=t, substeps=2)
    a = math.radians(ref)  # true north/east -> reference frame
    x = rows[:, 1] * math.cos(a) + rows[:, 2] * math.sin(a)
    yy = -rows[:, 1] * math.sin(a) + rows[:, 2] * math.cos(a)
    return Flight(rows[:, 0], x, yy, rows[:, 3], rows[:, 4], rows[:, 5], rows[:, 6],
                  rows[:, 7].astype(int), [e.as_dict() for e in man.manager.events],
                  rows[:, 8])
