"""hil.data: the shipped record is found; PHOENIX_HIL_DATA overrides it or is refused by name."""

import gzip

import numpy as np
import pytest

from hil import data


def test_shipped_record_is_the_hour_at_2p5_hz(monkeypatch):
    monkeypatch.delenv(data.ENV_VAR, raising=False)
    path = data.data_file(data.BUOY_RECORD)
    assert path.name == data.BUOY_RECORD + ".gz"
    rows = np.loadtxt(path, delimiter=",", comments="#")
    assert rows.shape == (9000, 10)
    assert rows[0, :4].tolist() == [2020, 8, 20, 9]


def test_env_folder_overrides_and_plain_csv_wins(monkeypatch, tmp_path):
    shipped = data.data_file(data.BUOY_RECORD)
    (tmp_path / data.BUOY_RECORD).write_bytes(gzip.decompress(shipped.read_bytes()))
    monkeypatch.setenv(data.ENV_VAR, str(tmp_path))
    assert data.data_file(data.BUOY_RECORD) == tmp_path / data.BUOY_RECORD


def test_env_not_a_folder_is_named(monkeypatch, tmp_path):
    monkeypatch.setenv(data.ENV_VAR, str(tmp_path / "nowhere"))
    with pytest.raises(FileNotFoundError, match="PHOENIX_HIL_DATA"):
        data.data_file(data.BUOY_RECORD)


def test_missing_file_names_file_and_folder(monkeypatch, tmp_path):
    monkeypatch.setenv(data.ENV_VAR, str(tmp_path))
    with pytest.raises(FileNotFoundError, match=r"spotter.*not found in"):
        data.data_file(data.BUOY_RECORD)


def test_scenario_with_missing_record_is_refused_by_field(tmp_path):
    from hil import scenario

    with pytest.raises(ValueError, match=r"sea\.record_file: '/nope\.csv' is not a file"):
        scenario.load("harbor-buoy", {"sea.record_file": "/nope.csv"})
    assert scenario.record_path(scenario.load("harbor-buoy").sea).name.startswith("spotter")
