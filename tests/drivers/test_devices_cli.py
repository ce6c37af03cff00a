"""``phoenix-hil devices capture|serve``; the captured PD0 file read by an independent PD0
reader (adcpreader 0.2.1, run in a subprocess under a timeout because it loops forever on a
bad checksum) agrees with truth.csv."""

from __future__ import annotations

import csv
import json
import shlex
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from drivers import pd4, pd6
from hil.cli import main

PEER = textwrap.dedent("""
    import json, sys
    from adcpreader.rdi_reader import PD0
    out = []
    for e in PD0().ensemble_generator_per_file(sys.argv[1]):
        bt, vl = e["bottom_track"], e["variable_leader"]
        out.append({"vel": [bt[f"BTVel{i}"] for i in range(1, 5)],
                    "range": [bt[f"Range{i}"] for i in range(1, 5)],
                    "heading": vl["Heading"], "pitch": vl["Pitch"], "roll": vl["Roll"],
                    "temp": vl["Temp"], "ens": vl["Ensnum"],
                    "frame": e["fixed_leader"]["CoordXfrm"]})
    print(json.dumps(out))
""")


def peer_read(path: Path) -> list[dict]:
    res = subprocess.run([sys.executable, "-c", PEER, str(path)], capture_output=True,
                         text=True, timeout=60, check=True)
    return json.loads(res.stdout)


def read_truth(path: Path) -> list[dict[str, float]]:
    with path.open() as fh:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def capture(tmp: Path, fmt: str, duration: float, *extra: str) -> Path:
    assert main(["devices", "capture", "dvl", "--format", fmt, "--duration", str(duration),
                 "--out", str(tmp), *extra]) == 0
    return tmp / f"dvl.{fmt}"


def test_pd0_capture_read_by_adcpreader_equals_truth_csv(tmp_path):
    # bottom lock lost for part of the run: altitude 15.2 +/- 15.1 m, past 30 m and 0.3 m
    cfg = tmp_path / "cfg.toml"
    cfg.write_text("[truth]\naltitude_m = 15.2\naltitude_swing_m = 15.1\ndepth_m = 20.0\n")
    wire = capture(tmp_path, "pd0", 60, "--config", str(cfg))
    truth = read_truth(tmp_path / "truth.csv")
    peer = peer_read(wire)
    assert len(peer) == len(truth) == 120  # 2 Hz for 60 s; adcpreader keeps every ensemble
    assert wire.stat().st_size == sum(r["nbytes"] for r in truth) == 120 * 225
    locked = [r["enc_locked"] == 1.0 for r in truth]
    assert 10 < sum(locked) < 110  # both regimes present
    for p, r, lock in zip(peer, truth, locked, strict=True):
        assert p["frame"] == "Instrument" and p["ens"] == r["enc_ensemble"] == r["index"] + 1
        # what the frame encodes, as the independent reader decodes it
        assert p["heading"] == pytest.approx(r["enc_heading_deg"], abs=1e-9)
        assert (p["pitch"], p["roll"], p["temp"]) == pytest.approx(
            (r["enc_pitch_deg"], r["enc_roll_deg"], r["enc_temperature_c"]), abs=1e-9)
        # ... and the true values within quantisation (0.01 deg, 0.01 C)
        assert p["heading"] == pytest.approx(r["true_heading_deg"], abs=0.005 + 1e-9)
        assert p["pitch"] == pytest.approx(r["true_pitch_deg"], abs=0.005 + 1e-9)
        assert p["roll"] == pytest.approx(r["true_roll_deg"], abs=0.005 + 1e-9)
        assert p["temp"] == pytest.approx(r["true_temperature_c"], abs=0.005 + 1e-9)
        if lock:
            assert p["vel"] == pytest.approx([r[f"enc_vel_{i}"] for i in range(1, 5)], abs=1e-9)
            assert p["range"] == pytest.approx([r[f"enc_range_{i}"] for i in range(1, 5)],
                                               abs=1e-9)
            # PD0, instrument frame X starboard Y forward Z up, bottom relative to the
            # instrument: (-v_stbd, -v_fwd, +v_down), noise 0.3 cm/s -> 5 sigma + 0.5 mm/s
            u, v, w = (r[f"true_ground_velocity_body_{a}"] for a in "xyz")
            assert p["vel"][:3] == pytest.approx([-v, -u, w], abs=0.0155)
            # vertical ranges of tilted beams: within 1 % of the altitude at these tilts
            assert sum(p["range"]) / 4 == pytest.approx(r["true_altitude_m"], rel=0.01)
        else:
            assert p["vel"] == [-32.768] * 4 and p["range"] == [0.0] * 4
            alt = r["true_altitude_m"]
            assert alt > 30.0 or alt < 0.3
    alts = [r["true_altitude_m"] for r, lock in zip(truth, locked, strict=True) if not lock]
    assert min(alts) < 0.3 and max(alts) > 30.0  # both limits exercised


def test_pd0_capture_without_noise_equals_truth_within_quantisation(tmp_path):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text("[dvl]\nnoise_std_m_s = 0.0\n")
    wire = capture(tmp_path, "pd0", 10, "--config", str(cfg))
    for p, r in zip(peer_read(wire), read_truth(tmp_path / "truth.csv"), strict=True):
        u, v, w = (r[f"true_ground_velocity_body_{a}"] for a in "xyz")
        assert p["vel"] == pytest.approx([-v, -u, w, 0.0], abs=0.0005 + 1e-9)


