"""Mission files: the shipped AUVFEST missions parse as Table D.1 states them; bad files
exit 2 naming the file, the line and the field (before any process starts)."""

from __future__ import annotations

import math
import textwrap

import pytest

from hil import mission as M
from hil.cli import main

TABLE_D1 = [(50, 0), (100, 0), (150, -10), (190, -40), (200, -60), (180, -80), (140, -90),
            (100, -85), (50, -65), (20, -30), (0, 0)]

GOOD = """\
name = "t"
reference_deg = 10.0

[defaults]
speed_mps = 0.5
watch_circle_m = 6.0
timeout_s = 100.0

[[leg]]
type = "waypoint"
x_m = 10.0
y_m = 0.0

[[leg]]
type = "time"
heading_deg = 90.0
duration_s = 30.0
"""


@pytest.mark.parametrize("name,circle", [("auvfest-1104-12", 6.0), ("auvfest-1104-13", 10.0)])
def test_shipped_long_waypoint_runs_are_table_d1(name, circle):
    m = M.load(name)
    assert [(lg.x_m, lg.y_m) for lg in m.legs] == TABLE_D1
    assert all(lg.kind == "waypoint" and lg.watch_circle_m == circle for lg in m.legs)
    assert m.shortest_turn and m.on_timeout == "next" and m.reference_deg == 85.0
    # the timeout rule of the file: 1.5 x leg / speed + 20 s, the leg from the last waypoint
    leg8 = m.legs[7]
    d = math.hypot(100 - 140, -85 + 90)
    assert leg8.timeout_s == pytest.approx(1.5 * d / leg8.speed_mps + 20.0)
    assert m.legs[0].timeout_s == pytest.approx(1.5 * 50 / leg8.speed_mps + 20.0)


def test_triangle_is_three_time_legs():
    m = M.load("auvfest-triangle")
    assert [lg.kind for lg in m.legs] == ["time"] * 3
    assert [lg.heading_deg for lg in m.legs] == [0.0, 120.0, -120.0]


def test_good_file_and_its_lines():
    m = M.parse(GOOD, "good.toml")
    assert m.lines == (9, 14)
    assert m.legs[1].heading_deg == 90.0 and m.legs[0].timeout_s == 100.0
    assert m.run_duration_s() == pytest.approx(60 + 100 + 30)


def _bad(tmp_path, text: str):
    p = tmp_path / "bad.toml"
    p.write_text(textwrap.dedent(text))
    return p


CASES = {
    "unknown leg type": ('''\
        [[leg]]
        type = "waypoint"
        x_m = 1.0
        y_m = 1.0
        speed_mps = 1.0
        watch_circle_m = 6.0
        timeout_s = 60.0

        [[leg]]
        type = "loiter"
        duration_s = 10.0
        ''', 10, "type", "unknown leg type 'loiter'"),
    "waypoint without coordinates": ('''\
        [defaults]
        speed_mps = 1.0
        watch_circle_m = 6.0
        timeout_s = 60.0

        [[leg]]
        type = "waypoint"
        x_m = 5.0
        ''', 6, "y_m", "leg 1 (waypoint): y_m is required"),
    "negative duration": ('''\
        [[leg]]
        type = "time"
        heading_deg = 45.0
        rpm = 500.0

        duration_s = -60.0
        ''', 6, "duration_s", "duration_s must be > 0, got -60.0"),
    "unknown field": ('''\
        [[leg]]
        type = "time"
        heading_deg = 45.0
        rpm = 500.0
        duration_s = 60.0
        speed = 1.0
        ''', 6, "speed", "unknown field 'speed'"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_mission_file_names_line_and_field(case, tmp_path):
    text, line, fld, msg = CASES[case]
    p = _bad(tmp_path, text)
    with pytest.raises(M.MissionError) as exc:
        M.load(str(p))
    s = str(exc.value)
    assert s.startswith(f"{p}:{line}: ") and fld in s and msg in s


@pytest.mark.parametrize("case", ["unknown leg type", "waypoint without coordinates",
                                  "negative duration"])
def test_run_mission_bad_file_exits_2(case, tmp_path, capsys):
    text, line, fld, msg = CASES[case]
    p = _bad(tmp_path, text)
    with pytest.raises(SystemExit) as exc:
        main(["run", "--mission", str(p), "--out", str(tmp_path / "out")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"{p}:{line}:" in err and fld in err and msg in err
    assert not (tmp_path / "out").exists()  # nothing started, nothing written


def test_syntax_error_keeps_tomllib_line(tmp_path):
    p = _bad(tmp_path, '''\
        name = "x"
        [[leg]
        ''')
    with pytest.raises(M.MissionError, match=r"line 2"):
        M.load(str(p))


def test_unknown_mission_name():
    with pytest.raises(M.MissionError, match="auvfest-1104-12"):
        M.resolve("no-such-mission")
