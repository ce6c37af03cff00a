"""AR disturbance models: fits recover known coefficients; companion form is consistent."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_sim.control.ar import ARModel, companion, fit_ar, fit_ar_rls, simulate_ar

# A wave-like AR(2): poles 0.97 exp(+/- j*0.6 rad/sample) (narrow band near 0.76 Hz at 8 Hz)
R, W = 0.97, 0.6
TRUE = ARModel(np.array([2 * R * np.cos(W), -R * R]), innovation_var=1e-4, mean=-0.1)


@pytest.mark.parametrize("method", ["ls", "yule-walker"])
def test_fit_recovers_known_coefficients(method):
    x = simulate_ar(TRUE, 20000, np.random.default_rng(1))
    m = fit_ar(x, 2, method=method)
    np.testing.assert_allclose(m.coeffs, TRUE.coeffs, atol=0.01)
    assert m.innovation_var == pytest.approx(1e-4, rel=0.05)
    assert m.mean == pytest.approx(-0.1, abs=0.01)
    assert m.is_stable()


def test_higher_order_fit_puts_extra_coefficients_near_zero():
    x = simulate_ar(TRUE, 20000, np.random.default_rng(2))
    m = fit_ar(x, 6)
    np.testing.assert_allclose(m.coeffs[:2], TRUE.coeffs, atol=0.03)
    assert np.max(np.abs(m.coeffs[2:])) < 0.03


def test_rls_matches_batch_least_squares():
    x = simulate_ar(TRUE, 8000, np.random.default_rng(3))
    rls = fit_ar_rls(x, 2)
    ls = fit_ar(x, 2)
    np.testing.assert_allclose(rls.coeffs, ls.coeffs, atol=2e-3)
    assert rls.innovation_var == pytest.approx(1e-4, rel=0.1)


def test_companion_form_reproduces_recursion_and_poles():
    a = np.array([0.5, -0.2, 0.1, 0.05])
    Phi, G, c = companion(a)
    rng = np.random.default_rng(4)
    d = rng.normal(size=10)
    z = d[3::-1].copy()  # [d3, d2, d1, d0]
    nxt = Phi @ z
    assert nxt[0] == pytest.approx(a @ z)
    np.testing.assert_allclose(nxt[1:], z[:-1])
    assert (c @ z).item() == z[0] and G[0, 0] == 1.0
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(Phi)), np.sort_complex(ARModel(a, 1.0).poles())
    )


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="order"):
        fit_ar(np.zeros(100), 0)
    with pytest.raises(ValueError, match="NaN"):
        fit_ar(np.array([1.0, np.nan] * 50), 2)
    with pytest.raises(ValueError, match="short"):
        fit_ar(np.zeros(5), 2)
    with pytest.raises(ValueError, match="method"):
        fit_ar(np.zeros(100), 2, method="burg")
    with pytest.raises(ValueError, match="forgetting"):
        fit_ar_rls(np.zeros(100), 2, forgetting=0.0)
    with pytest.raises(ValueError, match="innovation_var"):
        ARModel(np.array([0.5]), -1.0)
