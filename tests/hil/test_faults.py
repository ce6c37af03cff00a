"""The fault model: parsing from TOML tables and --fault strings, validation naming the
culprit, schedule queries and per-seed determinism of the fault generators."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil import faults
from hil.faults import FaultPlan, load_scenario, make, parse_cli, plan


def test_cli_string_parses_kind_target_times_and_params() -> None:
    f = parse_cli("garbage:target=adv,start_s=10,duration_s=5.5,rate=0.02")
    assert (f.kind, f.target, f.start_s, f.duration_s) == ("garbage", "adv", 10.0, 5.5)
    assert f["rate"] == 0.02
    assert not f.active(9.99) and f.active(10.0) and f.active(15.49) and not f.active(15.5)
    assert f.end_s == 15.5 and not f.permanent


def test_defaults_permanent_and_implied_target() -> None:
    f = parse_cli("current_step:start_s=100")
    assert f.target == "sea" and f["delta_mps"] == 0.1 and f.permanent
    assert f.active(1e9) and f.end_s == math.inf
    g = parse_cli("shaft_stopped:target=shaft_stbd,start_s=50")
    assert g.params == {} and g.active(50.0) and not g.active(49.9)


@pytest.mark.parametrize("text, culprit", [
    ("explode:target=adv", "unknown fault kind 'explode'"),
    ("off:target=sonar", "unknown target 'sonar'"),
    ("garbage:target=adv,rat=0.1", "unknown key(s) rat"),
    ("off:target=adv,start_s=-1", "start_s must be >= 0"),
    ("off:target=adv,duration_s=0", "duration_s must be > 0"),
    ("garbage:target=adv,rate=1.5", "rate must lie in (0, 1]"),
    ("intermittent:target=dvl,p=0", "p must lie in (0, 1]"),
    ("wrong:target=compass", "changes nothing"),
    ("slow:target=adv,factor=1.5", "factor must be an integer >= 2"),
    ("slow:target=task.dcc,factor=3", "unknown key(s) factor"),
    ("shaft_stopped", "no target given"),
    ("thrust_loss:target=shaft_port,fraction=abc", "fraction must be a number"),
    ("off:target=adv,start_s", "expected key=value"),
    ("off:target=adv,target=dvl", "given twice"),
    ("task_crash:target=task.nonexistent", "unknown target 'task.nonexistent'"),
    ("task_crash:target=dcc", "unknown target 'dcc'"),
])
def test_bad_specs_name_the_culprit(text: str, culprit: str) -> None:
    with pytest.raises(ValueError) as exc:
        parse_cli(text)
    assert culprit in str(exc.value)
    assert text in str(exc.value)  # the message names which --fault


def test_task_targets_follow_the_plan_names() -> None:
    assert parse_cli("task_hang:target=task.dcc").target == "task.dcc"
    f = parse_cli("task_crash:target=task.ekf", tasks=("ekf",))
    assert f.target == "task.ekf"
    with pytest.raises(ValueError, match="unknown target 'task.dcc'"):
        parse_cli("task_crash:target=task.dcc", tasks=("ekf",))
    assert parse_cli("slow:target=task.dvl").params == {"delay_s": 0.2}  # the task
    assert parse_cli("slow:target=dvl").params == {"factor": 2}  # the instrument


def test_every_kind_has_targets_and_parses_with_defaults() -> None:
    for kind, (targets, _) in faults.KINDS.items():
        target = "task.dcc" if targets[0] == faults.TASKS else targets[0]
        extra = ",bias=1" if kind == "wrong" else ""
        f = parse_cli(f"{kind}:target={target}{extra}")
        assert f.kind == kind and f.target == target


def test_toml_tables_then_cli_numbered_in_order(tmp_path) -> None:
    p = tmp_path / "s.toml"
    p.write_text('name = "x"\n[run]\nduration_s = 100.0\nsettle_s = 10.0\n'
                 '[[faults]]\nkind = "shaft_stopped"\ntarget = "shaft_stbd"\nstart_s = 50.0\n'
                 '[[faults]]\nkind = "intermittent"\ntarget = "dvl"\nstart_s = 20\n'
                 'duration_s = 30\np = 0.25\n')
    s, fp = load_scenario(str(p), cli=["leak:start_s=70"])
    assert s.run.duration_s == 100.0
    assert [(f.kind, f.index) for f in fp] == [("shaft_stopped", 0), ("intermittent", 1),
                                               ("leak", 2)]
    assert fp.faults[1]["p"] == 0.25
    assert [f.kind for f in fp.active(25.0)] == ["intermittent"]
    assert [f.kind for f in fp.active(60.0)] == ["shaft_stopped"]
    assert [f.kind for f in fp.active(75.0)] == ["shaft_stopped", "leak"]
    assert fp.for_target("dvl")[0].kind == "intermittent"
    assert fp.as_list()[0] == {"kind": "shaft_stopped", "target": "shaft_stbd",
                               "start_s": 50.0, "duration_s": None, "params": {}}


def test_toml_errors_name_the_file_entry(tmp_path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text('[[faults]]\nkind = "off"\ntarget = "adv"\nstart_s = -3\n')
    with pytest.raises(ValueError, match=r"bad.toml: faults\[0\] \(off\): start_s must be >= 0"):
        load_scenario(str(p))
    with pytest.raises(ValueError, match="expected a list"):
        plan({"kind": "off"})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="no kind given"):
        make({"target": "adv"})


def test_fault_generators_deterministic_per_seed_and_independent() -> None:
    fp = plan(cli=["garbage:target=adv", "intermittent:target=dvl"])
    a1 = fp.rng_for("adv", 7).random(5)
    assert np.array_equal(a1, fp.rng_for("adv", 7).random(5))
    assert not np.array_equal(a1, fp.rng_for("adv", 8).random(5))
    assert not np.array_equal(a1, fp.rng_for("dvl", 7).random(5))
    f0, f1 = fp.faults
    assert np.array_equal(f0.rng(3).random(3), f0.rng(3).random(3))
    assert not np.array_equal(f0.rng(3).random(3), f1.rng(3).random(3))
    # never the study's sensor stream (SeedSequence child 1 of the seed)
    sensor = np.random.default_rng(np.random.SeedSequence(7).spawn(2)[1]).random(5)
    assert not np.array_equal(a1, sensor)


def test_empty_plan_is_falsy() -> None:
    assert not FaultPlan() and len(plan(cli=["leak"])) == 1
