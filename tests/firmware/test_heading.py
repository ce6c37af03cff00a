"""firmware_sim.control.heading: wrap range, shortest-turn sign, gyro-offset sign, rudder
saturation, PD pole placement on the Nomoto model, bad input, no plant import."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_sim.control import heading as ap

ANGLES = st.floats(-1e4, 1e4, allow_nan=False)
GAINS = ap.HeadingGains(kp=1.2, kd=2.0, rudder_limit_rad=0.4)


@given(ANGLES)
def test_wrap_range_and_equivalence(a: float) -> None:
    w = float(ap.wrap_deg(a))
    assert -180.0 < w <= 180.0
    n = (a - w) / 360.0
    assert n == pytest.approx(round(n), abs=1e-9)


def test_wrap_edges() -> None:
    assert ap.wrap_deg([180.0, -180.0, 540.0, 360.0, -0.0, 190.0]).tolist() == \
        [180.0, 180.0, 180.0, 0.0, 0.0, -170.0]


@pytest.mark.parametrize("cmd, head, err", [
    (10.0, 350.0, 20.0), (350.0, 10.0, -20.0), (-170.0, 170.0, 20.0), (190.0, 170.0, 20.0),
    (170.0, -170.0, -20.0), (0.0, 90.0, -90.0)])
def test_heading_error_is_the_short_arc(cmd: float, head: float, err: float) -> None:
    assert float(ap.heading_error_deg(cmd, head)) == pytest.approx(err)


@given(ANGLES, ANGLES)
def test_rudder_turns_the_short_way(cmd: float, head: float) -> None:
    e = math.remainder(cmd - head, 360.0)  # independent of the module's wrap
    out = ap.step(cmd, head, 0.0, GAINS)
    assert abs(out.rudder_rad) <= GAINS.rudder_limit_rad
    if 1e-6 < abs(e) < 180.0:
        assert math.copysign(1.0, out.rudder_rad) == math.copysign(1.0, e)


def test_saturation_and_rate_damping() -> None:
    big = ap.step(90.0, 0.0, 0.0, GAINS)
    assert big.rudder_rad == 0.4 and big.saturated and big.error_deg == 90.0
    small = ap.step(1.0, 0.0, 0.0, GAINS)
    assert not small.saturated and small.rudder_rad == pytest.approx(1.2 * math.radians(1.0))
    damp = ap.step(0.0, 0.0, 2.0, GAINS)  # on course, yawing to starboard: rudder to port
    assert damp.rudder_rad == pytest.approx(-2.0 * math.radians(2.0))


def test_gyro_offset_sign() -> None:
    true, offset = 100.0, 5.0
    measured = true + offset  # the gyro reads true + offset
    assert float(ap.corrected_heading_deg(measured, offset)) == pytest.approx(true)
    wrong = float(ap.corrected_heading_deg(measured, offset, sign=1))
    assert wrong - true == pytest.approx(2 * (measured - true))  # the sea-trial doubling
    assert float(ap.corrected_heading_deg(2.0, 5.0)) == pytest.approx(357.0)  # wraps
    with pytest.raises(ValueError, match="sign"):
        ap.corrected_heading_deg(2.0, 5.0, sign=0)


@pytest.mark.parametrize("wn, zeta", [(0.5, 0.9), (1.0, 0.7), (0.3, 1.2)])
def test_pd_gains_place_the_nomoto_closed_loop(wn: float, zeta: float) -> None:
    k, t = 0.502, 2.324
    g = ap.pd_gains(k, t, wn, zeta)
    roots = np.roots([t, 1.0 + k * g.kd, k * g.kp])
    assert np.prod(roots).real == pytest.approx(wn * wn)
    assert -np.sum(roots).real == pytest.approx(2 * zeta * wn)


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="kd < 0"):
        ap.pd_gains(0.5, 2.3, 0.1, 0.5)
    with pytest.raises(ValueError, match="zeta"):
        ap.pd_gains(0.5, 2.3, 0.5, -1.0)
    with pytest.raises(ValueError, match="heading_deg"):
        ap.step(0.0, float("nan"), 0.0, GAINS)
    with pytest.raises(ValueError, match="rudder_limit_rad"):
        ap.HeadingGains(1.0, 1.0, 0.0)


def test_does_not_import_plant() -> None:
    code = ("import sys, firmware_sim.control.heading; "
            "sys.exit(any(m == 'plant' or m.startswith('plant.') for m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0
