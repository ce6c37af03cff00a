"""`phoenix-hil run` in lockstep: the full stack (plant process, device bridge on ptys,
executive with the Phoenix tasks, CAN over Zenoh) - completion, counters, determinism,
agreement with the in-process study, and nothing left behind."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.logger import read_log
from firmware_sim.rt import CPU_DMA_LATENCY
from hil.runner import RunConfig

sys.path.insert(0, str(Path(__file__).parent))
from _hil_stack import SHORT, leftovers, lockstep_pair, open_paths  # noqa: E402

pytestmark = pytest.mark.timeout(300)

TIMING_KEYS = ("wall_s", "speedup", "startup_s", "plant_endpoint", "log", "plot",
               "lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms", "phases_ms_per_tick",
               "task_timing", "host_steal_ms", "plant_steps", "gc_max_ms", "runner_gc")


@pytest.fixture(scope="module")
def pair():
    """Two lockstep runs of the default scenario, one seed (shared with test_replay)."""
    return lockstep_pair()


def test_run_completes_with_the_documented_summary(pair):
    outs, sums = pair
    s = sums[0]
    assert s["exit_code"] == 0, s["exit_reason"]
    assert s["exit_reason"] == "end of run"
    assert s["mode"] == "lockstep" and s["ticks"] == 240
    for key in ("position_std_m", "ground_velocity_std_mps", "fluid_velocity_std_mps", "drr",
                "rpm_std_norm", "rpm_max_abs", "wall_s", "speedup", "lateness_p50_ms",
                "lateness_p99_ms", "lateness_max_ms"):
        assert isinstance(s[key], float) and np.isfinite(s[key]), key
    assert s["deadline_misses"] == 0
    assert s["faults"] == [] and s["safety_events"] == []
    assert 0.0 < s["position_std_m"] < 0.5  # holds station (free drift leaves metres)
    assert s["pct_time_saturated"] == 0.0  # never at the 800 rpm rail (the clip never acts)
    assert json.loads((outs[0] / "summary.json").read_text())["ticks"] == 240
    assert (outs[0] / "run.png").stat().st_size > 10_000


def test_serial_and_can_counters_match_the_rates(pair):
    s = pair[1][0]
    t_last = (s["ticks"] - 1) * 0.125  # the last tick's sim time
    for dev, rate in (("dvl", 2.0), ("adv", 6.0), ("tcm2", 8.0), ("depth", 2.0),
                      ("leak", 1.0), ("battery", 1.0)):
        c = s["serial"][dev]
        assert abs(c["frames_ok"] - int(t_last * rate + 1e-9)) <= 1, (dev, c)
        assert c["frames_bad"] == 0, (dev, c)
        # the tasks read every streamed byte; the bridge also wrote the set-up dialogue
        assert 0 < c["bytes"] < c["bytes_written"], (dev, c)
    can = s["can"]
    assert can["frames_sent"] == 2 * s["ticks"]
    assert can["status_received"] == 2 * (s["ticks"] - 1)  # one status pair per plant step
    assert can["status_lost"] == 0
    for shaft in ("port", "stbd"):
        cmd = can["plant"]["commands"][shaft]
        assert cmd["lost"] == 0 and cmd["duplicates"] == 0
        assert cmd["received"] >= s["ticks"] - 1


def test_two_runs_one_seed_identical_commands_and_summary(pair):
    outs, sums = pair
    a, b = ({k: v for k, v in s.items() if k not in TIMING_KEYS} for s in sums)
    assert a == b
    la, lb = (read_log(o / "run.mcap") for o in outs)
    assert len(la.ticks) == len(lb.ticks) == 240
    # the compressed log depends only on the inputs: byte for byte the same file
    assert (outs[0] / "run.mcap").read_bytes() == (outs[1] / "run.mcap").read_bytes()
    for ra, rb in zip(la.ticks, lb.ticks, strict=True):
        for f in ("n_cmd", "prop_voltage", "motor_cmd_seq", "dvl_raw", "adv_raw"):
            assert ra[f]["value"] == rb[f]["value"], (ra[f]["tick"], f)
    # the commands move (a frozen output would also be "identical")
    n = np.array([r["n_cmd"]["value"] for r in la.ticks])
    assert np.std(n) * 60 > 10.0


def test_agreement_with_the_in_process_study(pair):
    """Same scenario and seed in process (hil.study) with the flown propulsion chain: the
    position std agrees within 10 % (remaining differences: hil.runner docstring)."""
    from hil import study
    from hil.runner import load_scenario

    s = load_scenario(RunConfig(overrides=dict(SHORT)))
    sim_motor = study.run_summary(s, study.simulate(
        replace(s, vehicle=replace(s.vehicle, propulsion="motor"))))
    hil = pair[1][0]
    err = abs(hil["position_std_m"] - sim_motor["position_std_m"]) / sim_motor["position_std_m"]
    assert err < 0.10, (hil["position_std_m"], sim_motor["position_std_m"])
    # the same sea reached the vehicle
    assert hil["fluid_velocity_std_mps"] == pytest.approx(sim_motor["fluid_velocity_std_mps"],
                                                          rel=0.01)


def test_nothing_left_behind(pair):
    for out in pair[0]:
        assert leftovers(out) == []
    assert all(s["leftover_names"] == [] for s in pair[1])
    # the CPU wake-up latency was held for the run (or the note says why not) and released
    assert all(isinstance(s["cpu_latency_held"], bool) and any(
        n.startswith("CPU wake-up latency " + ("held" if s["cpu_latency_held"] else "not held"))
        for n in s["realtime_notes"]) for s in pair[1])
    assert CPU_DMA_LATENCY not in open_paths()


ADV_GARBAGE = "garbage:target=adv,start_s=5,duration_s=20,rate=0.01"


@pytest.fixture(scope="module")
def garbage_pair(tmp_path_factory):
    """Two lockstep runs (SHORT, one seed) with 1 % of the ADV's bytes bit-flipped
    5-25 s by the device bridge's FaultyDevice."""
    from hil.runner import run

    outs = [tmp_path_factory.mktemp(f"garbage{i}") for i in range(2)]
    return outs, [run(RunConfig(overrides=dict(SHORT), out_dir=o, plot=False,
                                faults=(ADV_GARBAGE,))) for o in outs]


