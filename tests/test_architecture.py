"""The architecture's one-way data flow, checked statically on every module's imports.

firmware_sim knows the world only through measurements (never imports plant/ or hil/);
drivers are instruments and links (never import plant/, firmware_sim/ or hil/); the plant
meets the firmware side only through the wire, whose encoding (drivers.plant_link) and
Zenoh configuration (drivers.zenoh_config) live in drivers/, below both: plant/ never
imports hil/.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

FORBIDDEN = {
    "firmware_sim": ("plant", "hil"),
    "drivers": ("plant", "firmware_sim", "hil"),
    "plant": ("hil",),
}


def imported_roots(path: Path) -> set[str]:
    roots = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            roots |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_never_imports_forbidden_layers(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"no modules found in {package}/"
    offenders = {str(f.relative_to(ROOT)): sorted(imported_roots(f) & set(FORBIDDEN[package]))
                 for f in files}
    offenders = {f: bad for f, bad in offenders.items() if bad}
    assert offenders == {}


def test_the_wire_lives_below_the_plant_and_the_wiring():
    """The link encoding and the Zenoh configuration are drivers/ modules that the plant
    process and the firmware/HIL side both import (no copy of them in hil/)."""
    assert (ROOT / "drivers" / "plant_link.py").is_file()
    assert (ROOT / "drivers" / "zenoh_config.py").is_file()
    assert not (ROOT / "hil" / "wire.py").exists()
    assert not (ROOT / "hil" / "zenoh_config.py").exists()
    for user in ("plant/server.py", "hil/plant_client.py", "hil/device_bridge.py"):
        assert "drivers" in imported_roots(ROOT / user), user


ONE_ROOM = {
    "World": "plant/world.py",
    "still_water_field": "plant/world.py",
    "world_from_scenario": "hil/world.py",
    "build_seaway": "hil/world.py",
    "record_kinematics": "hil/world.py",
    "record_offset": "hil/world.py",
    "surge_params": "hil/world.py",
    "disturbance_for_seeds": "hil/world.py",
    "sea_rng": "hil/seeds.py",
    "noise_rng": "hil/seeds.py",
    "StudyResult": "hil/study/__init__.py",
    "LoopHooks": "hil/study/__init__.py",
    "Child": "hil/children.py",
    "Stack": "hil/stack.py",
    "TickLoop": "hil/ticks.py",
    "commands_digest": "hil/summary.py",
    "HilRun": "hil/runner.py",
}
"""A job and the one module that does it: defined there, nowhere else in the tree."""


def _top_level_names(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    return {n.name for n in tree.body
            if isinstance(n, ast.FunctionDef | ast.ClassDef | ast.AsyncFunctionDef)}


def test_each_job_lives_in_one_module():
    where: dict[str, list[str]] = {name: [] for name in ONE_ROOM}
    for package in ("plant", "drivers", "firmware_sim", "hil"):
        for f in sorted((ROOT / package).rglob("*.py")):
            for name in _top_level_names(f) & set(ONE_ROOM):
                where[name].append(str(f.relative_to(ROOT)))
    assert where == {name: [home] for name, home in ONE_ROOM.items()}
