"""``[controller.model]``: the firmware's surge model comes from the scenario (Table 4.1 by
default), the in-process study and the HIL DCC task fly it, and ``identify``'s TOML fragment
is such a table, so identified numbers go back into a scenario."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from firmware_sim.model import SurgeModelParams
from firmware_sim.tasks.dcc import DccTask
from hil import identify, scenario, study
from hil.firmware_params import dcc_params
from hil.study.controllers import ekf_design, firmware_model


def _summary(values: dict[str, float]) -> dict:
    return {"source": "run.mcap", "bounds": "95 %",
            "stage2": {"parameters": {k: {"estimate": v, "lower": v * 0.9, "upper": v * 1.1}
                                      for k, v in values.items()}},
            "held_out": {"adv": {"nrmse": 0.02}},
            "voltage_maps": {"port": {"poly_coeffs_ascending": [0.1, 2.0, 0.0, 0.01],
                                      "odd_extension": True}}}


def test_defaults_are_table_4_1():
    s = scenario.load("station-keep")
    p = firmware_model(s).params
    d = SurgeModelParams()
    assert (p.alpha, p.beta, p.gamma, p.tau) == (d.alpha, d.beta, d.gamma, d.tau)
    assert p.T == pytest.approx(1.0 / s.run.control_rate_hz)


def test_identify_fragment_loads_into_a_scenario():
    ident = {"alpha": -2.2, "beta": 0.04, "gamma": -0.15, "tau": 2.8}
    frag = identify.toml_fragment(_summary(ident))
    base = (scenario.SCENARIO_DIR / "station-keep.toml").read_text()
    s = scenario.from_dict(tomllib.loads(base + "\n" + frag), source="identified")
    m = s.controller.model
    assert (m.alpha, m.beta, m.gamma, m.tau) == pytest.approx(tuple(ident.values()))
    assert firmware_model(s).params.tau == pytest.approx(2.8)
    assert ekf_design(s).model.params.alpha == pytest.approx(-2.2)
    task = DccTask(**dcc_params(s))  # the HIL firmware gets the same model
    assert task.ekf.design.model.params.beta == pytest.approx(0.04)
    assert task.law.model.params.gamma == pytest.approx(-0.15)


def test_bad_model_is_refused_by_field():
    with pytest.raises(ValueError, match=r"controller\.model: .*alpha must be < 0"):
        scenario.load("station-keep", {"controller.model.alpha": 1.0})
    with pytest.raises(ValueError, match=r"controller\.model: .*tau must be > 0"):
        scenario.load("station-keep", {"controller.model.tau": 0.0})


def test_the_study_flies_the_scenario_model():
    """A firmware model that differs from the vehicle changes the closed loop."""
    ov = {"run.duration_s": 120.0, "run.settle_s": 20.0, "controller.name": "smc"}
    a = study.simulate(scenario.load("station-keep", ov))
    b = study.simulate(scenario.load("station-keep", {**ov, "controller.model.beta": 0.02}))
    assert np.array_equal(a.u_f, b.u_f)  # same sea, same vehicle
    assert np.max(np.abs(a.n_cmd - b.n_cmd)) > 0.05  # rev/s: another firmware model
