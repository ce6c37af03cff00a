"""Executive-task faults through the runner (one fault plan routed by target) and the task
drills (task-crash, task-hang, task-slow) on the full stack. Short lockstep runs in the
default suite; task-hang (waits for the executive's 10 s lockstep timeout) and realtime are
slow."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

from drivers.fault_injection import FaultSpec
from hil import drills, faults
from hil.children import HilError
from hil.drills.tasks import expected_overrun_abort_s, expected_overruns, overrun_ticks
from hil.fault_routes import fault_arg, route_faults, with_faults
from hil.runner import RunConfig, run

sys.path.insert(0, str(Path(__file__).parent))
from _hil_stack import leftovers  # noqa: E402

pytestmark = pytest.mark.timeout(300)


def _phoenix(mode: str = "lockstep", log: str | None = None):
    from firmware_sim.phoenix import phoenix_config
    from firmware_sim.tasks.serial_sensor import LINK_NAMES

    return phoenix_config(mode=mode, ports={n: "loop://" for n in LINK_NAMES}, dcc={},
                          motor={"maps": {}}, log=log)


def _spec(config, name: str):
    return next(t for c in config.computers for t in c.tasks if t.name == name)


def test_every_kind_round_trips_through_its_fault_string():
    """How the whole plan reaches the device bridge: FaultSpec -> --fault string -> the same
    FaultSpec."""
    for kind, (targets, _) in faults.KINDS.items():
        for target in {targets[0], targets[-1]}:
            target = "task.dcc" if target == faults.TASKS else target
            extra = {"bias": 0.5, "scale": 2.0, "sign": True} if kind == "wrong" else {}
            f = faults.make({"kind": kind, "target": target, "start_s": 12.5,
                             "duration_s": 3.0, **extra})
            back = faults.parse_cli(fault_arg(f))
            assert back.as_dict() == f.as_dict(), fault_arg(f)
    perm = faults.make({"kind": "leak", "start_s": 70})
    assert faults.parse_cli(fault_arg(perm)).duration_s is None


def test_faults_routed_by_target():
    fp = faults.plan(cli=["shaft_stopped:target=shaft_stbd,start_s=5",
                          "garbage:target=adv,rate=0.02", "task_crash:target=task.dcc,start_s=9",
                          "slow:target=task.navigation,delay_s=0.3", "off:target=can",
                          "off:target=plant_link,start_s=4"])
    r = route_faults(fp)
    assert [f.kind for f in r.plant] == ["shaft_stopped"]
    assert r.bridge == ("garbage:target=adv,start_s=0.0,rate=0.02",
                        "off:target=plant_link,start_s=4.0")
    assert [f.target for f in r.tasks] == ["task.dcc", "task.navigation"]
    assert [f.kind for f in r.can] == ["off"]


def test_task_faults_reach_their_taskspec_and_bad_ones_are_named():
    fp = faults.plan(cli=["task_crash:target=task.dcc,start_s=9",
                          "slow:target=task.navigation,start_s=1,duration_s=2,delay_s=0.3"])
    cfg = with_faults(_phoenix(), route_faults(fp), seed=3, mode="lockstep")
    assert _spec(cfg, "dcc").faults == (fp.faults[0].as_dict(),)
    assert _spec(cfg, "navigation").faults == (fp.faults[1].as_dict(),)
    assert _spec(cfg, "motor").faults == () and _spec(cfg, "motor").params == \
        _spec(_phoenix(), "motor").params
    no_logger = route_faults(faults.plan(cli=["task_hang:target=task.logger"]))
    with pytest.raises(HilError, match=r"task_hang@task\.logger: not an executive task"):
        with_faults(_phoenix(), no_logger, 1, "lockstep")  # no log: no logger task
    assert _spec(with_faults(_phoenix(log="/tmp/x.mcap"), no_logger, 1, "lockstep"),
                 "logger").faults
    slow_dvl = route_faults(faults.plan(cli=["slow:target=task.dvl,delay_s=0.3"]))
    with pytest.raises(HilError, match=r"slow@task\.dvl .*not representable in lockstep"):
        with_faults(_phoenix(), slow_dvl, 1, "lockstep")
    assert _spec(with_faults(_phoenix("realtime"), slow_dvl, 1, "realtime"), "dvl").faults


def test_run_refuses_task_faults_it_cannot_apply_before_starting_anything():
    from hil.runner import HilRun

    before = _children()
    with pytest.raises(ValueError, match=r"task_crash@task\.logger: not an executive task"):
        HilRun(RunConfig(faults=("task_crash:target=task.logger",)))  # no out_dir: no log
    with pytest.raises(ValueError, match=r"slow@task\.adv .*not representable in lockstep"):
        HilRun(RunConfig(faults=("slow:target=task.adv,delay_s=0.5",)))
    with pytest.raises(ValueError, match=r"unknown target 'task\.nope'"):
        HilRun(RunConfig(faults=("task_hang:target=task.nope",)))
    assert _children() == before


def _children() -> list[int]:
    import os

    me = os.getpid()
    out = []
    for e in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{e}/stat") as f:
                if int(f.read().rsplit(")", 1)[1].split()[1]) == me:
                    out.append(int(e))
        except (FileNotFoundError, ProcessLookupError):
            continue
    return out


def test_can_faults_go_to_the_motor_task_or_are_refused_naming_it():
    routes = route_faults(faults.plan(cli=["garbage:target=can,rate=0.1,start_s=2"]))
    motor = _spec(with_faults(_phoenix(), routes, 7, "lockstep"), "motor")
    assert motor.params["can_faults"] == [routes.can[0].as_dict()]
    assert motor.params["fault_seed"] == 7
    assert motor.params["maps"] == {}  # the other parameters kept
    # a motor task without a CAN fault layer: refused, never dropped silently
    plain = _phoenix().with_task("motor", cls="firmware_sim.demo:DemoMotorOutput", params={})
    with pytest.raises(HilError, match=r"garbage@can .*DemoMotorOutput\) takes no can_faults"):
        with_faults(plain, routes, 7, "lockstep")


def test_scenario_toml_faults_take_the_same_path_as_fault_strings(tmp_path):
    """[[faults]] tables of a scenario file reach the plant (shaft), the bridge (ADV bytes),
    the executive (the dcc crashes) and the motor task's CAN bus (silenced: the safety
    monitor aborts on the lost motor link), like --fault strings; the summary lists them."""

    base = (Path(faults.__file__).parent / "scenarios" / "station-keep.toml").read_text()
    toml = tmp_path / "faulted.toml"
    toml.write_text(base + '\n[[faults]]\nkind = "shaft_stopped"\ntarget = "shaft_stbd"\n'
                    'start_s = 1.0\n\n[[faults]]\nkind = "garbage"\ntarget = "adv"\n'
                    'start_s = 0.5\nrate = 0.05\n\n[[faults]]\nkind = "task_crash"\n'
                    'target = "task.dcc"\nstart_s = 4.0\n\n[[faults]]\nkind = "off"\n'
                    'target = "can"\nstart_s = 2.5\n')
    out = tmp_path / "run"
    s = run(RunConfig(scenario=str(toml), overrides={"run.duration_s": 8.0,
                                                     "run.settle_s": 1.0},
                      out_dir=out, plot=False))
    assert s["exit_code"] == 1 and "injected fault task_crash@task.dcc at t=4.000 s" in \
        s["exit_reason"], s["exit_reason"]
    assert s["ticks"] == 32  # ticks 0..31 done, the crash at tick 32 (t = 4 s)
    # the first entry comes from the plant process's own summary: it read the table itself
    assert [(f["kind"], f["target"]) for f in s["faults"]] == [
        ("shaft_stopped", "shaft_stbd"), ("garbage", "adv"), ("task_crash", "task.dcc"),
        ("off", "can")]
    assert s["serial"]["adv"]["faults"]["bits_flipped"] > 0  # the bridge applied it
    lost = [e for e in s["safety_events"] if e["cause"] == "motor_link"
            and e["action"] == "abort"]  # the motor task's fault layer silenced the link
    assert lost and 2.5 < lost[0]["t"] < 3.5, s["safety_events"]
    assert leftovers(out) == []


def test_task_crash_drill_short(tmp_path):
    r = drills.run_drill("task-crash", at_s=4.0, duration_s=10.0, out_dir=tmp_path)
    assert r.passed, [c for c in r.checks if not c.passed]
    assert r.mode == "lockstep" and r.measured["ticks_before"] == 32
    assert "injected fault task_crash@task.dcc" in r.note
    assert leftovers(tmp_path) == []


def test_overrun_model_numbers():
    assert overrun_ticks(0.1, 0.125) == 1 and overrun_ticks(0.125, 0.125) == 1
    assert overrun_ticks(0.2, 0.125) == 2 and overrun_ticks(0.3, 0.125) == 3
    assert expected_overruns(10.0, 10.0, 0.2, 0.125) == 40
    assert expected_overruns(10.0, 10.0, 0.1, 0.125) == 0
    assert expected_overrun_abort_s(4.0, 0.2, 0.125, 8, 8.0) == 6.25
    assert expected_overrun_abort_s(4.0, 0.3, 0.125, 8, 8.0) == 4.0 + 5 * 3 * 0.125
    assert math.isnan(expected_overrun_abort_s(4.0, 0.1, 0.125, 8, 8.0))


def test_task_slow_drill_short_and_fails_without_an_effect(tmp_path):
    kw = {"start_s": 4.0, "window_s": 6.0, "run_s": 14.0}
    r = drills.run_drill("task-slow", out_dir=tmp_path / "slow", **kw)
    assert r.passed, [c for c in r.checks if not c.passed]
    assert r.measured["missed"] == 24 and abs(r.measured["rate_in_window_hz"] - 4.0) <= 0.2
    assert r.measured["exec_p99_ms"] >= 200.0
    assert leftovers(tmp_path / "slow") == []
    # a delay within the period is absorbed by the slack: no effect, so the drill fails
    weak = drills.run_drill("task-slow", delay_s=0.1, **kw)
    assert not weak.passed and weak.measured["missed"] == 0
    assert not weak.checks[0].passed


def test_safety_overrun_drill_short(tmp_path):
    """The slowed safety monitor aborts on its own overruns at the model's time: the 9th
    jump of 1 missed tick, 9 x 2 ticks after the fault's first release (2 s)."""
    r = drills.run_drill("safety-overrun", start_s=2.0, window_s=4.0, run_s=8.0,
                         out_dir=tmp_path)
    assert r.passed, [c for c in r.checks if not c.passed]
    assert r.measured["t_abort_s"] == 2.0 + 9 * 2 * 0.125
    assert leftovers(tmp_path) == []


