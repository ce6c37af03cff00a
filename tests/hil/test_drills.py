"""The fault drills: each drill's expectations asserted on measured numbers, the rule that a
fault without effect fails its drill, per-seed determinism, and the CLI's exit codes.

Long drills (600 s in-process runs, full-stack runs) are marked slow."""

from __future__ import annotations

import functools
import json
import subprocess
import sys

import numpy as np
import pytest

from hil import drills
from hil.drills import inprocess
from hil.faults import FaultPlan, plan

CLI = [sys.executable, "-c", "import sys; from hil.cli import main; sys.exit(main())"]


def _checks(r: drills.DrillResult) -> dict[str, drills.Check]:
    return {c.expectation: c for c in r.checks}


def _assert_passed(r: drills.DrillResult) -> None:
    bad = [f"{c.expectation}: {c.measured}" for c in r.checks if not c.passed]
    assert r.passed, f"{r.drill} ({r.mode}) failed: {bad}; measured {r.measured}"


# ---------------------------------------------------------------- fast


def test_device_drills_pass() -> None:
    for r in (drills.adv_garbage(), drills.compass_stuck()):
        assert r.mode == "device"
        _assert_passed(r)
    r = drills.adv_garbage()
    assert r.measured["frames_bad"] > 10 and r.measured["bits_flipped"] > 50


def test_device_drill_fails_when_its_fault_does_nothing() -> None:
    r = drills.adv_garbage(rate=1e-9)
    assert not _checks(r)["fault took effect: frames rejected by the checksum > 0"].passed


def test_inprocess_drill_fails_when_its_fault_barely_acts() -> None:
    r = drills.dvl_dropout(start_s=100.0, duration_s=30.0, run_s=101.0)  # 1 s of dropout
    assert not r.passed
    assert not _checks(r)["monitor degrades within 2.5 s (stale DVL)"].passed


def test_inprocess_loop_deterministic_per_seed_and_faults_change_it() -> None:
    s = drills._scenario(3, **{"run.duration_s": 90.0, "run.settle_s": 10.0})
    fp = plan(cli=["intermittent:target=adv,p=0.5,start_s=20",
                   "thrust_loss:target=shaft_port,fraction=0.5,start_s=30"])
    a = drills.simulate_faulted(s, fp, [3])
    b = drills.simulate_faulted(s, fp, [3])
    c = drills.simulate_faulted(s, fp, [4])
    clean = drills.simulate_faulted(s, FaultPlan(), [3])
    assert np.array_equal(a.n, b.n) and np.array_equal(a.x, b.x)
    assert not np.array_equal(a.n, c.n)
    early = a.t < 20.0
    assert np.array_equal(a.n[:, early], clean.n[:, early])  # nothing before the first fault
    assert not np.array_equal(a.n, clean.n)
    fused = a.fused["u_r"][0, a.t >= 20.0].mean() / clean.fused["u_r"][0, a.t >= 20.0].mean()
    assert 0.35 < fused < 0.65  # half the ADV samples dropped


def test_inprocess_loop_refuses_faults_it_cannot_represent() -> None:
    s = drills._scenario(1, **{"run.duration_s": 70.0})
    for spec, name in (("garbage:target=adv", "garbage@adv"),
                       ("off:target=compass", "off@compass"),
                       ("task_crash:target=task.dcc", "task_crash@task.dcc")):
        with pytest.raises(ValueError, match=name):
            drills.simulate_faulted(s, plan(cli=[spec]), [1])


def test_leak_abort_and_drive_home_short() -> None:
    r = drills.leak(at_s=80.0, override_s=110.0, run_s=250.0)
    _assert_passed(r)
    assert [e["action"] for e in r.safety_events] == ["abort", "override", "drive_home"]


@pytest.mark.parametrize("drill", ["leak", "low-battery"])
def test_abort_checks_measure_the_firmware_gate(drill, monkeypatch) -> None:
    """The zero-thrust checks read the firmware's safety gate output, not a zero the
    harness writes: a gate that lets the law's command through fails them."""
    import firmware_sim.safety

    def leaky(command, thrust_ok):
        return np.asarray(command, float)

    monkeypatch.setattr(firmware_sim.safety, "gate_thrust", leaky)
    if drill == "leak":
        r = drills.leak(at_s=80.0, override_s=110.0, run_s=120.0)
        label = "firmware command during the abort (safety gate out): max |n| < 1e-09 rev/s"
    else:
        r = inprocess.low_battery(at_s=80.0, run_s=110.0)
        label = "firmware command after the abort (safety gate out): max |n| < 1e-09 rev/s"
    check = _checks(r)[label]
    assert not check.passed and check.measured > 0.1


