"""Every fault kind x target the fault model accepts is applied somewhere: the runner routes
it to a part of the stack whose applier lists that kind for that target. (A kind that was
accepted and applied nowhere - lost_comms once - would pass every parse test and do
nothing.)"""

from __future__ import annotations

from drivers.fault_injection import BYTE_KINDS, TARGET_OF_DEVICE, TRUTH_KINDS
from firmware_sim.task_faults import KINDS as TASK_KINDS
from firmware_sim.tasks.motor import CAN_KINDS
from hil import faults
from hil.device_bridge import TruthLink
from hil.fault_routes import route_faults
from plant.faults import KINDS as PLANT_KINDS


def _pairs():
    for kind, (targets, _) in faults.KINDS.items():
        for target in targets:
            yield kind, ("task.dcc" if target == faults.TASKS else target)


def test_every_accepted_kind_and_target_reaches_an_applier():
    devices = set(TARGET_OF_DEVICE.values())
    unapplied = []
    for kind, target in _pairs():
        extra = ",bias=1" if kind == "wrong" else ""  # a wrong fault must change something
        r = route_faults(faults.plan(cli=[f"{kind}:target={target}{extra}"]))
        if r.plant:
            ok = kind in PLANT_KINDS
        elif r.tasks:
            ok = kind in TASK_KINDS
        elif r.can:
            ok = kind in CAN_KINDS
        elif r.operator:
            ok = kind == "lost_comms"
        elif r.bridge:
            ok = (target in devices and kind in BYTE_KINDS + TRUTH_KINDS) or (
                target == "plant_link" and kind in TruthLink.KINDS)
        else:
            ok = False
        if not ok:
            unapplied.append(f"{kind}@{target}")
    assert unapplied == []
    assert len(list(_pairs())) > 40
