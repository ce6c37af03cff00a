"""Speed -> voltage maps fitted from (voltage, shaft speed) data, one per shaft."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_sim.control.voltage_map import ShaftVoltageMaps, VoltageMap


def motor_data(friction_v: float, rng: np.random.Generator, n_pts: int = 80):
    """Synthetic identification pairs from a DC motor with quadratic propeller load.

    V = friction_v + 1.1 n + 0.12 n^2 (n >= 0, rev/s): armature drop + back EMF + load.
    Speeds are measured with 0.05 rev/s noise; voltages 0.5-17 V as in open-loop runs.
    """
    v = np.sort(rng.uniform(0.5 + friction_v, 17.0, n_pts))
    # invert V(n) for the true speed
    n_true = (-1.1 + np.sqrt(1.21 + 4 * 0.12 * (v - friction_v))) / (2 * 0.12)
    return v, n_true + rng.normal(0.0, 0.05, n_pts)


def true_speed_at(v: float, friction_v: float) -> float:
    return (-1.1 + np.sqrt(1.21 + 4 * 0.12 * (v - friction_v))) / (2 * 0.12)


def test_map_inverts_the_data_and_extrapolates_to_the_24v_speed():
    rng = np.random.default_rng(0)
    maps = {}
    for shaft, fv in (("port", 0.3), ("starboard", 5.5)):
        v, n = motor_data(fv, rng)
        m = VoltageMap.fit(v, n, degree=3)
        V, sat = m.voltage(n)
        assert not sat.any()
        assert np.sqrt(np.mean((V - v) ** 2)) < 0.15  # volts
        assert np.max(np.abs(V - v)) < 0.5
        assert m.odd_extension
        maps[shaft] = m
        assert m.max_speed() == pytest.approx(true_speed_at(24.0, fv), abs=0.5)
    # the starboard train has more friction: fewer revs at 24 V
    assert maps["starboard"].max_speed() < maps["port"].max_speed()
    both = ShaftVoltageMaps(maps["port"], maps["starboard"])
    out = both.voltages(np.array([5.0, 9.5]))
    assert out["port"][1].tolist() == [False, False]
    assert out["starboard"][1].tolist() == [False, True]
    assert out["starboard"][0][1] == 24.0


def test_odd_extension_and_astern_limit():
    rng = np.random.default_rng(1)
    v, n = motor_data(0.3, rng)
    m = VoltageMap.fit(v, n)
    V_a, _ = m.voltage(4.0)
    V_s, _ = m.voltage(-4.0)
    assert V_s == pytest.approx(-V_a)
    V, sat = m.voltage(np.array([-30.0, 30.0]))
    assert V.tolist() == [-24.0, 24.0] and sat.all()


def test_two_sided_data_fit_directly():
    rng = np.random.default_rng(2)
    v, n = motor_data(0.3, rng)
    # astern less efficient: more voltage for the same revs
    m = VoltageMap.fit(np.concatenate([v, -1.2 * v]), np.concatenate([n, -n]))
    assert not m.odd_extension
    assert abs(m.voltage(-4.0)[0]) > abs(m.voltage(4.0)[0])


def test_bad_inputs_raise_naming_them():
    with pytest.raises(ValueError, match="length"):
        VoltageMap.fit([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="voltages"):
        VoltageMap.fit([1.0, np.nan, 3.0, 4.0, 5.0], [1, 2, 3, 4, 5])
    with pytest.raises(ValueError, match="shaft_speeds"):
        VoltageMap.fit([1.0, 2.0, 3.0, 4.0, 5.0], [1, 2, np.inf, 4, 5])
    with pytest.raises(ValueError, match="distinct"):
        VoltageMap.fit([1.0, 2.0, 3.0], [1.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="degree"):
        VoltageMap.fit([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], degree=0)
    with pytest.raises(ValueError, match="v_limit"):
        VoltageMap.fit([1.0, 2.0, 3.0, 4.0, 5.0], [1, 2, 3, 4, 5], v_limit=-1.0)
    with pytest.raises(ValueError, match="increasing"):
        VoltageMap.fit([5.0, 4.0, 3.0, 2.0, 1.0], [1, 2, 3, 4, 5])
    rng = np.random.default_rng(3)
    m = VoltageMap.fit(*motor_data(0.3, rng))
    with pytest.raises(ValueError, match="n_cmd"):
        m.voltage(np.nan)


@pytest.mark.parametrize("two_sided", [False, True])
def test_voltage_of_one_speed_gives_voltage_bits(two_sided):
    """The motor task's per-tick map (Python floats) equals voltage() bit for bit, at the
    limits, at +-0 and beyond saturation; a non-finite speed is refused like voltage()."""
    rng = np.random.default_rng(2)
    n = np.array([0.0, 1.5, 3.0, 4.4, 5.8, 7.1, 8.4])
    v = np.array([0.0, 4.0, 8.0, 12.0, 16.0, 20.0, 24.0]) + rng.normal(0.0, 0.1, 7)
    if two_sided:
        n, v = np.concatenate([-n[:0:-1], n]), np.concatenate([-v[:0:-1] - 0.3, v])
    vm = VoltageMap.fit(v, n)
    assert vm.odd_extension is not two_sided
    speeds = np.concatenate([rng.uniform(-12.0, 12.0, 3000), [0.0, -0.0, 8.4, -8.4, 1e-300]])
    for s in speeds:
        ref, ref_sat = vm.voltage(float(s))
        got, sat = vm.voltage_of(float(s))
        assert type(got) is float and type(sat) is bool
        assert np.float64(got).tobytes() == np.asarray(ref).tobytes(), s
        assert sat == bool(ref_sat)
    assert vm.voltage_of(12.0)[1] and not vm.voltage_of(1.0)[1]
    with pytest.raises(ValueError, match="n_cmd"):
        vm.voltage_of(float("nan"))