@pytest.mark.parametrize("fmt", ["pd4", "pd5", "pd6"])
def test_other_formats_capture_decodes_to_truth_csv(tmp_path, fmt):
    wire = capture(tmp_path, fmt, 5)
    truth = read_truth(tmp_path / "truth.csv")
    data = wire.read_bytes()
    if fmt == "pd6":
        dec, asm = pd6.Pd6Decoder(), pd6.Pd6Assembler()
        groups = [g for g in (asm.add(x) for x in dec.feed(data)) if g]
        vels = [g["BI"].values for g in groups]
    else:
        dec = pd4.Pd4Decoder()
        vels = [r.velocity_m_s for r in dec.feed(data)]
    assert dec.stats.bytes_skipped == 0 and len(vels) == len(truth) == 10
    for vel, r in zip(vels, truth, strict=True):
        assert vel == pytest.approx([r[f"enc_vel_{i}"] for i in range(1, 5)], abs=1e-9)
        u, v, w = (r[f"true_ground_velocity_body_{a}"] for a in "xyz")
        # PD4/PD6: instrument over the bottom: (+v_stbd, +v_fwd, -v_down)
        assert vel[:3] == pytest.approx([v, u, -w], abs=0.0155)


def test_capture_is_deterministic_for_a_seed(tmp_path):
    a = capture(tmp_path / "a", "pd0", 5, "--seed", "7").read_bytes()
    b = capture(tmp_path / "b", "pd0", 5, "--seed", "7").read_bytes()
    c = capture(tmp_path / "c", "pd0", 5, "--seed", "8").read_bytes()
    assert a == b != c


def test_realtime_capture_through_the_pty(tmp_path):
    import os
    import threading

    fds, threads = len(os.listdir("/proc/self/fd")), threading.active_count()
    wire = capture(tmp_path, "pd0", 1.6, "--realtime")
    assert len(os.listdir("/proc/self/fd")) == fds and threading.active_count() == threads
    truth = read_truth(tmp_path / "truth.csv")
    data = wire.read_bytes()
    assert len(truth) == 3 and len(data) == 3 * 225
    # pings 0.5 s apart from the runner's first poll (a few ms after start; more under load)
    t = [r["t"] for r in truth]
    assert np.diff(t) == pytest.approx([0.5, 0.5], abs=1e-9) and 0.5 <= t[0] < 0.55


@pytest.mark.parametrize(("argv", "needle"), [
    (["devices", "capture", "dvl", "--format", "pd9", "--duration", "1", "--out", "x"],
     "--format"),
    (["devices", "capture", "lidar", "--format", "pd0", "--duration", "1", "--out", "x"],
     "DEVICE"),
    (["devices", "capture", "dvl", "--format", "pd0", "--duration", "-1", "--out", "x"],
     "--duration"),
    (["devices", "serve", "--only", "lidar", "--duration", "1"], "--only"),
])
def test_usage_errors_exit_2_naming_the_option(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert needle in capsys.readouterr().err


def test_bad_config_key_is_a_usage_error(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[dvl]\ntp = 1\n")
    with pytest.raises(SystemExit) as exc:
        main(["devices", "capture", "dvl", "--format", "pd0", "--duration", "1", "--out",
              str(tmp_path), "--config", str(cfg)])
    assert exc.value.code == 2 and "tp" in capsys.readouterr().err


def test_serve_prints_each_slave_path_and_stops(capsys):
    assert main(["devices", "serve", "--only", "dvl", "--duration", "1.2"]) == 0
    out = capsys.readouterr().out.splitlines()
    name, path, baud, framing = out[0].split()
    assert (name, baud, framing) == ("dvl", "9600", "8N1") and path.startswith("/dev/pts/")
    assert any(line.startswith("dvl") and "frames 2" in line for line in out[1:])


def test_serve_applies_config_and_stops_on_ctrl_c(tmp_path):
    """A real process: [dvl] settings from the config, the printed path is a working DVL
    port (a pyserial client gets PD0 at the configured rate), SIGINT stops it cleanly -
    even started as a script's background job is, with SIGINT ignored (``trap '' INT``)."""
    import signal
    import time

    from drivers.pd0 import Pd0Decoder
    from drivers.serial_link import open_serial

    cfg = tmp_path / "serve.toml"
    cfg.write_text("seed = 3\n[dvl]\nbaud = 19200\ntp_s = 0.25\n")
    cmd = shlex.join([sys.executable, "-m", "hil.cli", "devices", "serve", "--only", "dvl",
                      "--config", str(cfg)])
    proc = subprocess.Popen(["sh", "-c", f"trap '' INT; exec {cmd}"],
                            stdout=subprocess.PIPE, text=True)
    try:
        name, path, baud, framing = proc.stdout.readline().split()
        assert (name, baud, framing) == ("dvl", "19200", "8N1")
        assert proc.stdout.readline().startswith("serving")
        client = open_serial(path, 19200, timeout=0.1)
        try:
            t_end = time.monotonic() + 1.3
            dec = Pd0Decoder()
            while time.monotonic() < t_end:
                dec.feed(client.read(4096))
        finally:
            client.close()
        assert dec.stats.frames_ok in (4, 5, 6) and dec.stats.frames_bad == 0
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
    assert out.startswith("dvl") and "frames" in out
