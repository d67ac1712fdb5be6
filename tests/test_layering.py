"""Package boundaries (design.md section 2): imports point one way, the core does no log/viewer I/O."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FORBIDDEN_IN_CORE = ("mcap", "rosbags", "open3d", "rerun")
# Each package may import only the packages to its left.
ORDER = ["hexgrid", "planner", "pipeline", "tools"]


@pytest.mark.parametrize("package", ["hexgrid", "planner"])
def test_core_packages_do_not_load_io_libraries(package: str) -> None:
    code = (
        f"import sys, {package}\n"
        f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {FORBIDDEN_IN_CORE!r})\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"{package} pulled in {out.stdout.strip()}"


def _imported_top_levels(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("package", ORDER)
def test_imports_point_one_way(package: str) -> None:
    allowed_below = set(ORDER[: ORDER.index(package) + 1])
    forbidden = set(ORDER) - allowed_below
    if package in ("hexgrid", "planner"):
        forbidden |= set(FORBIDDEN_IN_CORE)
    files = sorted((REPO / package).rglob("*.py"))
    assert files, f"no sources found for {package}"
    offenders = {
        str(f.relative_to(REPO)): sorted(_imported_top_levels(f) & forbidden)
        for f in files
        if _imported_top_levels(f) & forbidden
    }
    assert offenders == {}


def test_core_packages_open_no_files() -> None:
    """hexgrid and planner never read or write files: no open(), Path.read_*/write_* calls."""
    io_calls = {"open", "read_text", "read_bytes", "write_text", "write_bytes"}
    offenders = []
    for package in ("hexgrid", "planner"):
        for f in sorted((REPO / package).rglob("*.py")):
            for node in ast.walk(ast.parse(f.read_text())):
                if isinstance(node, ast.Call):
                    fn = node.func
                    name = fn.id if isinstance(fn, ast.Name) else fn.attr if isinstance(fn, ast.Attribute) else None
                    if name in io_calls:
                        offenders.append(f"{f.relative_to(REPO)}:{node.lineno} {name}()")
    assert offenders == []
