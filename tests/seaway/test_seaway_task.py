"""The online estimator task: bus samples in (ADV words, compass, DVL, depth), the
heading command out - into the dominant waves once its sliding window is full."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.bus import Sample
from firmware_sim.task import Tick
from firmware_sim.tasks.seaway import SeawayHeadingTask

sys.path.insert(0, str(Path(__file__).parent))
import _seas  # noqa: E402

TICK = 0.125


def _drive(task, duration_s=600.0, heading=30.0, compass_valid=True, seed=3):
    sw = _seas.sea(250.0, 10.0, 7.0, 1.0, seed=seed, n_freq=600)
    n = int(duration_s / TICK)
    up, e, nn, _ = _seas.sample(sw, 1.0 / TICK, duration_s, 8.0)
    h = np.radians(heading)
    body = np.stack([nn * np.cos(h) + e * np.sin(h), -nn * np.sin(h) + e * np.cos(h), -up], 1)
    cmds, adv_seq, next_adv = [], 0, 0.0
    adv = Sample(np.zeros(3), 0, -1, 0.0, False)
    for k in range(n):
        t = k * TICK
        if t + 1e-9 >= next_adv:  # the ADV task decodes a word at 6 Hz
            adv_seq += 1
            adv = Sample(body[k], adv_seq, k, t, True)
            next_adv += 1.0 / 6.0
        inputs = {"adv_vel_body": adv,
                  "compass_heading_deg": Sample(heading, k + 1, k, t, compass_valid),
                  "dvl_vel_body": Sample(np.zeros(3), k + 1, k, t, True),
                  "dvl_valid": Sample(True, k + 1, k, t, True),
                  "depth_m": Sample(8.0, k + 1, k, t, True),
                  "dvl_altitude_m": Sample(_seas.WATER_DEPTH - 8.0, k + 1, k, t, True)}
        cmds.append(task.iterate(Tick(k, t, TICK, 0), inputs)["heading_cmd_deg"])
    return np.array(cmds), _seas.truth(sw)[0]


def test_task_turns_the_command_into_the_waves():
    task = SeawayHeadingTask(initial_heading_deg=30.0, window_s=300.0, update_s=30.0)
    cmds, d0 = _drive(task)
    t = np.arange(cmds.size) * TICK
    assert np.all(cmds[t < 299.0] == 30.0)  # nothing before the window is full
    assert task.updates == 10  # at 300, 330, ..., 570 s (the last tick is 599.875 s)
    est = task.last_estimate
    assert est is not None and est.dof >= 16
    assert abs(_seas.angle_diff(cmds[-1], d0)) <= 10.0
    assert cmds[-1] == pytest.approx(est.bulk_from_deg % 360.0)


def test_task_keeps_its_heading_without_a_valid_compass():
    task = SeawayHeadingTask(initial_heading_deg=30.0, window_s=300.0, update_s=30.0)
    cmds, _ = _drive(task, duration_s=400.0, compass_valid=False)
    assert np.all(cmds == 30.0) and task.updates == 0
