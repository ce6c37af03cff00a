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
    ('[[cell]]\nkind = "off"\ntarget = "task.motor"\n'
     'expect = {hold_m = 0.15, drive_within_s = 1.0}', "drive_within_s"),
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


def test_stop_latency_of_a_run_that_died_before_its_onset_is_nan_and_fails(tmp_path):
    stop = {"abort": "stop", "within_s": 0.5}
    died = _summary(exit_code=1, exit_reason="plant truth of step 9 not received within 5 s",
                    ticks=8, safe_state={"prop_voltage": {"value": 0.0}})  # 1 s, onset 19.5
    checks, lat = expect.judge(stop, died, 19.5, tmp_path)
    assert math.isnan(lat) and not any(c.passed for c in checks)
    assert math.isnan(checks[0].measured) and "before the onset" in checks[0].detail
    assert "not received" in checks[0].detail  # the row says why


def _truth(step: int, volts: tuple[float, float]) -> dict:
    """A plant truth message of ``step`` (t = end of the 0.125 s step) with ``volts``."""
    return {"t": 0.125 * (step + 1), "step": step, "state": [0.0, 0.0, 0.0],
            "position_ned": [0.0, 0.0, 0.0], "u_f": 0.0, "ground_velocity_body": [0.0],
            "heading_deg": 0.0, "voltage_v": list(volts)}


def _drive(volts: list[tuple[float, float]], trips: int = 0) -> dict:
    """A summary whose plant applied ``volts`` per step and aborted (motor_link) at 10 s."""
    from hil.summary import Series, drive_record

    ser = Series()
    for k, v in enumerate(volts):
        ser.add_truth(_truth(k, v))
    return _summary([{"t": 10.0, "cause": "motor_link", "action": "abort"}],
                    can={"drive": drive_record(ser), "plant": {"watchdog_trips": trips}})


def test_judge_abort_at_the_drives_reads_the_plants_applied_voltage(tmp_path):
    e = {"abort": "motor_link", "within_s": 1.0, "drive_within_s": 1.125}
    # 0 V from the step that starts at the abort (10.0 s; 80 steps of 0.125 s end there)
    at_once = [(7.9, 7.9)] * 80 + [(0.0, 0.0)] * 40
    checks, lat = expect.judge(e, _drive(at_once), 9.5, tmp_path / "none.mcap")
    assert lat == pytest.approx(0.5) and all(c.passed for c in checks)
    assert checks[1].measured == 0.0
    # the watchdog cuts 1 s after the last command: 8 steps + 1 after the abort
    cut = [(7.9, 7.9)] * 89 + [(0.0, 0.0)] * 31
    checks, _ = expect.judge(e, _drive(cut, trips=2), 9.5, tmp_path / "none.mcap")
    assert checks[1].passed and checks[1].measured == pytest.approx(1.125)
    assert "watchdog trips 2" in checks[1].detail
    # one shaft driven on past the bound (a watchdog defeated by live frames): fails
    held = [(7.9, 7.9)] * 89 + [(0.0, 7.9)] * 31
    checks, _ = expect.judge(e, _drive(held), 9.5, tmp_path / "none.mcap")
    assert not checks[1].passed and checks[1].measured == pytest.approx(5.0)
    # driven again after a cut: the last non-zero step counts
    again = at_once[:100] + [(3.0, 3.0)] + at_once[101:]
    assert not expect.judge(e, _drive(again), 9.5, tmp_path / "none.mcap")[0][1].passed
    # without the plant's record or without the abort: not passed, NaN
    bare = _summary([{"t": 10.0, "cause": "motor_link", "action": "abort"}])
    checks, _ = expect.judge(e, bare, 9.5, tmp_path / "none.mcap")
    assert not checks[1].passed and math.isnan(checks[1].measured)
    checks, lat = expect.judge(e, {**_drive(at_once), "safety_events": []}, 9.5,
                               tmp_path / "none.mcap")
    assert math.isnan(lat) and not any(c.passed for c in checks)


def _ticks(t_land: float, v_until: float, n: int = 120) -> list[dict]:
    """Logged ticks (0.125 s): safety_thrust_ok False from ``t_land`` s, 8 V commanded up
    to ``v_until`` s (inclusive), 0 V after."""
    out = []
    for k in range(n):
        t = 0.125 * k
        out.append({"safety_thrust_ok": {"value": t < t_land - 1e-9, "stamp": t},
                    "prop_voltage": {"value": [8.0 if t <= v_until + 1e-9 else 0.0] * 2,
                                     "stamp": t}})
    return out


def test_the_zero_volts_count_from_when_the_abort_reaches_the_bus():
    # a monitor on time: its abort (event 10 s) is on the bus at 10 s, 0 V from 10.125 s
    ticks = _ticks(10.0, 10.0)
    assert expect.abort_lands(ticks, 10.0) == 10.0
    assert expect.volts_after(ticks, 10.125) == 0.0
    # a slowed monitor (0.2 s, two ticks): the event says 10 s, the bus 10.25 s; the motor
    # task obeys from 10.375 s - 8 V at 10.125 s is its late decision, not a disobedience
    slow = _ticks(10.25, 10.25)
    land = expect.abort_lands(slow, 10.0)
    assert land == 10.25 and expect.volts_after(slow, 10.125) == 8.0
    assert expect.volts_after(slow, land + 0.125) == 0.0
    # a motor task that ignores the landed abort still fails
    assert expect.volts_after(_ticks(10.25, 11.0), land + 0.125) == 8.0
    # an abort that never lands: NaN (the judge fails it)
    assert math.isnan(expect.abort_lands(_ticks(99.0, 99.0), 10.0))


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
