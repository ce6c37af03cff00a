"""ST725-like sonar: frame layout and codec, the emulated head over placed targets, and the
cluster identification (threshold, contiguous clusters, size limits, centroids)."""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest

from drivers.sonar import SonarDecoder, SonarHead, encode_ping
from drivers.truth import Reflector
from firmware_sim.sonar import find_targets, sweep_image
from hil.cli import main


def test_frame_layout_bytes():
    data = np.arange(64, dtype=np.uint8)
    f = encode_ping(bearing_units=16, range_dm=100, step_units=32, counter=7, intensity=data)
    assert len(f) == 80 and f[:2] == b"@S"
    assert struct.unpack_from("<HBBHHHH", f, 2) == (80, 0x02, 64, 16, 100, 32, 7)
    assert f[14:78] == data.tobytes()
    assert int.from_bytes(f[78:], "little") == sum(f[4:78]) % 65536


def test_decoder_resyncs_and_rejects_bad_checksum():
    good = [encode_ping(b * 16, 200, 16, b, np.full(128, b, np.uint8)) for b in range(3)]
    bad = bytearray(good[1])
    bad[20] ^= 0xFF
    stream = b"\x00@S\x13garbage" + good[0] + bytes(bad) + good[2][:30]
    dec = SonarDecoder()
    pings = dec.feed(stream)
    pings += dec.feed(good[2][30:])
    assert [p.counter for p in pings] == [0, 2]
    assert dec.stats.frames_bad >= 1
    assert pings[1].bearing_deg == pytest.approx(2 * 0.9) and pings[1].range_m == 20.0
    st = dec.stats
    assert st.bytes_total == st.bytes_ok + st.bytes_skipped + dec.buffered


@pytest.mark.parametrize("range_m,step", [(20.0, 0.9), (20.0, 3.6), (10.0, 1.8)])
def test_targets_found_within_one_bin_and_one_step(range_m, step):
    pose, heading = (3.0, -2.0), 40.0
    placed = [(6.0, 4.0), (-5.0, 2.0), (1.0, -8.0)]
    head = SonarHead([Reflector(n + pose[0], e + pose[1], 0.0) for n, e in placed], range_m, step,
                     rng=np.random.default_rng(1))
    assert head.nbins == (64 if range_m <= 10 else 128)
    b, img, r = sweep_image(SonarDecoder().feed(head.sweep((*pose, 0.0), heading)))
    res = find_targets(b, img, r, pose, heading)
    assert len(res.targets) == len(placed)
    for n, e in placed:
        rng_true = math.hypot(n, e)
        brg_true = math.degrees(math.atan2(e, n)) % 360.0
        t = min(res.targets, key=lambda x: math.hypot(x.north_m - pose[0] - n,
                                                      x.east_m - pose[1] - e))
        assert abs(t.range_m - rng_true) <= head.bin_m
        assert abs((t.bearing_true_deg - brg_true + 180) % 360 - 180) <= step


def test_specks_below_the_size_limit_are_rejected():
    head = SonarHead([Reflector(7.0, 7.0, 0.0)], 20.0, 0.9, rng=np.random.default_rng(2),
                     speck_rate=0.01)  # ~500 isolated specks of 40-120 in one sweep
    b, img, r = sweep_image(SonarDecoder().feed(head.sweep()))
    assert (img > 40).sum() > 250
    res = find_targets(b, img, r)
    assert len(res.targets) == 1 and res.rejected_small > 250
    assert math.hypot(res.targets[0].north_m - 7.0, res.targets[0].east_m - 7.0) < 0.3
    assert len(find_targets(b, img, r, min_cells=1).targets) > 100  # they are real clusters


def test_a_target_across_the_bow_is_one_cluster():
    head = SonarHead([Reflector(9.0, 0.0, 0.0)], 20.0, 0.9, rng=np.random.default_rng(3))
    b, img, r = sweep_image(SonarDecoder().feed(head.sweep()))
    res = find_targets(b, img, r)
    assert len(res.targets) == 1 and res.targets[0].north_m == pytest.approx(9.0, abs=0.16)


def test_cli(tmp_path, capsys):
    out, js = tmp_path / "s.bin", tmp_path / "s.json"
    assert main(["sonar", "--simulate", str(out), "--target=8,3", "--target=-5,12",
                 "--json", str(js)]) == 0
    got = sorted((round(t["north_m"]), round(t["east_m"]))
                 for t in json.loads(js.read_text())["targets"])
    assert got == [(-5, 12), (8, 3)]
    capsys.readouterr()
    (tmp_path / "run.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 40)
    for argv, msg in ((["sonar", str(tmp_path / "none.bin")], "no such file"),
                      (["sonar", str(js)], "no valid sonar frame"),
                      (["sonar", "--simulate", str(out), "--target=1,1", "--range", "500"],
                       "--range: 1..100 m"),
                      (["sonar", str(tmp_path / "run.mcap")], "no sonar channel")):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2 and msg in capsys.readouterr().err
