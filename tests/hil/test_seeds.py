"""The run seed's streams (hil.seeds) are the SeedSequence children every side drew from
before they shared one module, so a seed keeps its sea, noise and emulator draws."""

import numpy as np
import pytest

from hil import seeds


@pytest.mark.parametrize("seed", [0, 7, 2**40 + 3])
def test_streams_are_the_spawned_children(seed):
    for child, n in ((seeds.SEA, 2), (seeds.SENSOR_NOISE, 2), (seeds.DEVICES, 3)):
        want = np.random.default_rng(np.random.SeedSequence(seed).spawn(n)[child]).random(8)
        got = np.random.default_rng(seeds.stream(seed, child)).random(8)
        assert np.array_equal(got, want)
    assert np.array_equal(seeds.sea_rng(seed).random(8), np.random.default_rng(
        np.random.SeedSequence(seed).spawn(2)[0]).random(8))
    assert np.array_equal(seeds.noise_rng(seed).random(8), np.random.default_rng(
        np.random.SeedSequence(seed).spawn(2)[1]).random(8))
    per_device = [np.random.default_rng(s).random(4) for s in
                  seeds.stream(seed, seeds.DEVICES).spawn(6)]
    legacy = [np.random.default_rng(s).random(4) for s in
              np.random.SeedSequence(seed).spawn(3)[2].spawn(6)]
    assert all(np.array_equal(a, b) for a, b in zip(per_device, legacy, strict=True))


def test_streams_differ():
    draws = [np.random.default_rng(seeds.stream(5, c)).random(4) for c in range(3)]
    assert not np.array_equal(draws[0], draws[1]) and not np.array_equal(draws[1], draws[2])
