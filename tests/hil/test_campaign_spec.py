"""Campaign specs: expansion, the matrix's coverage, bad specs (exit 2 naming the key before
anything starts), expectations judged on summaries, a failing run as a row."""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import pytest

from hil import faults
from hil.campaign import expect, spec, task
from hil.cli import main

SMALL = """
[campaign]
name = "t"
seeds = [1, 2]
onset = {min_s = 10.0, max_s = 14.0}
duration_s = 25.0
"""


def _write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_matrix_covers_every_kind_and_target_with_three_seeds():
    sp = spec.load("matrix")
    want = {(k, t) for k in faults.KINDS for t in faults._targets_of(k, faults.DEFAULT_TASKS)}
    got = {(r.fault["kind"], r.fault["target"]) for r in sp.runs}
    assert got == want
    per_cell: dict[str, list] = {}
    for r in sp.runs:
        per_cell.setdefault(r.cell, []).append(r)
    assert all(sorted(x.seed for x in rs) == [1, 2, 3] for rs in per_cell.values())
    onsets = [r.onset_s for r in sp.runs]
    assert all(15.0 <= o <= 25.0 and (o / spec.ONSET_TICK_S).is_integer() for o in onsets)
    assert len(set(onsets)) > 20  # drawn, not one fixed time
    gaps = sorted(c for c, rs in per_cell.items() if rs[0].expect is None)
    assert 0 < len(gaps) < len(per_cell) / 3  # gaps are shown, most cells are judged


def test_onsets_and_ids_do_not_depend_on_the_order_of_the_cells(tmp_path):
    a = """
    [[cell]]
    kind = "off"
    target = "adv"
    [[cell]]
    kind = "leak"
    """
    b = """
    [[cell]]
    kind = "leak"
    [[cell]]
    kind = "off"
    target = "adv"
    """
    ra = spec.load(str(_write(tmp_path, SMALL + a, "a.toml"))).runs
    rb = spec.load(str(_write(tmp_path, SMALL + b, "b.toml"))).runs
    key = {(r.cell, r.seed): (r.onset_s, r.run_id) for r in ra}
    assert key == {(r.cell, r.seed): (r.onset_s, r.run_id) for r in rb}
    assert len({r.onset_s for r in ra}) > 1


def test_grid_is_a_cartesian_product_of_scenario_keys(tmp_path):
    text = SMALL + """
    [grid]
    "sea.hs_m" = [0.5, 1.0]
    "controller.smc.eta" = [1.0, 2.0, 3.0]
    [[cell]]
    kind = "leak"
    """
    runs = spec.load(str(_write(tmp_path, text))).runs
    assert len(runs) == 2 * 3 * 2
    assert {json.dumps(r.grid, sort_keys=True) for r in runs} == {
        json.dumps({"controller.smc.eta": e, "sea.hs_m": h}, sort_keys=True)
        for e in (1.0, 2.0, 3.0) for h in (0.5, 1.0)}


@pytest.mark.parametrize("body, culprit", [
    ('[[drill]]\nname = "no-such-drill"', "no-such-drill"),
    ('[[cell]]\nkind = "melt"\ntarget = "dvl"', "melt"),
    ('[grid]\n"sea.no_such_key" = [1.0]\n[[cell]]\nkind = "leak"', "sea.no_such_key"),
    ('[[cell]]\nkind = "off"\ntarget = "dvl"\nrte = 0.1', "rte"),
    ('[[cell]]\nkind = "off"\ntarget = "sonar"', "sonar"),
    ('[[cell]]\nkind = "leak"\nexpect = {cause = "leak"}', "within_s"),
    ('[[cell]]\nkind = "leak"\nexpect = {cause = "flood", within_s = 1.0}', "flood"),
])
def test_bad_spec_exits_2_naming_the_key_before_anything_starts(tmp_path, capsys, body,
                                                                 culprit):
    p = _write(tmp_path, SMALL + body)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main(["campaign", str(p), "--out", str(out)])
    assert exc.value.code == 2
    assert culprit in capsys.readouterr().err
    assert not out.exists()  # nothing started, no campaign folder


def _summary(events=(), **kw):
    return {"safety_events": list(events), "exit_code": 0, "ticks": 200, "duration_s": 25.0,
            "position_std_m": 0.05, **kw}


def test_judge_cause_counts_from_the_onset_and_holds_the_limit(tmp_path):
    e = {"cause": "adv", "action": "degrade", "within_s": 1.5}
    early = {"t": 5.0, "cause": "adv", "action": "degrade"}  # before the onset: not it
    ok = {"t": 11.25, "cause": "adv", "action": "degrade"}
    late = {"t": 12.0, "cause": "adv", "action": "degrade"}
    checks, lat = expect.judge(e, _summary([early, ok]), 10.0, tmp_path / "none.mcap")
    assert checks[0].passed and lat == pytest.approx(1.25)
    checks, lat = expect.judge(e, _summary([early, late]), 10.0, tmp_path / "none.mcap")
    assert not checks[0].passed and lat == pytest.approx(2.0)
    checks, lat = expect.judge(e, _summary([early]), 10.0, tmp_path / "none.mcap")
    assert not checks[0].passed and math.isnan(lat)


def test_judge_hold_and_stop(tmp_path):
    h = {"hold_m": 0.15}
    assert all(c.passed for c in expect.judge(h, _summary(), 10.0, tmp_path)[0])
    assert not all(c.passed for c in expect.judge(h, _summary(position_std_m=0.3), 10.0,
                                                  tmp_path)[0])
    assert not all(c.passed for c in expect.judge(h, _summary(exit_code=1), 10.0,
                                                  tmp_path)[0])
    stop = {"abort": "stop", "within_s": 0.5}
    stopped = _summary(exit_code=1, exit_reason="task 'dcc' exited 1", ticks=81,
                       safe_state={"prop_voltage": {"value": 0.0}})
    checks, lat = expect.judge(stop, stopped, 10.0, tmp_path)
    assert all(c.passed for c in checks) and lat == pytest.approx(0.125)
    checks, _ = expect.judge(stop, {**stopped, "ticks": 200}, 10.0, tmp_path)  # ran on
    assert not checks[0].passed
    checks, _ = expect.judge(stop, {**stopped, "safe_state": {}}, 10.0, tmp_path)
    assert not checks[1].passed  # no 0 V recorded: not passed


def _study(tmp_path: Path, args: list[str], timeout_s: float = 120.0) -> spec.Run:
    text = SMALL + f"""
    [[study]]
    command = "sim"
    args = {json.dumps(args)}
    timeout_s = {timeout_s}
    """
    return spec.load(str(_write(tmp_path, text))).runs[0]


def test_a_crashing_run_is_a_failed_row_with_its_stderr(tmp_path):
    r = task.execute(_study(tmp_path, ["--controller", "bogus"]), "test-crash")
    assert r["status"] == "crashed" and r["passed"] is False
    assert "exit 2" in r["reason"] and "bogus" in r["stderr_tail"]


def test_a_timed_out_run_is_a_failed_row_and_its_group_is_gone(tmp_path):
    cid = f"test-timeout-{tmp_path.name}"
    run = _study(tmp_path, ["--duration", "100000"], timeout_s=1.0)
    r = task.execute(run, cid)
    assert r["status"] == "timeout" and r["passed"] is False
    assert "timeout after 1 s" in r["reason"]
    assert task.marked(cid) == []
