"""The import direction of design.md, read from the source: firmware imports
neither plant nor traj; firmware, plant and traj never import host; the
host's core imports no other room of the host."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def imported(folder: str) -> set[str]:
    names = set()
    for path in (ROOT / folder).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module)
                names.update(f"{node.module}.{a.name}" for a in node.names)
            elif isinstance(node, ast.Import):
                names.update(a.name for a in node.names)
    return names


@pytest.mark.parametrize(
    ("folder", "forbidden"),
    [
        ("firmware", ("nsklab.plant", "nsklab.traj", "nsklab.host")),
        ("plant", ("nsklab.host", "nsklab.traj")),
        ("traj", ("nsklab.host", "nsklab.plant")),
        ("host/core", ("nsklab.host.lab", "nsklab.host.analysis", "nsklab.host.shell", "nsklab.host.cli")),
        ("bench", ("tests",)),
    ],
)
def test_import_direction(folder, forbidden):
    bad = sorted(n for n in imported(folder) if n.startswith(forbidden))
    assert not bad, f"{folder} imports {bad}"


def test_no_generic_top_level_imports():
    """Inside the project every import goes through the nsklab namespace."""
    for folder in ("firmware", "plant", "traj", "host", "bench", "tests"):
        bad = sorted(n for n in imported(folder) if n.split(".")[0] in ("firmware", "plant", "traj", "host"))
        assert not bad, f"{folder} imports {bad}"


def test_every_folder_of_code_is_a_package():
    """A folder of modules without __init__.py is no package: find_packages()
    leaves it out of the install (the sdist would lack it)."""
    for room in ("firmware", "plant", "traj", "host"):
        for folder in [ROOT / room, *(p for p in (ROOT / room).rglob("*") if p.is_dir())]:
            if folder.name == "__pycache__" or not any(folder.glob("*.py")):
                continue
            assert (folder / "__init__.py").exists(), f"{folder.relative_to(ROOT)} has no __init__.py"
