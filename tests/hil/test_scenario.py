"""Scenario schema: built-ins load, unknown fields and bad values are named, overrides work."""

import pytest

from hil.scenario import DEFAULT_SCENARIO, builtin_names, from_dict, load, parse_set


def test_builtins_present_and_load():
    names = builtin_names()
    for required in ("station-keep", "chapter5-sine", "chapter5-pm", "harbor-buoy", "harbor"):
        assert required in names
    assert DEFAULT_SCENARIO == "station-keep"
    for n in names:
        s = load(n)
        assert s.name == n
        assert s.description


def test_chapter5_pm_is_the_stated_setup():
    s = load("chapter5-pm")
    assert (s.sea.kind, s.sea.hs_m, s.sea.water_depth_m, s.vehicle.depth_m) == (
        "spectrum", 1.0, 45.0, 25.0)
    assert s.controller.name == "smc"
    assert (s.controller.smc.eta, s.controller.smc.phi, s.controller.smc.lam) == (100, 1.0, 0.5)


def test_harbor_buoy_uses_record_scaled():
    s = load("harbor-buoy")
    assert s.sea.kind == "record" and s.sea.record_file == "buoy" and s.sea.record_hs_m > 0


def test_unknown_field_is_named():
    with pytest.raises(ValueError, match="bogus"):
        from_dict({"name": "x", "sea": {"bogus": 1}})
    with pytest.raises(ValueError, match="nosuchtable"):
        from_dict({"nosuchtable": {}})


def test_bad_values_are_named():
    with pytest.raises(ValueError, match="run.duration_s"):
        from_dict({"run": {"duration_s": -5.0}})
    with pytest.raises(ValueError, match="sea.hs_m"):
        from_dict({"sea": {"hs_m": 0.0}})
    with pytest.raises(ValueError, match="vehicle.depth_m"):
        from_dict({"sea": {"water_depth_m": 10.0}, "vehicle": {"depth_m": 12.0}})
    with pytest.raises(ValueError, match="controller.name"):
        from_dict({"controller": {"name": "pid"}})
    with pytest.raises(ValueError, match="run.seed"):
        from_dict({"run": {"seed": 1.5}})
    with pytest.raises(ValueError, match="sensors.adv_rate_hz"):
        from_dict({"sensors": {"adv_rate_hz": 25.0}})


def test_overrides_and_parse_set():
    s = load("chapter5-pm", parse_set(["sea.hs_m=0.5", "controller.name=dcc",
                                       "controller.smc.eta=25"]))
    assert s.sea.hs_m == 0.5 and s.controller.name == "dcc" and s.controller.smc.eta == 25.0
    with pytest.raises(ValueError, match="sea.nope"):
        load("chapter5-pm", {"sea.nope": 1})
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_set(["novalue"])


def test_unknown_scenario_named(tmp_path):
    with pytest.raises(ValueError, match="no-such"):
        load("no-such")
    p = tmp_path / "mine.toml"
    p.write_text('name = "mine"\n[run]\nduration_s = 30.0\nsettle_s = 5.0\n')
    assert load(str(p)).run.duration_s == 30.0
