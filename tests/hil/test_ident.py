"""Issue 14: chapter-IV identification (identify) on flights of the project's plant.

Truth: plant.surge with the Table 4.1 values on the eq. 2.94 hull (neutrally buoyant,
symmetric thrust) and ideal propulsion (the shafts turn at the input), flown in-process with
the dissertation's square-wave input (hil.excite); measured: the study's simulated ADV
(6 Hz, vendor noise at +/-200 cm/s) and DVL (2 Hz, 0.3 cm/s).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.control.ident import Channel
from hil import excite, ident_data, identify, scenario
from hil.cli import main
from plant.surge import TABLE_4_1

ONE_DESIGN_S = 355.0


def _flight(duration_s: float, **ovr):
    s = scenario.load("excite", {"run.duration_s": duration_s, "vehicle.propulsion": "ideal",
                                 **ovr})
    return excite.fly(s)


@pytest.fixture(scope="module")
def flight_csv(tmp_path_factory) -> tuple[Path, dict]:
    cols = _flight(2 * ONE_DESIGN_S)
    path = tmp_path_factory.mktemp("ident") / "flight.csv"
    excite.write_csv(cols, path)
    return path, cols


def test_noise_free_recovery_within_2_and_10_percent(flight_csv):
    path, cols = flight_csv
    data = ident_data.load(path)
    data.channels = {"adv": Channel("adv", np.arange(data.t.size, dtype=float),
                                    cols["true_u_r"])}
    out = identify.identify(data, identify.IdentifyConfig(velocity="adv"))
    p = out["stage2"]["parameters"]
    for name, tol in (("alpha", 0.02), ("tau", 0.02), ("beta", 0.10), ("gamma", 0.10)):
        truth = TABLE_4_1[name].estimate
        assert abs(p[name]["estimate"] - truth) <= tol * abs(truth), (name, p[name])
    assert out["held_out"]["adv"]["nrmse"] < 0.01
    # the chapter-IV Euler regression itself is biased on continuous-time data (documented)
    assert abs(out["stage1"]["parameters"]["tau"]["error_pct"]) > 5.0


def test_noisy_flight_inside_published_bounds_and_tracks_held_out_velocity(flight_csv):
    path, _ = flight_csv
    out = identify.identify(ident_data.load(path))
    for ch in ("adv", "dvl"):
        # noise floor: ADV 1 cm/s, DVL 0.3 cm/s on a ~0.3 m/s std signal
        assert out["held_out"][ch]["nrmse"] < 0.06, out["held_out"]
    assert out["whiteness"]["stage2_dvl"]["p_value"] > 0.01  # white measurement noise left
    assert not out["whiteness"]["stage1_innovations"]["white_at_5pct"]  # as Fig. 4.7
    p = out["stage2"]["parameters"]
    for name in ("alpha", "beta", "gamma", "tau"):  # measured tau +0.4 %, sigma 0.45 %
        truth = TABLE_4_1[name].estimate
        assert p[name]["in_published_band"], (name, p[name])
        assert p[name]["lower"] <= truth <= p[name]["upper"], (name, p[name])


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_noisy_long_flight_inside_published_bounds_and_truth_inside_own():
    cols = _flight(12 * ONE_DESIGN_S)
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "flight.csv"
        excite.write_csv(cols, path)
        out = identify.identify(ident_data.load(path))
    p = out["stage2"]["parameters"]
    for name in ("alpha", "beta", "gamma", "tau"):
        truth = TABLE_4_1[name].estimate
        assert p[name]["in_published_band"], (name, p[name])
        assert p[name]["lower"] <= truth <= p[name]["upper"], (name, p[name])


def _write(path: Path, header: list[str], rows: list[list]) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return path


def _exit_code(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def test_bad_inputs_exit_2_naming_the_problem(tmp_path, capsys):
    t = [k * 0.125 for k in range(400)]
    no_vel = _write(tmp_path / "a.csv", ["time", "n_cmd"], [[x, 1.0] for x in t])
    assert _exit_code(["identify", str(no_vel)]) == 2
    assert "no velocity channel" in capsys.readouterr().err
    nan = _write(tmp_path / "b.csv", ["time", "n_cmd", "adv_u_r"],
                 [[x, "nan" if k == 7 else 1.0, 0.1] for k, x in enumerate(t)])
    assert _exit_code(["identify", str(nan)]) == 2
    err = capsys.readouterr().err
    assert "n_cmd" in err and "row 9" in err
    short = _write(tmp_path / "c.csv", ["time", "n_cmd", "adv_u_r"],
                   [[x, 1.0 if k % 40 < 20 else -1.0, 0.1] for k, x in enumerate(t[:60])])
    assert _exit_code(["identify", str(short)]) == 2
    assert "too short" in capsys.readouterr().err
    no_input = _write(tmp_path / "d.csv", ["time", "adv_u_r"], [[x, 0.1] for x in t])
    assert _exit_code(["identify", str(no_input)]) == 2
    assert "no input channel" in capsys.readouterr().err
    junk = tmp_path / "run.mcap"
    junk.write_bytes(b"not an mcap file")
    assert _exit_code(["identify", str(junk)]) == 2
    assert "no complete tick" in capsys.readouterr().err
    assert _exit_code(["identify", str(tmp_path / "missing.mcap")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_log_without_the_needed_channels_exits_2_naming_them(tmp_path, capsys):
    from firmware_sim.demo import demo_config
    from firmware_sim.supervisor import Executive

    path = tmp_path / "demo.mcap"
    ex = Executive(demo_config(mode="lockstep", log=str(path)))
    ex.start()
    assert ex.run(ticks=8)["exit_code"] == 0
    assert _exit_code(["identify", str(path)]) == 2
    err = capsys.readouterr().err
    assert "n_cmd" in err and "adv_vel_body or dvl_vel_body" in err


def test_shaft_lag_recovered_from_voltage_steps():
    rho = np.exp(-0.125 / 0.2)  # the plant's 0.2 s motor lag at 8 Hz
    volts = np.repeat([[5.0, 6.0], [-8.0, -7.0], [12.0, 11.0], [3.0, 2.0], [-4.0, -5.0]],
                      40, axis=0)
    target = 0.4 * volts
    s = np.zeros_like(volts)
    for k in range(1, volts.shape[0]):
        s[k] = target[k - 1] + (s[k - 1] - target[k - 1]) * rho
    assert ident_data.shaft_lag(s, volts) == pytest.approx(rho, rel=1e-3)
    n2, n1, src = ident_data._inputs(np.zeros(volts.shape[0]), s, volts)
    k = 41  # the tick after a step: mean of n|n| along the exponential path
    tt = np.linspace(0, 1, 2001)
    path = target[k] + (s[k] - target[k]) * rho**tt[:, None]
    assert n2[k] == pytest.approx(np.mean(np.trapezoid(path * np.abs(path), tt, axis=0)),
                                  rel=1e-4)
    assert "lag 1.60 ticks" in src
