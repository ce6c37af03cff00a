"""The architecture's one-way data flow, checked statically on every module's imports.

firmware_sim knows the world only through measurements (never imports plant/ or hil/);
drivers are instruments and links (never import plant/ or firmware_sim/).
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

FORBIDDEN = {
    "firmware_sim": ("plant", "hil"),
    "drivers": ("plant", "firmware_sim"),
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
