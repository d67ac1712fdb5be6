"""The wheel holds every package and module, and `hexpath --help` works from a clean virtualenv."""

from __future__ import annotations

import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("hexgrid", "planner", "pipeline", "tools")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(REPO)],
        check=True, capture_output=True,
    )
    (whl,) = out.glob("hexpath-*.whl")
    return whl


def test_wheel_contains_every_source_module(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {
        str(p.relative_to(REPO))
        for pkg in PACKAGES
        for p in (REPO / pkg).rglob("*.py")
        if "__pycache__" not in p.parts
    }
    missing = sorted(expected - names)
    assert not missing, f"missing from the wheel: {missing}"
    assert any(n.endswith("entry_points.txt") for n in names)


@pytest.mark.slow
def test_console_script_runs_from_a_clean_venv(wheel: Path, tmp_path: Path) -> None:
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    subprocess.run([str(py), "-m", "pip", "install", "-q", str(wheel)], check=True, env=env,
                   capture_output=True, timeout=1200)
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    res = subprocess.run([str(env_dir / "bin" / "hexpath"), "--help"], cwd=outside, env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "hexpath" in res.stdout and "plan" in res.stdout
    # every package imports from the installed wheel, not from the source tree
    code = "import hexgrid, planner, pipeline, tools, tools.cli; print(hexgrid.__file__)"
    res = subprocess.run([str(py), "-c", code], cwd=outside, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert str(env_dir) in res.stdout
