"""Physical faults as modifications of the plant's inputs (pure functions, no state).

Given the sim time ``t`` (s) and the run's faults, :func:`at` returns the
:class:`PlantFaults` in force: per-shaft :class:`~plant.propulsion.ShaftFailure` and
thrust-loss fraction [port, starboard], the along-hull current offset (m/s, positive
ahead), the net-buoyancy change (N, positive = more buoyant), the leak flag and the
battery voltage (V). Their effect on :func:`plant.vehicle.step` (or on
:func:`plant.surge.step` for the ideal-propulsion plant) is applied with
:meth:`PlantFaults.step_kwargs` / :meth:`PlantFaults.thrust_factors` and
:func:`disturbance`:

* ``shaft_stopped`` / ``shaft_freewheel``: the shaft's failure (no thrust; stopped has
  n_ss = 0, freewheel spins unloaded);
* ``thrust_loss`` (``fraction``): the shaft keeps 1 - fraction of its thrust; several on
  one shaft combine as the product of what each leaves;
* ``current_step`` (``delta_mps``): added to u_f at every RK4 stage time while active
  (the velocity steps; the impulse of its derivative is not applied);
* ``buoyancy_change`` (``delta_n``): added to SurgeParams.net_buoyancy_n, which changes
  the buoyancy-mismatch gain k_b on du_f/dt (the surge model has no vertical force);
* ``low_battery`` (``voltage_v``): the drive cannot exceed the battery, so each shaft's
  voltage_limit becomes min(limit, voltage_v) (the lowest of several faults wins);
* ``leak``: only a flag, published in the instruments' truth for the leak detector.

Faults are duck-typed: anything with ``kind``, ``target``, ``params`` (mapping) and
``active(t)`` (e.g. :class:`hil.faults.FaultSpec`; plant/ never imports hil/). Faults of
other kinds are ignored here. Between control ticks the caller evaluates :func:`at` at
the step's start time: a fault switches on at the first step starting at or after its
start_s (the current step at the exact stage time).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from plant import propulsion
from plant.propulsion import ShaftFailure
from plant.surge import Disturbance, SurgeParams
from plant.vehicle import VehicleParams

SHAFT_INDEX = {"shaft_port": 0, "shaft_stbd": 1}
KINDS = ("shaft_stopped", "shaft_freewheel", "thrust_loss", "current_step",
         "buoyancy_change", "leak", "low_battery")
"""The fault kinds this module applies."""


class Fault(Protocol):
    kind: str
    target: str
    params: Any

    def active(self, t: float) -> bool: ...


@dataclass(frozen=True)
class PlantFaults:
    """The physical faults in force at one instant (see the module docstring).
    ``battery_v`` None: nominal battery."""

    failures: tuple[ShaftFailure, ShaftFailure] = (ShaftFailure.NONE, ShaftFailure.NONE)
    thrust_loss: tuple[float, float] = (0.0, 0.0)
    current_offset_mps: float = 0.0
    buoyancy_delta_n: float = 0.0
    leak: bool = False
    battery_v: float | None = None

    @property
    def nominal(self) -> bool:
        return self == PlantFaults()

    def thrust_factors(self) -> np.ndarray:
        """Per-shaft thrust factor [port, starboard] in [0, 1]."""
        return propulsion.thrust_factors(self.failures, self.thrust_loss)

    def surge_params(self, base: SurgeParams) -> SurgeParams:
        """``base`` with the buoyancy change applied."""
        if self.buoyancy_delta_n == 0.0:
            return base
        return replace(base, net_buoyancy_n=base.net_buoyancy_n + self.buoyancy_delta_n)

    def vehicle_params(self, base: VehicleParams) -> VehicleParams:
        """``base`` with the buoyancy change and the battery's voltage limit applied."""
        out = replace(base, surge=self.surge_params(base.surge)) \
            if self.buoyancy_delta_n else base
        if self.battery_v is not None:
            lim = self.battery_v
            out = replace(out, port=_limited(out.port, lim), starboard=_limited(out.starboard, lim))
        return out

    def step_kwargs(self, base: VehicleParams | None = None) -> dict[str, Any]:
        """Keyword arguments ``params``, ``failures``, ``thrust_loss`` for
        :func:`plant.vehicle.step` (combine with :func:`disturbance` for the current)."""
        base = VehicleParams() if base is None else base
        return {"params": self.vehicle_params(base), "failures": self.failures,
                "thrust_loss": self.thrust_loss}

    def max_shaft_speeds(self, base: VehicleParams | None = None) -> np.ndarray:
        """Highest steady shaft speed (rev/s) each shaft reaches at its voltage limit under
        these faults: the bound an ideal-propulsion plant (shafts at the commanded speed)
        must respect on a low battery. 0 for a stopped shaft."""
        p = self.vehicle_params(VehicleParams() if base is None else base)
        return np.array([float(propulsion.steady_shaft_speed(s.voltage_limit, s, f))
                         for s, f in zip(p.shafts, self.failures, strict=True)])

    def truth_overrides(self) -> dict[str, Any]:
        """Fields of :class:`drivers.truth.InstrumentTruth` the faults set (leak, battery_v)."""
        out: dict[str, Any] = {"leak": self.leak}
        if self.battery_v is not None:
            out["battery_v"] = self.battery_v
        return out


