"""`phoenix-hil validate` against its documented known deviations (hil.known_deviations).

The slow test runs the whole table (every row group: the 600 s studies and the full-stack
failed-shaft drill, a few minutes) and asserts that the rows outside their bands are
exactly the documented list, each carrying its analysis; a regression (a new miss) and a
fix (a listed row back in band) both fail it. The fast tests check the list's form and
how the command reports a miss that is not on it.
"""

import json
import pkgutil
import re

import pytest

import hil.validation
from hil import known_deviations
from hil.cli import main
from hil.commands import validate as validate_cmd
from hil.validate import Row, collect, slug

GROUPS = {m.name for m in pkgutil.iter_modules(hil.validation.__path__)}


def test_known_ids_are_well_formed_and_reasoned():
    for row_id, reason in known_deviations.KNOWN.items():
        group, _, name = row_id.partition("/")
        assert group in GROUPS, row_id
        assert re.fullmatch(r"[a-z0-9]+(-[a-z0-9]+)*", name), row_id
        assert reason.strip(), row_id


def test_row_ids_default_to_the_claim_slug_and_are_qualified_by_group(monkeypatch):
    rows = [Row("A claim: sigma_n/n_max (1 shaft)", None, 1.0, (0.0, 2.0)),
            Row("other", None, 1.0, (0.0, 2.0), id="short")]
    monkeypatch.setattr("hil.validate.row_sources", lambda: [("grp", lambda: rows)])
    assert [r.id for r in collect()] == ["grp/a-claim-sigma-n-n-max-1-shaft", "grp/short"]
    assert slug("  X--y  ") == "x-y"


def test_command_names_a_miss_missing_from_the_list_and_a_listed_row_in_band(
        monkeypatch, tmp_path, capsys):
    rows = [Row("listed, misses", None, 5.0, (0.0, 1.0), id="g/listed-misses", note="why"),
            Row("new miss", None, 5.0, (0.0, 1.0), id="g/new-miss", note="why"),
            Row("listed, back in band", None, 0.5, (0.0, 1.0), id="g/fixed")]
    monkeypatch.setattr(validate_cmd, "collect", lambda only: rows)
    monkeypatch.setattr(validate_cmd, "KNOWN", {"g/listed-misses": "reason A",
                                                "g/fixed": "reason B"})
    out = tmp_path / "v.json"
    assert main(["validate", "--json", str(out)]) == 1
    text = capsys.readouterr().out
    assert "known deviation: reason A" in text
    assert "NOT in the known-deviation list: g/new-miss" in text
    assert "now within band" in text and "g/fixed" in text
    d = json.loads(out.read_text())
    assert d["unexpected"] == ["g/new-miss"] and d["known_back_in_band"] == ["g/fixed"]
    assert [r["known_deviation"] for r in d["rows"]] == ["reason A", "", "reason B"]


@pytest.mark.slow
@pytest.mark.timeout(1800)  # the whole table: ~5-10 min on the shared 2-core machine
def test_full_validate_misses_exactly_the_known_deviations_each_with_its_analysis():
    rows = collect()
    ids = [r.id for r in rows]
    assert len(set(ids)) == len(ids), sorted(i for i in ids if ids.count(i) > 1)
    missed = {r.id: r for r in rows if not r.ok}
    unexpected = sorted(set(missed) - set(known_deviations.KNOWN))
    back_in_band = sorted(set(known_deviations.KNOWN) - set(missed))
    assert not unexpected and not back_in_band, (
        f"misses not in hil/known_deviations.py: "
        f"{[(i, missed[i].reproduced, missed[i].band) for i in unexpected]}; "
        f"listed but within band (or gone): {back_in_band}")
    no_analysis = sorted(i for i, r in missed.items() if not r.note.strip())
    assert not no_analysis, f"known deviations without an analysis (note): {no_analysis}"