def test_controller_off_drill_short_and_fails_when_the_gap_is_too_short(tmp_path):
    """The DCC publishes nothing from 4 s: the controller watchdog aborts 1 s after its last
    command (a tick before the fault: abort at 5.0 s), 0 V after; a 0.5 s gap is within
    the watchdog, nothing aborts, the drill fails."""
    r = drills.run_drill("controller-off", start_s=4.0, window_s=4.0, run_s=10.0,
                         out_dir=tmp_path / "off")
    assert r.passed, [c for c in r.checks if not c.passed]
    assert r.measured["abort_after_s"] == 1.0
    assert [e["cause"] for e in r.safety_events if e["action"] == "abort"] == ["controller"]
    assert leftovers(tmp_path / "off") == []
    weak = drills.run_drill("controller-off", start_s=4.0, window_s=0.5, run_s=10.0)
    assert not weak.passed and math.isnan(weak.measured["abort_after_s"])


@pytest.mark.slow
def test_task_hang_drill(tmp_path):
    r = drills.run_drill("task-hang", at_s=4.0, duration_s=20.0, out_dir=tmp_path)
    assert r.passed, [c for c in r.checks if not c.passed]
    assert "task 'dcc' not ticking" in r.note
    assert leftovers(tmp_path) == []


@pytest.mark.slow
def test_task_slow_drill_realtime(tmp_path):
    r = drills.run_drill("task-slow", mode="realtime", start_s=4.0, window_s=6.0, run_s=14.0,
                         out_dir=tmp_path)
    assert r.passed, [c for c in r.checks if not c.passed]
    assert "'dcc'" in r.note and r.mode == "realtime"
    assert leftovers(tmp_path) == []


def test_fault_spec_dict_survives_the_plan():
    f = faults.parse_cli("slow:target=task.dcc,start_s=2,delay_s=0.25")
    assert FaultSpec.from_dict(f.as_dict()).as_dict() == f.as_dict()
