"""Validation rows of issue 2 (plant physics): waves (II.E), Rayleigh statistics (Table 3.1),
spectrum moments (III.B), the station-keeping operating point (V.C, eq. 5.14).

Every value is computed from :mod:`plant` at call time; the bands are the rounding of the
published figure unless a row's note says otherwise.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.optimize import fsolve

from hil.validate import Row, row_near, row_within
from plant import surge
from plant.seaway import dispersion, rayleigh, spectra

WAVE_PERIOD_S = 10.0
WATER_DEPTH_M = 6.0
CURRENT_M_S = -0.1
TABLE_3_1 = ((0.01, 2.359), (0.1, 1.800), (0.333, 1.416), (0.5, 1.256), (1.0, 0.886))
SPECTRUM_CASES = (  # (name, parameters, requested Hs in m; None: from wind speed)
    ("pm", {"wind_speed": 10.0}, None),
    ("ittc", {"hs": 1.5}, 1.5),
    ("bretschneider", {"hs": 1.0, "tp": 8.0}, 1.0),
    ("issc", {"hs": 1.2, "t1": 6.0}, 1.2),
    ("jonswap", {"hs": 1.0, "tp": 10.0, "gamma": 3.3}, 1.0),
)
OMEGA_GRID = np.linspace(0.0, 8.0, 16001)  # rad/s; tails beyond 8 rad/s hold < 0.1 % of m0


def _wave_rows() -> list[Row]:
    src = "ch. II.E (p. on shallow-water waves, Table 2.2)"
    T, h = WAVE_PERIOD_S, WATER_DEPTH_M
    l_deep = float(dispersion.deep_water_wavelength(T))
    l_shallow = float(dispersion.shallow_water_wavelength(T, h))
    l_finite = float(dispersion.wavelength(T, h))
    t_lim = float(dispersion.shallow_limit_period(h))
    h_lim_finite = float(dispersion.shallow_limit_depth(T, "finite"))
    return [
        row_near("deep-water wavelength of a 10 s wave", 156.0, l_deep, 0.5, unit="m",
                 source=src, note="L0 = g T^2 / (2 pi)"),
        row_near("shallow-water wavelength of a 10 s wave in 6 m", 76.7, l_shallow, 0.05,
                 unit="m", source=src,
                 note=f"sqrt(g h) T; the finite-depth dispersion relation gives {l_finite:.2f} m"),
        row_near("h/L with the deep-water wavelength (10 s, 6 m)", 0.038, h / l_deep, 5e-4,
                 source=src),
        row_near("h/L with the shallow-water wavelength (10 s, 6 m)", 0.078, h / l_shallow,
                 5e-4, source=src),
        row_near("depth below which a 10 s wave is shallow-water", 2.45,
                 float(dispersion.shallow_limit_depth(T)), 0.005, unit="m", source=src,
                 note="h/L = 1/20 with L = sqrt(g h) T (the text's convention); finite-depth "
                      f"kh = pi/10 gives {h_lim_finite:.3f} m"),
        row_near("period above which a wave in 6 m is shallow-water", 15.6, t_lim, 0.05,
                 unit="s", source=src,
                 note="finite-depth kh = pi/10 gives "
                      f"{float(dispersion.shallow_limit_period(h, 'finite')):.2f} s"),
        row_near("frequency below which a wave in 6 m is shallow-water", 0.064, 1.0 / t_lim,
                 5e-4, unit="Hz", source=src),
    ]


def _rayleigh_rows() -> list[Row]:
    return [
        row_near(f"Rayleigh: mean of highest {f:g} of amplitudes / rms", pub,
                 rayleigh.mean_of_highest_fraction(f), 5e-4, source="Table 3.1",
                 note="closed form sqrt(ln 1/f) + sqrt(pi)/(2f) erfc(sqrt(ln 1/f)); scipy quad "
                      f"gives {rayleigh.mean_of_highest_fraction_quad(f):.6f}")
        for f, pub in TABLE_3_1
    ]


def _spectrum_rows() -> list[Row]:
    rows = []
    for name, params, hs_req in SPECTRUM_CASES:
        S = spectra.spectrum(name, OMEGA_GRID, **params)
        m = spectra.moments(OMEGA_GRID, S)
        note = ""
        if hs_req is None:  # PM: the usual relation Hs ~ 0.21 V^2 / g
            v = params["wind_speed"]
            hs_req = 0.21 * v * v / dispersion.G
            note = (f"requested Hs = 0.21 V^2/g for V = {v} m/s (the exact value of these "
                    "A, B constants is 2 sqrt(8.1e-3/0.74) V^2/g = 0.209 V^2/g)")
        desc = ", ".join(f"{k}={v:g}" for k, v in params.items())
        rows.append(row_within(f"{name} ({desc}): Hs = 4 sqrt(m0)", hs_req, m["hs"], 0.01,
                               unit="m", source="issue 2; eq. 3.5-3.10", note=note))
        for key in ("tp", "t1"):
            if key in params:
                rows.append(row_within(f"{name} ({desc}): {key} from the moments",
                                       params[key], m[key], 0.01, unit="s",
                                       source="issue 2; eq. 3.5-3.10"))
    return rows


def _equilibrium_n(u_c: float, p: surge.SurgeParams, n0: float) -> float:
    """Shaft speed holding station, found numerically as the equilibrium of the model's own
    right-hand side (independent of the closed form in :func:`plant.surge.holding_point`)."""

    def resid(z: np.ndarray) -> np.ndarray:
        u_r, big_f, n = z
        return surge.derivative([0.0, u_r, big_f], [n, n], u_c, 0.0, p)

    sol, info, ier, msg = fsolve(resid, [0.0, 0.0, n0], full_output=True, xtol=1e-13)
    if ier != 1:
        raise RuntimeError(f"holding-point solve failed: {msg}")
    return float(sol[2])


def _holding_rows() -> list[Row]:
    p = surge.SurgeParams()
    hp = surge.holding_point(CURRENT_M_S, p)
    corners = []
    tb = surge.TABLE_4_1
    for a, b, g in itertools.product(*((tb[k].lower, tb[k].upper)
                                       for k in ("alpha", "beta", "gamma"))):
        corners.append(surge.holding_speed(CURRENT_M_S, surge.SurgeParams(alpha=a, beta=b,
                                                                          gamma=g)))
    reproduced = _equilibrium_n(CURRENT_M_S, p, n0=0.5)
    return [Row(
        "steady propeller speed holding station in a -0.1 m/s current", hp.n_rps, reproduced,
        (min(corners), max(corners)), unit="rev/s", source="ch. V.C.1, eq. 5.14 (Table 4.1)",
        note=f"= {60 * reproduced:.1f} rpm. The text's numeric value was an image and is lost; "
             "seed = closed form n = (-gamma u_r + sqrt(gamma^2 u_r^2 + 4 beta F))/(2 beta) with "
             f"u_r = 0.1 m/s, F = -alpha u_r|u_r| = {hp.thrust:.5f} m/s^2 at the Table 4.1 "
             "estimates; reproduced = numerical equilibrium of the surge model's right-hand "
             "side (scipy fsolve); band = range of the closed form over the Table 4.1 bounds "
             "of alpha, beta, gamma.")]


def rows() -> list[Row]:
    """All plant rows."""
    return _wave_rows() + _rayleigh_rows() + _spectrum_rows() + _holding_rows()
