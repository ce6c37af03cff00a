"""Rayleigh mean-amplitude ratios (Table 3.1), from the distribution."""

import numpy as np
import pytest

from plant.seaway import rayleigh

TABLE_3_1 = {0.01: 2.359, 0.1: 1.800, 0.333: 1.416, 0.5: 1.256, 1.0: 0.886}


@pytest.mark.parametrize("f,published", sorted(TABLE_3_1.items()))
def test_table_3_1(f, published):
    closed = rayleigh.mean_of_highest_fraction(f)
    assert closed == pytest.approx(published, abs=6e-4)
    assert rayleigh.mean_of_highest_fraction_quad(f) == pytest.approx(closed, rel=1e-9)


def test_mean_amplitude_and_significant():
    assert rayleigh.mean_of_highest_fraction(1.0) == pytest.approx(np.sqrt(np.pi) / 2)
    # significant amplitude (mean of the highest third) = 1.416 R -> Hs = 2 * 1.416 R ~ 4 sqrt(m0)
    # with R^2 = 2 m0 for a narrow-band sea: 2 * 1.416 * sqrt(2) = 4.004
    assert 2 * rayleigh.mean_of_highest_fraction(1 / 3) * np.sqrt(2) == pytest.approx(4.0, rel=2e-3)


def test_monte_carlo_agrees():
    rng = np.random.default_rng(1953)
    r = np.sort(rng.rayleigh(scale=1 / np.sqrt(2), size=400_000))[::-1]  # rms = 1
    assert np.sqrt(np.mean(r**2)) == pytest.approx(1.0, rel=5e-3)
    top = r[: len(r) // 10].mean()
    assert top == pytest.approx(rayleigh.mean_of_highest_fraction(0.1), rel=5e-3)


def test_vectorised_and_pdf_normalised():
    f = np.array([0.01, 0.5, 1.0])
    np.testing.assert_allclose(rayleigh.mean_of_highest_fraction(f),
                               [rayleigh.mean_of_highest_fraction(x) for x in f])
    r = np.linspace(0, 10, 20001)
    assert np.trapezoid(rayleigh.pdf(r), r) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("kwargs, name", [({"r": float("nan")}, "r"), ({"rms": 0.0}, "rms"),
                                          ({"rms": float("inf")}, "rms"),
                                          ({"rms": "big"}, "rms")])
def test_pdf_bad_input_names_argument(kwargs, name):
    # a NaN amplitude used to come out as density 0 (np.where took it as r < 0)
    args = {"r": 1.0, "rms": 1.0} | kwargs
    with pytest.raises(ValueError, match=f"^{name}"):
        rayleigh.pdf(**args)


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan")])
def test_bad_fraction(bad):
    with pytest.raises(ValueError, match="f "):
        rayleigh.mean_of_highest_fraction(bad)