def test_cli_unknown_drill_exits_2_naming_it() -> None:
    p = subprocess.run([*CLI, "drills", "no-such-drill"], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 2 and "no-such-drill" in p.stderr


def test_cli_table_json(tmp_path) -> None:
    out = tmp_path / "d.json"
    p = subprocess.run([*CLI, "drills", "compass-stuck", "heading-shortest-turn", "--json",
                        str(out), "--inprocess"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "compass-stuck" in p.stdout and "heading-shortest-turn" in p.stdout
    # stderr says which drill runs and how many remain
    assert "drills: 1/2 compass-stuck running (1 remaining)" in p.stderr
    assert "drills: 2/2 heading-shortest-turn running (0 remaining)" in p.stderr
    d = json.loads(out.read_text())
    assert d["failed"] == [] and drills.MISSING == {}
    cs, hd = d["drills"]
    # --inprocess: compass-stuck's explicit device-level fallback (default: lockstep)
    assert cs["passed"] and cs["mode"] == "device" and cs["faults"][0]["kind"] == "stuck"
    assert hd["passed"] and hd["mode"] == drills.FALLBACK
    assert (hd["faults"][0]["kind"], hd["faults"][0]["target"]) == ("wrong", "compass")


def test_heading_shortest_turn_drill() -> None:
    r = drills.run_drill("heading-shortest-turn", mode="inprocess")
    _assert_passed(r)
    m = r.measured
    for start, cmd in drills.HEADING_TURNS_DEG:
        tag = f"{start:g}->{cmd:g}"
        assert m[f"long_arc_excursion_deg_{tag}"] < 0.5  # the vehicle never backs off
        # a 20 deg turn at the saturated rate (7.2 deg/s) takes 2.8 s; within 2 deg well
        # inside the 47 s the 340 deg long way needs
        assert 1.0 < m[f"t_reach_over_short_slew_{tag}"] < 5.0
    assert m["steady_error_deg_uncorrected"] == pytest.approx(-5.0, abs=0.3)
    assert m["steady_error_deg_sign_error"] == pytest.approx(-10.0, abs=0.3)
    assert abs(m["steady_error_deg_corrected"]) < 0.3
    r2 = drills.heading_shortest_turn(seed=1)
    assert r2.measured == m  # deterministic per seed


def test_heading_drill_fails_with_the_wrap_removed(monkeypatch) -> None:
    from firmware_sim.control import heading

    monkeypatch.setattr(heading, "wrap_deg", lambda a: np.asarray(a, float))
    r = drills.run_drill("heading-shortest-turn", mode="inprocess")
    assert not r.passed
    turn_checks = [c for c in r.checks if "->" in c.expectation]
    assert len(turn_checks) == 6 and not any(c.passed for c in turn_checks)
    assert r.measured["long_arc_excursion_deg_350->10"] > 90.0  # it went the long way


def test_heading_drill_fails_when_the_compass_fault_does_not_reach_the_loop(monkeypatch
                                                                          ) -> None:
    from drivers.fault_injection import FaultyDevice

    monkeypatch.setattr(FaultyDevice, "faulted_truth", lambda self, truth: truth)
    r = drills.run_drill("heading-shortest-turn", mode="inprocess")
    c = _checks(r)
    assert not r.passed
    assert not c["fault took effect: |true heading error| uncorrected / bias > 0.8"].passed
    assert not c["correct-sign offset correction: |true heading error| < 0.5 deg"].passed


# ---------------------------------------------------------------- short full-stack drills


def test_dvl_dropout_stack_short() -> None:
    r = drills.run_drill("dvl-dropout", start_s=20.0, duration_s=20.0, run_s=60.0)
    assert r.mode == "lockstep"
    _assert_passed(r)
    assert [(e["cause"], e["action"]) for e in r.safety_events] == [
        ("dvl", "degrade"), ("dvl", "recovered")]
    assert r.measured["dvl_samples_in_window"] == 0


def test_adv_garbage_stack_short() -> None:
    r = drills.run_drill("adv-garbage", start_s=10.0, duration_s=20.0)
    assert r.mode == "lockstep"
    _assert_passed(r)
    assert r.measured["frames_bad"] > 10 and r.measured["bits_flipped"] > 10


def test_adv_garbage_stack_fails_when_its_fault_does_nothing() -> None:
    r = drills.run_drill("adv-garbage", start_s=10.0, duration_s=5.0, rate=1e-9)
    assert r.mode == "lockstep"
    assert r.measured["bits_flipped"] == 0
    assert not _checks(r)["fault took effect: ADV frames rejected by the checksum (serial "
                          "counters) > 0"].passed


@pytest.mark.parametrize("name, kw, events", [
    ("compass-stuck", {"start_s": 15.0, "duration_s": 15.0},
     [("compass", "degrade"), ("compass", "recovered")]),
    ("leak", {"at_s": 15.0, "override_s": 45.0, "run_s": 90.0},
     [("leak", "abort"), ("leak", "override"), ("leak", "drive_home")]),
    ("low-battery", {"at_s": 15.0, "run_s": 40.0},
     [("low_battery", "warn"), ("low_battery", "abort")]),
])
def test_stack_drill_short(name: str, kw: dict, events: list) -> None:
    r = drills.run_drill(name, **kw)
    assert r.mode == "lockstep"
    _assert_passed(r)
    assert [(e["cause"], e["action"]) for e in r.safety_events] == events


# ---------------------------------------------------------------- slow (600 s runs, stack)


@functools.cache
def _stack_failed_shaft() -> drills.DrillResult:
    return drills.run_drill("failed-shaft")


@functools.cache
def _inprocess_failed_shaft() -> drills.DrillResult:
    return drills.run_drill("failed-shaft", mode="inprocess")


@pytest.mark.slow
@pytest.mark.parametrize("which", ["stack", "inprocess"])
def test_failed_shaft_holds_station(which: str) -> None:
    r = _stack_failed_shaft() if which == "stack" else _inprocess_failed_shaft()
    assert r.mode == ("lockstep" if which == "stack" else drills.FALLBACK)
    c = _checks(r)
    bad = {k: v.measured for k, v in c.items() if not v.passed}
    assert bad == {}, bad
    assert any(k.startswith("fault took effect") for k in c)


@pytest.mark.slow
@pytest.mark.parametrize("which", ["stack", "inprocess"])
def test_failed_shaft_drr_below_0_8_on_harbor(which: str) -> None:
    """On the harbour sea fitted to this very run (hil.harbour) the DRR check passes
    (validate --only trial: 0.34 full stack, seed 1; published 0.5508)."""
    r = _stack_failed_shaft() if which == "stack" else _inprocess_failed_shaft()
    if which == "stack":
        assert r.note.startswith("harbor;")  # the sea the drill flew
    assert _checks(r)["DRR < 0.8"].passed, _checks(r)["DRR < 0.8"].measured


@pytest.mark.slow
def test_failed_shaft_stack_agrees_with_inprocess() -> None:
    a, b = _stack_failed_shaft().measured, _inprocess_failed_shaft().measured
    assert a["position_std_m"] == pytest.approx(b["position_std_m"], rel=0.10)
    assert a["drr"] == pytest.approx(b["drr"], rel=0.10)


@pytest.mark.slow
@pytest.mark.parametrize("name, kw", [
    ("adv-noise", {}), ("adv-noise", {"mode": "inprocess"}),
    ("current-step", {}), ("current-step", {"mode": "inprocess"}),
    ("dvl-dropout", {}), ("dvl-dropout", {"mode": "inprocess"}),
    ("adv-garbage", {}), ("compass-stuck", {}), ("leak", {}), ("leak", {"mode": "inprocess"}),
    ("low-battery", {}), ("low-battery", {"mode": "inprocess"})])
def test_drill_passes(name: str, kw: dict) -> None:
    r = drills.run_drill(name, **kw)
    assert r.mode == ("lockstep" if name in drills.BOTH and not kw else drills.FALLBACK)
    _assert_passed(r)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["plant-link-loss", "task-crash", "task-hang"])
def test_process_drill(name: str, tmp_path) -> None:
    from firmware_sim.bus import pid_alive

    r = drills.run_drill(name, out_dir=tmp_path)
    assert r.mode == "lockstep"
    _assert_passed(r)
    pids = json.loads((tmp_path / "pids.json").read_text())
    mine = [pids["plant"], pids["bridge"], *pids["executive"].values()]
    assert [p for p in mine if p and pid_alive(p)] == [], "processes left behind"


@pytest.mark.parametrize("spec, culprit", [
    ("explode:x=1", "unknown fault kind 'explode'"),
    ("off:target=nowhere", "unknown target 'nowhere'"),
    ("leak:volume=3", "unknown key(s) volume"),
    ("leak:start_s=-5", "start_s must be >= 0"),
    ("garbage:target=adv", "cannot run in the in-process loop"),
])
def test_cli_bad_fault_exits_2_naming_it(spec: str, culprit: str) -> None:
    p = subprocess.run([*CLI, "drills", "leak", "--fault", spec], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and culprit in p.stderr and "--fault" in p.stderr, p.stderr
