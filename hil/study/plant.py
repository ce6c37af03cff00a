"""The plant side of the in-process study: how a propeller command reaches the water.

``vehicle.propulsion``:

* ``ideal`` - both shafts turn at the commanded speed n (rev/s) at once: the chapter-V
  model (state [X, u_r, F], :func:`plant.surge.step`).
* ``motor`` - the flown chain: the firmware's per-shaft cubic speed -> voltage maps
  (:class:`firmware_sim.control.voltage_map.VoltageMap`, 24 V limit) turn n into two motor
  voltages, which drive the plant's shaft models (first-order lag, starboard friction; state
  [X, u_r, F, n_port, n_stbd], :func:`plant.vehicle.step`). The maps are fitted, as in
  chapter IV.E, to (voltage, steady shaft speed) pairs measured on the plant's own shafts
  (:func:`plant.propulsion.steady_shaft_speed` over 0.5 V steps up to 24 V, outside the
  breakaway band) - nothing typed in.

Both step a batch (first axis) with the command held over the tick (zero-order hold).
"""

from __future__ import annotations

import numpy as np

from hil.scenario import Scenario
from hil.world import shaft_bench, surge_params, vehicle_params


def fitted_voltage_maps(shafts) -> tuple:
    """(port, starboard) VoltageMaps fitted to bench data of the plant's ``shafts``
    (:func:`hil.world.shaft_bench`)."""
    from firmware_sim.control.voltage_map import VoltageMap

    return tuple(VoltageMap.fit(v, n, degree=3, v_limit=sp.voltage_limit)
                 for (v, n), sp in zip(shaft_bench(shafts), shafts, strict=True))


class IdealPlant:
    """Surge model with the commanded speed on both shafts."""

    size = 3

    def __init__(self, s: Scenario, substeps: int):
        self.p = surge_params(s)
        self.substeps = substeps

    def initial(self, batch: int, x0: float, u_c: float, held: np.ndarray) -> np.ndarray:
        """At x0; runs in ``held`` hold station in the along-hull current u_c (m/s)."""
        from plant import surge

        state = np.zeros((batch, self.size))
        state[:, 0] = x0
        if held.any():
            hp = surge.holding_point(u_c, self.p)
            state[held, 1], state[held, 2] = hp.u_r, hp.thrust
        return state

    def step(self, state, n, t: float, dt: float, dist) -> np.ndarray:
        from plant import surge

        shafts = np.repeat(np.asarray(n, float)[:, None], 2, axis=1)
        return surge.step(state, shafts, t, dt, dist, self.p, substeps=self.substeps)

    def faulted_step(self, state, n, t: float, dt: float, dist, mods) -> np.ndarray:
        """:meth:`step` with the physical faults in force at ``t`` (``mods``:
        :func:`plant.faults.at`): a stopped or weakened shaft, changed hull parameters, and
        a low battery bounding the commanded shaft speeds."""
        from plant import surge

        shafts = np.repeat(np.asarray(n, float)[:, None], 2, axis=1)
        if mods.battery_v is not None:
            limit = mods.max_shaft_speeds()
            shafts = np.clip(shafts, -limit, limit)
        return surge.step(state, shafts, t, dt, dist, mods.surge_params(self.p),
                          substeps=self.substeps, thrust_factor=mods.thrust_factors())

    def shaft_speeds(self, state: np.ndarray, n: np.ndarray) -> np.ndarray:
        """(B, 2) shaft speeds, rev/s: both shafts at the command ``n`` (B,)."""
        return np.repeat(np.asarray(n, float)[:, None], 2, axis=1)


class MotorPlant(IdealPlant):
    """Surge model + two motor-driven shafts behind the firmware's voltage maps."""

    size = 5

    def __init__(self, s: Scenario, substeps: int):
        super().__init__(s, substeps)
        self.vp = vehicle_params(s)
        self.maps = fitted_voltage_maps(self.vp.shafts)

    def initial(self, batch: int, x0: float, u_c: float, held: np.ndarray) -> np.ndarray:
        from plant import vehicle

        state = np.zeros((batch, self.size))
        state[:, 0] = x0
        if held.any():
            hold, _ = vehicle.holding_state(u_c, self.vp, x0)
            state[held] = hold
        return state

    def voltages(self, n) -> np.ndarray:
        """(B, 2) motor voltages [port, starboard] (V, clipped at the drive limit)."""
        return np.stack([m.voltage(n)[0] for m in self.maps], axis=-1)

    def step(self, state, n, t: float, dt: float, dist) -> np.ndarray:
        from plant import vehicle

        return vehicle.step(state, self.voltages(n), t, dt, dist, self.vp,
                            substeps=self.substeps)

    def faulted_step(self, state, n, t: float, dt: float, dist, mods) -> np.ndarray:
        """:meth:`step` with the physical faults in force (``mods``, :func:`plant.faults.at`)
        applied to the drive chain and hull (the battery through the motor voltages)."""
        from plant import vehicle

        return vehicle.step(state, self.voltages(n), t, dt, dist, substeps=self.substeps,
                            **mods.step_kwargs(self.vp))

    def shaft_speeds(self, state: np.ndarray, n: np.ndarray) -> np.ndarray:
        """(B, 2) shaft speeds, rev/s: the plant's own [n_port, n_stbd] states."""
        return state[:, 3:5]


def make_plant(s: Scenario) -> IdealPlant:
    """The plant adapter of ``s.vehicle.propulsion``."""
    if s.vehicle.propulsion == "motor":
        return MotorPlant(s, s.run.plant_substeps)
    return IdealPlant(s, s.run.plant_substeps)
