"""`phoenix-hil run --realtime`: a short wall-clock run of the full stack holds its 8 Hz
deadlines and reports lateness (10 s in the default suite; 20 s and 60 s marked slow)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from hil.runner import RunConfig, run

sys.path.insert(0, str(Path(__file__).parent))
from _hil_stack import leftovers  # noqa: E402

pytestmark = pytest.mark.timeout(300)


def _realtime(tmp_path: Path, duration: float) -> dict:
    s = run(RunConfig(overrides={"run.duration_s": duration, "run.settle_s": 3.0},
                      mode="realtime", out_dir=tmp_path, plot=False))
    assert leftovers(tmp_path) == []
    if s["deadline_misses"]:  # reported, with the numbers; only the host's may pass
        print(f"realtime: {s['deadline_misses']} missed deadlines, the host's (clock ticks "
              f"with steal): {s['deadline_misses_host']}, {s['steal_in_missed_ms']} ms "
              f"stolen in them; host steal over the run {s['host_steal_ms']} ms; "
              f"{s['deadline_miss_note']}")
    assert s["exit_code"] == 0, s["exit_reason"]
    assert s["mode"] == "realtime"
    ticks = duration / 0.125
    assert abs(s["ticks"] - ticks) <= 2
    assert s["wall_s"] == pytest.approx(duration, abs=0.5)
    clock_missed = s["task_timing"]["clock"]["missed"]
    host_only = clock_missed and clock_missed == s["deadline_misses_host"]
    assert s["deadline_misses"] == 0 or host_only, (
        s["deadline_miss_note"],
        {r: t for r, t in s["task_timing"].items() if t["missed"]})
    for key in ("lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms"):
        assert isinstance(s[key], float) and np.isfinite(s[key]) and s[key] >= 0.0
    # platform-notes: p99 <= 5 ms without SCHED_FIFO (~0.1 ms with it)
    assert s["lateness_p99_ms"] < 5.0
    for dev in ("dvl", "adv", "tcm2"):
        assert s["serial"][dev]["frames_bad"] == 0
        assert s["serial"][dev]["frames_ok"] > 0
    # ADV at 6 Hz paced at 9600 baud 8N2 over the ticking phase (+ the part of the last
    # set-up that streamed before the first tick flushed the line)
    assert 0.9 * 6.0 * duration <= s["serial"]["adv"]["frames_ok"] <= 6.0 * duration + 6
    assert s["can"]["status_lost"] == 0
    assert 0.0 < s["position_std_m"] < 0.5
    assert leftovers(tmp_path) == []
    return s


def test_realtime_10s_no_deadline_misses(tmp_path):
    _realtime(tmp_path, 10.0)


@pytest.mark.slow
def test_realtime_20s_no_deadline_misses(tmp_path):
    _realtime(tmp_path, 20.0)


@pytest.mark.slow
def test_realtime_60s_no_deadline_misses(tmp_path):
    _realtime(tmp_path, 60.0)
