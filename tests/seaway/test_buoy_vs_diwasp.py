"""The shipped real buoy record (Sofar Spotter displacements, hil.data.BUOY_RECORD; x east,
y north, z up) through the estimator, against a public reference estimator run on the same
record here: DIWASP's Python port (``diwasp`` 0.1.1, IMLM - the iterated maximum-likelihood
method, which refines EMLM until the estimate reproduces the measured cross-spectra; EMLM
itself is known to broaden the distribution: on this record its bulk spread is ~55 deg).

Conventions (checked first, on a synthetic buoy with a known direction): diwasp documents
its directions as cartesian "toward" (anticlockwise from +x = east) and labels them
nautical; for displacement sensors its mean direction comes out 180 deg from that reading,
so its nautical "from" is (90 - dm) mod 360 here. Spread: both sides are compared as the
Kuik circular spread sqrt(2 (1 - m1)) of the energy-weighted bulk distribution (diwasp's own
``spread`` is sqrt(-2 ln m1), a different definition). Band 0.04-0.4 Hz, 0.01 Hz bins.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.seaway.directional import estimate
from hil.data import BUOY_RECORD, data_file
from plant.seaway.record import load_spotter_csv, sample_rate

# diwasp's deep-water transfer overflows cosh harmlessly (1/inf = 0)
pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")

sys.path.insert(0, str(Path(__file__).parent))
import _seas  # noqa: E402

BAND = (0.04, 0.4)
FREQS = np.arange(0.04, 0.4001, 0.01)
DEEP = 1000.0  # m: the Spotter was in deep water for these periods (kh > pi above 0.04 Hz)


def diwasp_bulk(z, x, y, fs) -> tuple[float, float]:
    """(mean from [deg true], Kuik spread [deg]) of diwasp's IMLM spectrum."""
    from diwasp import EstimationMethod, EstimationParameters, InstrumentData, SensorType, dirspec

    inst = InstrumentData(data=np.stack([z, x, y], axis=1),
                          layout=np.array([[0.0] * 3, [0.0] * 3, [DEEP] * 3]),
                          datatypes=[SensorType.ELEV, SensorType.DSPX, SensorType.DSPY],
                          depth=DEEP, fs=fs)
    spec, info = dirspec(inst, EstimationParameters(method=EstimationMethod.IMLM,
                                                    nfft=int(round(fs / 0.01)), dres=180,
                                                    smooth=False), freqs=FREQS, verbose=0)
    w = np.asarray(spec.S).real.sum(axis=0)
    th = np.radians(np.asarray(spec.dirs))
    m1 = np.hypot((w * np.cos(th)).sum(), (w * np.sin(th)).sum()) / w.sum()
    return float((90.0 - info.dm) % 360.0), float(np.degrees(np.sqrt(2.0 * (1.0 - m1))))


def synthetic_buoy(direction_from_deg: float, fs: float, n: int):
    """Displacements of a surface particle (deep water) in a plant-synthesised sea:
    z = sum a cos chi, horizontal = -a coth(kh) sin chi along the propagation bearing."""
    sw = _seas.sea(direction_from_deg, 10.0, 8.0, 2.0, seed=5, n_freq=600, n_dir=12)
    t = np.arange(n) / fs
    chi = -np.outer(t, sw.omega) + sw.phase
    beta = sw.direction_from + np.pi
    horiz = -np.sin(chi) * (sw.amplitude / np.tanh(sw.k * sw.water_depth))
    z = np.cos(chi) @ sw.amplitude
    return z, horiz @ np.sin(beta), horiz @ np.cos(beta), _seas.truth(sw)


def test_diwasp_convention_on_a_synthetic_buoy():
    z, x, y, (d0, _) = synthetic_buoy(300.0, 1.0, 3600)
    ours = estimate(z, x, y, 1.0, kind="displacement", band_hz=BAND)
    ref_from, _ = diwasp_bulk(z, x, y, 1.0)
    assert abs(_seas.angle_diff(ours.bulk_from_deg, d0)) <= 3.0
    assert abs(_seas.angle_diff(ref_from, d0)) <= 5.0


def test_real_buoy_record_agrees_with_diwasp():
    t, x, y, z = load_spotter_csv(data_file(BUOY_RECORD))
    fs = sample_rate(t)
    ours = estimate(z, x, y, fs, kind="displacement", band_hz=BAND)
    ref_from, ref_spread = diwasp_bulk(z, x, y, fs)
    print(f"buoy record: ours from {ours.bulk_from_deg:.1f} deg, spread "
          f"{ours.bulk_spread_deg:.1f} deg, Hs {ours.hs_m:.2f} m, Tp {ours.tp_s:.1f} s; "
          f"diwasp IMLM from {ref_from:.1f} deg, spread {ref_spread:.1f} deg")
    assert abs(_seas.angle_diff(ours.bulk_from_deg, ref_from)) <= 10.0
    assert abs(ours.bulk_spread_deg - ref_spread) <= 10.0
    # the data README: Hs ~3.0 m, Tp ~8.5 s, from ~219 deg
    assert ours.hs_m == pytest.approx(3.0, abs=0.2)
    assert ours.tp_s == pytest.approx(8.5, abs=1.0)
    assert abs(_seas.angle_diff(ours.bulk_from_deg, 219.0)) <= 10.0
