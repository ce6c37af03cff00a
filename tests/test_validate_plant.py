"""`phoenix-hil validate --only plant`: issue 2's rows, all within band, JSON as documented."""

import json
import math

import pytest

from hil.cli import main
from hil.validation import plant as plant_rows
from plant import surge

EXPECTED = {  # claim fragment -> published value
    "deep-water wavelength of": 156.0,
    "shallow-water wavelength of": 76.7,
    "depth below which": 2.45,
    "period above which": 15.6,
    "highest 0.01 ": 2.359,
    "highest 0.1 ": 1.800,
    "highest 0.333 ": 1.416,
    "highest 0.5 ": 1.256,
    "highest 1 ": 0.886,
}


def test_validate_plant_json(tmp_path, capsys):
    out = tmp_path / "plant.json"
    code = main(["validate", "--only", "plant", "--json", str(out)])
    text = capsys.readouterr().out
    data = json.loads(out.read_text())
    assert code == 0, text
    assert data["failed"] == 0 and data["total"] == len(data["rows"]) >= 20
    for row in data["rows"]:
        assert row["ok"] is True, row
        lo, hi = row["band"]
        assert lo <= row["reproduced"] <= hi
        assert set(row) >= {"claim", "seed", "reproduced", "band", "unit", "source", "note"}
    claims = [r["claim"] for r in data["rows"]]
    for fragment, published in EXPECTED.items():
        match = [r for r in data["rows"] if fragment in r["claim"] + " "]
        assert len(match) == 1, (fragment, claims)
        assert match[0]["seed"] == published
        assert match[0]["reproduced"] == pytest.approx(published, rel=4e-3)
    for name in ("pm", "ittc", "bretschneider", "issc", "jonswap"):
        assert any(c.startswith(f"{name} ") and "Hs = 4 sqrt(m0)" in c for c in claims)
    hold = [r for r in data["rows"] if "holding station" in r["claim"]]
    assert len(hold) == 1 and hold[0]["unit"] == "rev/s"
    # seed: closed form of eq. 5.14 at the Table 4.1 estimates, computed here independently;
    # reproduced: the numerical equilibrium of the model, which must agree with it
    tb = surge.TABLE_4_1
    a, b, g, u_r = tb["alpha"].estimate, tb["beta"].estimate, tb["gamma"].estimate, 0.1
    big_f = -a * u_r * abs(u_r)  # F = -alpha u_r |u_r| (phoenix-facts.md)
    n = (-g * u_r + math.sqrt((g * u_r) ** 2 + 4 * b * big_f)) / (2 * b)
    assert hold[0]["seed"] == pytest.approx(n, rel=1e-12)
    assert hold[0]["reproduced"] == pytest.approx(n, rel=1e-9)
    assert f"{len(claims)} of {len(claims)} rows within band" in text


def test_rows_are_computed_not_typed_in(monkeypatch):
    # a different Table 4.1 drag estimate must move the holding-point row
    from plant import surge

    base = {r.claim: r for r in plant_rows.rows()}
    orig = surge.SurgeParams
    monkeypatch.setattr(surge, "SurgeParams",
                        lambda **kw: orig(**{"alpha": -2.8606, **kw}))
    moved = {r.claim: r for r in plant_rows.rows()}
    key = "steady propeller speed holding station in a -0.1 m/s current"
    assert moved[key].reproduced > base[key].reproduced * 1.02