def _limited(shaft: propulsion.ShaftParams, volts: float) -> propulsion.ShaftParams:
    return replace(shaft, voltage_limit=min(shaft.voltage_limit, volts))


def at(t: float, faults: Iterable[Fault]) -> PlantFaults:
    """The :class:`PlantFaults` in force at time ``t`` (s)."""
    failures = [ShaftFailure.NONE, ShaftFailure.NONE]
    keep = [1.0, 1.0]
    current = buoy = 0.0
    leak = False
    battery: float | None = None
    for f in faults:
        if f.kind not in KINDS or not f.active(t):
            continue
        if f.kind in ("shaft_stopped", "shaft_freewheel", "thrust_loss"):
            i = _shaft(f)
            if f.kind == "thrust_loss":
                keep[i] *= 1.0 - float(f.params["fraction"])
            elif failures[i] is ShaftFailure.NONE or f.kind == "shaft_stopped":
                failures[i] = ShaftFailure.STOPPED if f.kind == "shaft_stopped" \
                    else ShaftFailure.FREEWHEEL  # a stopped shaft outranks a freewheeling one
        elif f.kind == "current_step":
            current += float(f.params["delta_mps"])
        elif f.kind == "buoyancy_change":
            buoy += float(f.params["delta_n"])
        elif f.kind == "leak":
            leak = True
        elif f.kind == "low_battery":
            v = float(f.params["voltage_v"])
            battery = v if battery is None else min(battery, v)
    loss = (1.0 - keep[0], 1.0 - keep[1])
    return PlantFaults(tuple(failures), loss, current, buoy, leak, battery)


def _shaft(f: Fault) -> int:
    try:
        return SHAFT_INDEX[f.target]
    except KeyError:
        raise ValueError(f"{f.kind}: target {f.target!r} is not a shaft; known: "
                         f"{', '.join(SHAFT_INDEX)}") from None


def disturbance(base: Disturbance, faults: Iterable[Fault]) -> Disturbance:
    """``base`` with every active ``current_step``'s delta_mps added to u_f at the sample
    time (the acceleration is left as it is). Returns ``base`` itself without such faults."""
    steps = [f for f in faults if f.kind == "current_step"]
    if not steps:
        return base

    def faulted(t: float):
        u_f, a_f = base(t)
        delta = math.fsum(float(f.params["delta_mps"]) for f in steps if f.active(t))
        return (u_f + delta if delta else u_f), a_f

    return faulted