def test_adv_garbage_in_the_bridge_is_rejected_and_station_held(garbage_pair, pair):
    s = garbage_pair[1][0]
    assert s["exit_code"] == 0, s["exit_reason"]
    adv = s["serial"]["adv"]
    assert adv["faults"]["bits_flipped"] > 0
    assert adv["frames_bad"] > 0  # the checksum rejected the corrupted frames
    clean = pair[1][0]["serial"]["adv"]
    assert adv["frames_ok"] + adv["frames_bad"] <= clean["frames_ok"] + 1
    assert adv["frames_ok"] < clean["frames_ok"]  # the bad frames are missing, not decoded
    for other in ("dvl", "tcm2", "depth", "leak", "battery"):  # only the ADV is faulted
        assert s["serial"][other]["frames_bad"] == 0 and "faults" not in s["serial"][other]
    assert s["faults"] == [{"kind": "garbage", "target": "adv", "start_s": 5.0,
                            "duration_s": 20.0, "params": {"rate": 0.01}}]
    assert not any(e.get("cause") == "adv" for e in s["safety_events"])  # never stale
    assert s["position_std_m"] < 0.15  # still holds station
    assert s["commands_digest"] != pair[1][0]["commands_digest"]  # the fault acted


def test_adv_garbage_deterministic_per_seed(garbage_pair):
    a, b = garbage_pair[1]
    assert a["serial"] == b["serial"]
    assert a["commands_digest"] == b["commands_digest"]
    for out in garbage_pair[0]:
        assert leftovers(out) == []
