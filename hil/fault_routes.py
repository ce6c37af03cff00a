"""A run's fault plan routed to where each fault acts: the plant (physical kinds), the
device bridge (device and plant-link kinds, as ``--fault`` strings), the executive's tasks
(``task.<name>``), the motor task's CAN bus (``can``) and the operator (``comms``); and the
executive configuration with the task and CAN faults applied (:func:`with_faults`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hil.children import HilError, toml_literal


def fault_arg(f: Any) -> str:
    """A FaultSpec as a ``--fault KIND:key=value,...`` string (hil.faults.parse_cli reads it
    back to the same spec): how the run's whole plan reaches the device bridge."""
    items = [f"target={f.target}", f"start_s={f.start_s!r}"]
    if f.duration_s is not None:
        items.append(f"duration_s={f.duration_s!r}")
    items += [f"{k}={toml_literal(v)}" for k, v in f.params.items()]
    return f"{f.kind}:{','.join(items)}"


@dataclass(frozen=True)
class FaultRoutes:
    """Where each fault of a run goes (:func:`route_faults`): ``plant`` the kinds the plant
    applies, ``bridge`` everything else as ``--fault`` strings (the device bridge applies
    the device kinds and ignores the rest), ``tasks`` the ``task.<name>`` faults,
    ``can`` the ``can`` link's faults (the motor task's FaultyBus), ``operator`` the
    ``comms`` faults (lost_comms: the runner, playing the operator's station over the radio
    modem, cannot reach the vehicle while one is active)."""

    plant: tuple[Any, ...]
    bridge: tuple[str, ...]
    tasks: tuple[Any, ...]
    can: tuple[Any, ...]
    operator: tuple[Any, ...] = ()


def route_faults(fp: Any) -> FaultRoutes:
    """Split a FaultPlan by where it acts (:class:`FaultRoutes`)."""
    from firmware_sim.task_faults import TARGET_PREFIX
    from plant.faults import KINDS as PLANT_KINDS

    faults = tuple(fp)
    return FaultRoutes(
        plant=tuple(f for f in faults if f.kind in PLANT_KINDS),
        bridge=tuple(fault_arg(f) for f in faults if f.kind not in PLANT_KINDS
                     and not f.target.startswith(TARGET_PREFIX)
                     and f.target not in ("can", "comms")),
        tasks=tuple(f for f in faults if f.target.startswith(TARGET_PREFIX)),
        can=tuple(f for f in faults if f.target == "can"),
        operator=tuple(f for f in faults if f.target == "comms"))


def with_faults(config: Any, routes: FaultRoutes, seed: int, mode: str) -> Any:
    """The executive configuration with the run's task and CAN faults: ``task.<name>``
    faults on that TaskSpec (refused, naming the fault: a task that is not configured, e.g.
    the logger without a log; ``slow`` on a serial sensor task in lockstep, whose byte
    contract - exactly this tick's bytes - a skipped run would break for good); ``can``
    faults as the motor task's ``can_faults`` (FaultSpec dicts) with ``fault_seed`` = the
    run seed (its FaultyBus generator). Uses ``dataclasses.replace`` on the config."""
    import inspect

    from firmware_sim.computers import ConfigError, class_path, load_class
    from firmware_sim.tasks.serial_sensor import SerialSensorTask

    specs = {t.name: t for c in config.computers for t in c.tasks}
    for f in routes.tasks:
        name = f.target.split(".", 1)[1]
        spec = specs.get(name)
        if spec is not None and f.kind == "slow" and mode == "lockstep" and issubclass(
                load_class(class_path(spec.cls)), SerialSensorTask):
            raise HilError(f"fault {f.label()}: slow on the serial sensor task {name!r} is "
                           f"not representable in lockstep (it reads exactly each tick's "
                           f"bytes; a skipped run would leave them behind for good); run "
                           f"it in realtime")
    try:
        config = config.with_task_faults(routes.tasks)
    except ConfigError as exc:
        raise HilError(str(exc)) from None
    if routes.can:
        motor = specs.get("motor")
        if motor is None:
            raise HilError("can faults: the executive has no motor task")
        takes = inspect.signature(load_class(class_path(motor.cls))).parameters
        if "can_faults" not in takes:  # a motor task without a CAN fault layer: refused
            raise HilError(f"fault {routes.can[0].label()}: this motor task "
                           f"({class_path(motor.cls)}) takes no can_faults")
        config = config.with_task("motor", params={
            **motor.params, "can_faults": [f.as_dict() for f in routes.can],
            "fault_seed": int(seed)})
    return config
