"""Spectra integrate to the requested Hs and their period parameters come out right."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plant.seaway import spectra as sp
from plant.seaway.dispersion import G

W = np.linspace(0.0, 15.0, 30001)


def _m(name, **p):
    return sp.moments(W, sp.spectrum(name, W, **p))


@settings(max_examples=40, deadline=None)
@given(hs=st.floats(0.05, 15.0), tp=st.floats(2.0, 20.0))
def test_two_parameter_spectra_hs_and_periods(hs, tp):
    w = np.linspace(0.0, 200.0 / tp, 40001)  # grid scaled to the peak, to 32 omega_p
    b = sp.moments(w, sp.bretschneider(w, hs, tp))
    assert b["hs"] == pytest.approx(hs, rel=0.01)
    assert b["tp"] == pytest.approx(tp, rel=0.005)
    # analytic ratios of the A w^-5 exp(-B w^-4) shape: T1 = 0.772 Tp, Tz = 0.710 Tp
    assert b["t1"] == pytest.approx(0.7718 * tp, rel=0.005)
    assert b["tz"] == pytest.approx(0.7104 * tp, rel=0.005)
    t1 = 0.7718 * tp
    i = sp.moments(w, sp.issc(w, hs, t1))
    assert i["hs"] == pytest.approx(hs, rel=0.01)
    assert i["t1"] == pytest.approx(t1, rel=0.01)
    j = sp.moments(w, sp.jonswap(w, hs, tp, 3.3))
    assert j["hs"] == pytest.approx(hs, rel=0.01)
    assert j["tp"] == pytest.approx(tp, rel=0.005)
    assert j["t1"] / tp == pytest.approx(0.834, abs=0.005)  # wave-formulas.md, gamma 3.3
    assert j["tz"] / tp == pytest.approx(0.778, abs=0.005)


@pytest.mark.parametrize("gamma", [1.0, 2.0, 3.3, 5.0, 7.0])
def test_jonswap_normalisation_over_gamma(gamma):
    m = _m("jonswap", hs=2.0, tp=8.0, gamma=gamma)
    assert m["hs"] == pytest.approx(2.0, rel=0.01)
    assert m["tp"] == pytest.approx(8.0, rel=0.002)


def test_jonswap_gamma_one_is_bretschneider():
    np.testing.assert_allclose(sp.jonswap(W, 2.0, 8.0, 1.0), sp.bretschneider(W, 2.0, 8.0))


@pytest.mark.parametrize("hs", [0.3, 1.0, 2.0, 5.0])
def test_ittc_hs_and_peak(hs):
    m = _m("ittc", hs=hs)
    assert m["hs"] == pytest.approx(hs, rel=0.01)
    # one-parameter: peak omega = (4B/5)^(1/4) with B = 0.0324 g^2/Hs^2 -> ~ 0.4 sqrt(g/Hs)
    wp = (0.8 * 0.0324 * G**2 / hs**2) ** 0.25
    assert m["tp"] == pytest.approx(2 * math.pi / wp, rel=0.005)
    assert 2 * math.pi / m["tp"] == pytest.approx(0.40 * math.sqrt(G / hs), rel=0.01)


@pytest.mark.parametrize("V", [5.0, 10.0, 15.0, 20.0])
def test_pierson_moskowitz_wind_relations(V):
    w = np.linspace(0.0, 30.0 * G / V, 40001)
    m = sp.moments(w, sp.pierson_moskowitz(w, V))
    # eq. 3.7: H_1/3 = 0.21 V^2 / g ; PM peak omega_p = 0.877 g / V
    assert m["hs"] == pytest.approx(0.21 * V**2 / G, rel=0.01)
    assert 2 * math.pi / m["tp"] == pytest.approx(0.877 * G / V, rel=0.005)
    # ITTC is PM re-expressed with Hs (eq. 3.8): 0.0324 g^2/Hs^2 = 0.74 (g/V)^4
    hs_equiv = math.sqrt(0.0324 / 0.74) * V**2 / G
    assert hs_equiv == pytest.approx(m["hs"], rel=1e-3)
    np.testing.assert_allclose(sp.ittc(w, hs_equiv), sp.pierson_moskowitz(w, V), rtol=1e-12)


def test_spectrum_dispatch_and_unknown_name():
    np.testing.assert_array_equal(sp.spectrum("ittc", W, hs=2.0), sp.ittc(W, 2.0))
    with pytest.raises(ValueError, match="known: bretschneider, issc, ittc, jonswap, pm"):
        sp.spectrum("torsethaugen", W, hs=2.0)
    with pytest.raises(ValueError, match="parameters"):
        sp.spectrum("ittc", W, tp=2.0)


def test_zero_frequency_and_shape():
    s = sp.jonswap(np.array([[0.0, 0.5], [1.0, 2.0]]), 1.0, 6.0)
    assert s.shape == (2, 2) and s[0, 0] == 0.0 and np.all(np.isfinite(s))


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: sp.ittc(W, 0.0), "hs"),
        (lambda: sp.ittc(W, -1.0), "hs"),
        (lambda: sp.bretschneider(W, float("nan"), 8.0), "hs"),
        (lambda: sp.bretschneider(W, 2.0, 0.0), "tp"),
        (lambda: sp.issc(W, 2.0, -3.0), "t1"),
        (lambda: sp.jonswap(W, 2.0, 8.0, gamma=0.5), "gamma"),
        (lambda: sp.jonswap(W, 2.0, 8.0, gamma=float("nan")), "gamma"),
        (lambda: sp.pierson_moskowitz(W, 0.0), "wind_speed"),
        (lambda: sp.ittc(np.array([-1.0, 1.0]), 2.0), "omega"),
        (lambda: sp.ittc(np.array([np.nan, 1.0]), 2.0), "omega"),
        (lambda: sp.moments(W[::-1], sp.ittc(W, 2.0)), "omega"),
    ],
)
def test_bad_input_names_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()
