"""The chapter-VII estimator on seas synthesised by the PLANT (cos-2s spreading, random
phases; the estimator shares no code with it): unimodal seas from a fixed sensor and from
the moving vehicle (Doppler-corrected), the bias of skipping the correction at 1.5 m/s, and
the bimodal sea of AUVFEST '98 (swell from 115 deg, 8 s + wind sea from 025 deg, 4 s).

Records are 2 h at 1 Hz (band 0.04-0.4 Hz, Welch 0.01 Hz, ~140 degrees of freedom): at
the 10-30 min of a flown mission the bulk direction of a 25-deg-spread sea scatters by
2-5 deg from realisation to realisation, which is the sampling error, not a bias.
Directions are nautical "from", degrees true.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from firmware_sim.seaway.directional import estimate, peaks_from_deg

sys.path.insert(0, str(Path(__file__).parent))
import _seas  # noqa: E402

FS, DURATION = 1.0, 7200.0
DEPTH = 10.0


@pytest.fixture(scope="module")
def swell_sea():
    return _seas.sea(60.0, 10.0, 8.0, 1.5, seed=21)


@pytest.fixture(scope="module")
def short_sea():
    """Short waves (Tp 5 s, s = 5) at 10 m: the depth transfer changes fast with
    frequency, so the Doppler shift matters most."""
    return _seas.sea(60.0, 5.0, 5.0, 1.0, seed=7)


def _est(sw, speed=0.0, heading=0.0, doppler=True, depth=DEPTH):
    up, e, n, vne = _seas.sample(sw, FS, DURATION, depth, speed, heading)
    return estimate(up, e, n, FS, depth=depth, water_depth=_seas.WATER_DEPTH,
                    velocity_ne=vne, doppler=doppler)


def test_unimodal_fixed_sensor(swell_sea):
    d0, s0 = _seas.truth(swell_sea)
    est = _est(swell_sea)
    assert abs(_seas.angle_diff(est.bulk_from_deg, d0)) <= 3.0
    assert abs(est.bulk_spread_deg - s0) <= 5.0
    assert est.hs_m == pytest.approx(swell_sea.hs, rel=0.1)
    assert est.tp_s == pytest.approx(8.0, abs=1.0)
    assert est.summary()["direction_convention"].startswith("nautical, direction waves come FROM")


@pytest.mark.parametrize("heading", [0.0, 150.0])
def test_unimodal_moving_vehicle_after_doppler_correction(swell_sea, heading):
    d0, s0 = _seas.truth(swell_sea)
    est = _est(swell_sea, speed=1.5, heading=heading)
    assert est.doppler and est.doppler_iterations > 1
    assert abs(_seas.angle_diff(est.bulk_from_deg, d0)) <= 3.0
    assert abs(est.bulk_spread_deg - s0) <= 5.0
    assert est.hs_m == pytest.approx(swell_sea.hs, rel=0.1)


def test_doppler_bias_at_1p5_mps_and_its_removal(short_sea):
    """Beam-on at 1.5 m/s (heading 330, waves from 060): measured (seed 7) raw bias about
    -15 deg, corrected about -1 deg. The dissertation's 5-7 deg lies between this short
    sea and the 8 s swell above (raw bias there ~2 deg): the bias grows with the change of
    the depth transfer across the Doppler shift."""
    d0, s0 = _seas.truth(short_sea)
    raw = _est(short_sea, 1.5, 330.0, doppler=False)
    cor = _est(short_sea, 1.5, 330.0, doppler=True)
    bias_raw = _seas.angle_diff(raw.bulk_from_deg, d0)
    bias_cor = _seas.angle_diff(cor.bulk_from_deg, d0)
    print(f"Doppler bias at 1.5 m/s: raw {bias_raw:+.2f} deg, corrected {bias_cor:+.2f} deg; "
          f"Tp raw {raw.tp_s:.2f} s, corrected {cor.tp_s:.2f} s")
    assert abs(bias_raw) >= 3.0
    assert abs(bias_cor) <= 3.0 and abs(bias_cor) <= abs(bias_raw) / 3.0
    assert abs(cor.bulk_spread_deg - s0) <= 5.0
    assert abs(cor.tp_s - 5.0) < abs(raw.tp_s - 5.0) or cor.tp_s == pytest.approx(5.0, abs=0.3)


def test_bimodal_sea_mem_resolves_both_systems_cosine_fit_cannot():
    """Swell from 115 deg (8 s) + wind sea from 025 deg (4 s), sensor at 5 m. From the same
    energy-weighted bulk moments the MEM has a peak within 10 deg of each system; the
    cos-2s fit, unimodal by form, puts its one peak between them, more than 10 deg from
    both (ch. VII.U.a)."""
    sw = _seas.sea(115.0, 15.0, 8.0, 1.0, seed=11) + _seas.sea(25.0, 8.0, 4.0, 0.8, seed=12)
    est = _est(sw, depth=5.0)
    g = est.grid_from_deg
    mem_peaks = [p for p, _ in peaks_from_deg(est.bulk_mem(), g)]
    cos_peaks = [p for p, _ in peaks_from_deg(est.bulk_cos2s(), g)]
    print(f"bulk MEM peaks {mem_peaks}, cos-2s peak {cos_peaks}, bulk mean "
          f"{est.bulk_from_deg:.1f} deg")
    for system in (115.0, 25.0):
        assert min(abs(_seas.angle_diff(p, system)) for p in mem_peaks) <= 10.0
        assert min(abs(_seas.angle_diff(p, system)) for p in cos_peaks) > 10.0
    assert len(cos_peaks) == 1
