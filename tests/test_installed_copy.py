"""A pip-installed copy of the project stands on its own: it finds its shipped data run from any
directory, with no ``shared/`` folder anywhere above it and ``PHOENIX_HIL_DATA`` unset.

The project is built into a wheel and installed (without dependencies: the test's own
interpreter has them) into a temporary folder that is put first on ``sys.path``; each command
runs with a temporary working directory, and the test checks that the modules it ran were the
installed ones, not the source tree's.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _no_shared_above(path: Path) -> bool:
    return not any((p / "shared").exists() for p in [path, *path.parents])


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """(site folder, environment) of a wheel-installed copy of the project."""
    work = tmp_path_factory.mktemp("installed")
    assert _no_shared_above(work), f"{work} has a shared/ folder above it"
    wheels, site, src = work / "wheels", work / "site", work / "src"
    # built from a copy: setuptools writes build/ and *.egg-info into the tree it builds
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", "out", ".*_cache"))
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "-w", str(wheels), str(src)],
                   check=True, timeout=300)
    (wheel,) = wheels.glob("phoenix_hil-*.whl")
    subprocess.run([*pip, "install", "--no-deps", "--target", str(site), str(wheel)],
                   check=True, timeout=300)
    env = {k: v for k, v in os.environ.items() if k != "PHOENIX_HIL_DATA"}
    env["PYTHONPATH"] = str(site)
    return site, env


def _run(installed: tuple[Path, dict[str, str]], cwd: Path, *args: str) -> str:
    site, env = installed
    code = (
        "import sys, hil, hil.cli; "
        f"assert hil.__file__.startswith({str(site)!r}), hil.__file__; "
        "sys.argv = ['phoenix-hil', *sys.argv[1:]]; sys.exit(hil.cli.main())"
    )
    proc = subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"phoenix-hil {' '.join(args)}: {proc.stderr[-2000:]}"
    return proc.stdout


def test_wheel_ships_the_record_with_its_notice(installed):
    site, _ = installed
    data = site / "hil" / "data"
    assert (data / "spotter-displacement-2020-08-20.csv.gz").stat().st_size > 100_000
    assert "GNU GENERAL PUBLIC LICENSE" in (data / "LICENSE-ewdm.txt").read_text()
    assert "ewdm" in (data / "README.md").read_text()


def test_validate_plant_from_an_installed_copy(installed, tmp_path):
    out = _run(installed, tmp_path, "validate", "--only", "plant")
    assert "rows within band" in out, out[-2000:]


def test_sim_harbor_buoy_from_an_installed_copy(installed, tmp_path):
    """harbor-buoy flies the shipped record: its water velocity is the record's, not still water."""
    _run(installed, tmp_path, "sim", "harbor-buoy", "--json", str(tmp_path / "s.json"))
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["scenario"] == "harbor-buoy"
    assert summary["fluid_velocity_std_mps"] > 0.01, summary
