"""The 6-DOF vehicle inside the plant process (``World.sixdof``; plant.server's PlantCore).

It owns the 6-DOF state (plant.sixdof), advances it one control period with the actuators
held (motor volts, both tunnel-thruster pairs, the four surfaces) in the world's water, and
turns it into the truth fields the instruments read. Frames and units as plant.sixdof and
drivers.plant_link's ``truth``.

Placement: the station axis is the scenario's (``World.heading_deg`` through
``north_m``/``east_m``); the surge-model view of the state (:meth:`SixDofPlant.surge_view`,
the truth's ``state``) is [X along that axis, u_r through the water, F_port + F_stbd,
n_port, n_stbd], so everything that reads the surge state (summary, plots, drills) reads
the 6-DOF run the same way.

Initial state: the surge-model initial state of the world (X, u_r, F, shaft speeds, e.g.
holding station in the mean current) at the scenario's point and depth, heading along the
station axis, the hull at its static trim (plant.sixdof.trim_attitude) and moving with the
water in sway and heave (relative velocity [u_r, 0, 0] at t = 0).

Start-up compiles the 6-DOF kernel (numba; seconds, or its cache) before the first step.

Water: the world's water field at the hull, sampled at every RK4 stage time: the position
at the start of the period carried along the ground velocity to each stage time
(:meth:`SixDofPlant.stage_water`; within a period the hull moves centimetres). A
synthesised sea (hil.world: plant.world.SeawayWater) answers at that point, so a vehicle
on a mission meets the sea where it is (the encounter frequency omega - k U cos beta); a
recorded sea is the buoy's single point wherever the hull goes. A ``current_step`` fault
adds its delta along the station axis.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from plant import faults as plant_faults
from plant import sixdof
from plant.sixdof import SixDofParams


class SixDofPlant:
    """One 6-DOF vehicle stepped a control period at a time (module docstring).

    ``world``: a plant.world.World with ``sixdof`` set; ``period`` s; ``substeps`` RK4
    steps per period."""

    def __init__(self, world, period: float, substeps: int) -> None:
        self.world, self.period, self.substeps = world, float(period), int(substeps)
        self.base: SixDofParams = world.sixdof
        h = math.radians(world.heading_deg)
        self.axis = np.array([math.cos(h), math.sin(h), 0.0])
        self.origin = np.array([world.north_m, world.east_m])
        self._params_cache: dict[Any, SixDofParams] = {}
        self._current_delta = plant_faults.disturbance(lambda t: (0.0, 0.0), world.faults)
        x, u_r, big_f, n_p, n_s = (float(v) for v in world.initial_state)
        phi, theta = sixdof.trim_attitude(self.base)
        north, east = self.origin + x * self.axis[:2]
        y = sixdof.initial_state(north, east, world.depth_m, (phi, theta, h),
                                 shaft_speeds=(n_p, n_s), thrust=(0.5 * big_f, 0.5 * big_f))
        vel, _ = self.water_ned(0.0, y)
        vfb = sixdof.rotation(y[sixdof.PHI:sixdof.PSI + 1]).T @ vel
        y[sixdof.U:sixdof.W + 1] = vfb + np.array([u_r, 0.0, 0.0])
        self.state = y
        # compile (or load from numba's cache) the kernel now, at start-up, not in the
        # first step a lockstep client times out on
        sixdof.step(y, np.zeros(sixdof.ACTUATOR_SIZE), sixdof.STILL_WATER, self.base,
                    self.period, 0.0, self.substeps)

    def water_ned(self, t: float, y: np.ndarray | None = None):
        """(velocity, acceleration) NED of the water at the hull at ``t`` (s), the
        current-step faults in force included."""
        y = self.state if y is None else y
        vel, acc = self.world.water(t, float(y[sixdof.NORTH]), float(y[sixdof.EAST]),
                                    float(y[sixdof.DOWN]))
        delta = self._current_delta(t)[0]
        vel = np.asarray(vel, float)
        return (vel + delta * self.axis if delta else vel), np.asarray(acc, float)

    def params_for(self, pf: plant_faults.PlantFaults) -> SixDofParams:
        """The 6-DOF parameters with the faults' buoyancy change and battery limit (the
        matrices are computed once per distinct set)."""
        vp = pf.vehicle_params(self.base.vehicle)
        if vp is self.base.vehicle:
            return self.base
        if vp not in self._params_cache:
            self._params_cache[vp] = replace(self.base, vehicle=vp)
        return self._params_cache[vp]

    def advance(self, t: float, actuators: np.ndarray, pf: plant_faults.PlantFaults
                ) -> np.ndarray:
        """Integrate one period from ``t`` (s) with ``actuators`` (10,) held."""
        y0 = self.state
        _, samples = self.stage_water(t, y0)
        self.state = sixdof.step(y0, actuators, samples, self.params_for(pf), self.period,
                                 t, self.substeps, pf.failures, pf.thrust_loss)
        return self.state

    def stage_water(self, t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(stage times (2S+1,) s, [v_f, a_f] NED (2S+1, 6)): the water at the hull's
        position carried along its ground velocity (NED, held over the period) to every
        RK4 stage time t + j h/2, one vectorised call of the world's water field; the
        current-step faults in force added."""
        n = 2 * self.substeps + 1
        tt = t + (0.5 * self.period / self.substeps) * np.arange(n)
        v_ned = sixdof.rotation(y[sixdof.PHI:sixdof.PSI + 1]) @ y[sixdof.U:sixdof.W + 1]
        pos = y[:3] + (tt - t)[:, None] * v_ned
        vel, acc = self.world.water(tt, pos[:, 0], pos[:, 1], pos[:, 2])
        out = np.empty((n, 6))
        out[:, :3], out[:, 3:] = vel, acc
        for j, tj in enumerate(tt.tolist()):
            delta = self._current_delta(tj)[0]
            if delta:
                out[j, :3] += delta * self.axis
        return tt, out

    def heading_deg(self) -> float:
        """True heading (deg, NOT wrapped): psi."""
        return math.degrees(float(self.state[sixdof.PSI]))

    def surge_view(self, vel_ned: np.ndarray) -> tuple[list[float], float]:
        """([X, u_r, F, n_port, n_stbd], u_f): the surge model's quantities of the state
        (module docstring) with the water velocity ``vel_ned`` at the hull."""
        y = self.state
        rt = sixdof.rotation(y[sixdof.PHI:sixdof.PSI + 1]).T
        vfb = rt @ vel_ned
        x = float((y[:2] - self.origin) @ self.axis[:2])
        u_r = float(y[sixdof.U] - vfb[0])
        return ([x, u_r, float(y[sixdof.F_PORT] + y[sixdof.F_STBD]), float(y[sixdof.N_PORT]),
                 float(y[sixdof.N_STBD])], float(vfb[0]))

    def truth_fields(self, vel_ned: np.ndarray, water_depth_m: float) -> dict[str, Any]:
        """The kinematic fields of the wire ``truth`` (drivers.plant_link) for the water
        velocity ``vel_ned`` (NED m/s) at the hull."""
        y = self.state
        rt = sixdof.rotation(y[sixdof.PHI:sixdof.PSI + 1]).T
        ground = y[sixdof.U:sixdof.W + 1]
        state, u_f = self.surge_view(vel_ned)
        return {
            "state": state,
            "position_ned": y[:3].tolist(),
            "heading_deg": self.heading_deg() % 360.0,
            "pitch_deg": math.degrees(float(y[sixdof.THETA])),
            "roll_deg": math.degrees(float(y[sixdof.PHI])),
            "u_f": u_f,
            "ground_velocity_body": ground.tolist(),
            "water_velocity_body": (rt @ vel_ned - ground).tolist(),
            "depth_m": float(y[sixdof.DOWN]),
            "altitude_m": max(water_depth_m - float(y[sixdof.DOWN]), 0.0),
            "rates_body": y[sixdof.P:sixdof.R + 1].tolist(),
        }
