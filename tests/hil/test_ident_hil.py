"""Issue 14 through the full HIL stack (slow): excite --hil flies the open-loop input in
lockstep (the open-loop task in the firmware's controller slot), identify reads the MCAP log
- the ADV (6 Hz, 0.1 mm/s quantum, vendor noise at +/-200 cm/s), the DVL bottom track
(2 Hz, 1 mm/s PD0 quantum), the motor-status shaft speeds and the shaft voltages."""

from __future__ import annotations

import pytest

from hil import ident_data, identify
from hil.cli import main
from plant.surge import TABLE_4_1


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_hil_identification_against_table_4_1(tmp_path):
    assert main(["excite", "--hil", "--out", str(tmp_path)]) == 0
    log = tmp_path / "run.mcap"
    data = ident_data.load(log)
    assert set(data.channels) == {"adv", "dvl"}  # the DVL has bottom lock (20 m of water)
    out = identify.identify(data)
    p = out["stage2"]["parameters"]
    # measured (seed 1): alpha +0.2 %, beta +0.4 %, gamma -1.2 %, tau +0.6 % (3.118 s, the
    # band's upper edge is 3.1197 s); the run's own 95 % sigma on tau is 0.45 %
    for name in ("alpha", "beta", "gamma", "tau"):
        truth = TABLE_4_1[name].estimate
        assert p[name]["in_published_band"], (name, p[name])
        assert p[name]["lower"] <= truth <= p[name]["upper"], (name, p[name])
    assert "lag 1.6" in data.input_source  # the motors' 0.2 s lag found in the shaft record
    for ch in ("adv", "dvl"):
        assert out["held_out"][ch]["nrmse"] < 0.05
    maps = out["voltage_maps"]
    assert maps is not None and set(maps) == {"port", "stbd"}
    # the starboard train is the slower one (chapter IV.E: ~8.5 vs ~10 rev/s at 24 V)
    assert maps["stbd"]["speed_at_24v_rps"] < maps["port"]["speed_at_24v_rps"]
