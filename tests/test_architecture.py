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
