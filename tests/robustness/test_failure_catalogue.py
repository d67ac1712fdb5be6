"""Every failure code and exit status of the README's failure catalogue, produced through ``main([...])`` on real
inputs: the status, the code in the one stderr line, and no traceback."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

pytest.importorskip("pipeline.mapping", reason="ingestion (pipeline.mapping) not merged yet")

from tools.cli import main  # noqa: E402
from tools.fuzzing import _ros_messages, small_mcap  # noqa: E402

HEXMAP = "type hex-axial\nr_c 2.0\nheight 8\nwidth 14\nmap\n" + "\n".join(
    ["." * 14] * 3 + ["....@@@......."] + ["." * 14] * 4) + "\n"
WALL = "type hex-axial\nr_c 2.0\nheight 5\nwidth 8\nmap\n........\n........\n@@@@@@@@\n........\n........\n"
# a wall across the middle with its gap at the far end: the euclidean heuristic explores most of it
BIG = "type hex-axial\nr_c 2.0\nheight 200\nwidth 200\nmap\n" + "\n".join(
    ["." * 200] * 100 + ["@" * 196 + "...."] + ["." * 200] * 99) + "\n"


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from pipeline.ros_mcap import RosMcapWriter

    d = tmp_path_factory.mktemp("catalogue")
    out = {}
    for name, text in (("room.hexmap", HEXMAP), ("wall.hexmap", WALL), ("big.hexmap", BIG),
                       ("bad.hexmap", "type hex-axial\nr_c 1\n")):
        out[name] = d / name
        out[name].write_text(text)
    out["log.mcap"] = d / "log.mcap"
    out["log.mcap"].write_bytes(small_mcap(map_cells=60))
    tf, cloud, grid, goal = _ros_messages(60)
    for name, keep in (("nomap.mcap", (tf, goal)), ("notf.mcap", (grid, goal)), ("nogoal.mcap", (tf, grid))):
        out[name] = d / name
        with open(out[name], "wb") as f:
            w = RosMcapWriter(f)
            for topic, msgtype, _ in keep:
                w.add_topic(topic, msgtype)
            for k, (topic, _, msg) in enumerate(keep):
                w.write(topic, msg, (k + 1) * 10**9)
            w.finish()
    return out


CELLS = ("--start-cell", "0,0", "--goal-cell", "12,6")
CASES = [
    # (input, extra arguments, exit status, failure code in the error line or None for success)
    ("room.hexmap", CELLS, 0, None),
    ("room.hexmap", ("--start-cell=-40,0", "--goal-cell", "12,6"), 1, "START_OUTSIDE_MAP"),
    ("room.hexmap", ("--start-cell", "0,0", "--goal-cell", "99,6"), 1, "GOAL_OUTSIDE_MAP"),
    ("room.hexmap", ("--start-cell", "4,3", "--goal-cell", "12,6"), 1, "START_OCCUPIED"),
    ("room.hexmap", ("--start-cell", "0,0", "--goal-cell", "5,3"), 1, "GOAL_OCCUPIED"),
    ("wall.hexmap", ("--start-cell", "0,0", "--goal-cell", "3,4"), 1, "NO_VALID_PATH"),
    ("big.hexmap", ("--start-cell", "0,0", "--goal-cell", "0,199", "--set", "planner.timeout_s=0.001",
                    "--set", "planner.heuristic=euclidean"), 1, "TIMEOUT"),
    ("room.hexmap", (*CELLS, "--set", "vehicle.r_min=50"), 2, "INVALID_INPUT"),  # r_c too small for r_min
    ("room.hexmap", (*CELLS, "--set", "vehicle.r_min=-1"), 2, "INVALID_INPUT"),
    ("room.hexmap", ("--start", "nan,0", "--goal-cell", "12,6"), 2, "INVALID_INPUT"),
    ("room.hexmap", (), 2, "INVALID_INPUT"),  # a map records no start or goal
    ("bad.hexmap", CELLS, 2, "INVALID_INPUT"),
    ("missing.mcap", (), 2, "INVALID_INPUT"),
    ("log.mcap", (), 0, None),
    ("nomap.mcap", (), 2, "NO_MAP"),
    ("notf.mcap", (), 2, "NO_POSE"),
    ("nogoal.mcap", (), 2, "NO_GOAL"),
]


@pytest.mark.parametrize("name, extra, status, code", CASES, ids=[f"{c[0]}-{c[3] or 'ok'}" for c in CASES])
def test_failure_code_and_exit_status(files, tmp_path: Path, name: str, extra, status: int, code: str | None) -> None:
    path = files.get(name, tmp_path / name)
    out, err = io.StringIO(), io.StringIO()
    got = main(["plan", str(path), *extra, "-o", str(tmp_path / "out"), "--no-rerun"], stdout=out, stderr=err)
    assert got == status, err.getvalue()
    if code is None:
        assert err.getvalue() == ""
        return
    (line,) = err.getvalue().splitlines()
    assert line.startswith(f"hexpath: error: {code}: "), line
    assert "Traceback" not in line


def test_existing_output_without_force_is_exit_2(files, tmp_path: Path) -> None:
    args = ["plan", str(files["room.hexmap"]), *CELLS, "-o", str(tmp_path), "--no-rerun"]
    assert main(args, stdout=io.StringIO(), stderr=io.StringIO()) == 0
    err = io.StringIO()
    assert main(args, stdout=io.StringIO(), stderr=err) == 2
    assert "exists (use --force to overwrite)" in err.getvalue()


def test_smoothing_failed_is_exit_1(monkeypatch, files, tmp_path: Path) -> None:
    """No real input is known to end in SMOOTHING_FAILED within the model's range (see
    docs/robustness.md for its measured rate on random instances), so the smoother is made to fail."""
    import planner.planning as planning
    from planner.smoothing import SmoothResult

    def failing(*a, **k):
        return SmoothResult(False, None, "injected failure", failed_cell=1, failed_portal=0)

    monkeypatch.setattr(planning, "smooth", failing)
    err = io.StringIO()
    got = main(["plan", str(files["room.hexmap"]), *CELLS, "-o", str(tmp_path), "--no-rerun"], stdout=io.StringIO(), stderr=err)
    assert got == 1
    assert err.getvalue().startswith("hexpath: error: SMOOTHING_FAILED: ")


def test_keyboard_interrupt_is_exit_130(monkeypatch, files, tmp_path: Path) -> None:
    import planner.planning as planning

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(planning, "search", interrupted)
    err = io.StringIO()
    got = main(["plan", str(files["room.hexmap"]), *CELLS, "-o", str(tmp_path)], stdout=io.StringIO(), stderr=err)
    assert got == 130 and err.getvalue() == "hexpath: interrupted\n"
    assert not list(tmp_path.iterdir())
