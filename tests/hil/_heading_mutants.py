"""Test doubles for the full-stack heading drill, loaded by the executive's task processes
(``heading.autopilot = "_heading_mutants:NoWrapHeadingTask"``, with this folder on
PYTHONPATH and sys.path): the heading autopilot with the shortest-turn wrap patched out.
Importing this module changes nothing; the patch lives inside the task's own iterate."""

from __future__ import annotations

from unittest import mock

import numpy as np

from firmware_sim.control import heading as ap
from firmware_sim.tasks.heading import HeadingTask


def _unwrapped_error_deg(command_deg, heading_deg):
    return np.asarray(command_deg, float) - np.asarray(heading_deg, float)


class NoWrapHeadingTask(HeadingTask):
    """HeadingTask whose error is command - heading, unwrapped (350 -> 10 is -340 deg)."""

    def iterate(self, tick, inputs):
        with mock.patch.object(ap, "heading_error_deg", _unwrapped_error_deg):
            return super().iterate(tick, inputs)
