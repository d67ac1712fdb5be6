"""tools.cli: --help of every command, config printing, argument errors (exit 2, one line, no
traceback), exit statuses and error lines of plan / replay (with a fake runner), the progress bar."""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import tomllib
import types

import numpy as np
import pytest

import planner
from hexgrid import HexGrid, HexgridError, Layout
from pipeline import runner
from pipeline.config import Config
from pipeline.errors import CorruptLog, NoMapData
from pipeline.runner import ReplayOutcome, ReplayStep, RunError, RunOutcome
from planner.results import Endpoint, PlanResult, Pose, Status
from tools.cli import main, parse_angle, parse_cell, parse_pose
from tools.progress import ProgressBar

COMMANDS = ["plan", "replay", "primitives", "config"]


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("hexpath: error: ")
    return lines[0]


@pytest.mark.parametrize("command", [[], *([c] for c in COMMANDS)])
def test_help_of_every_command(command, capsys):
    assert main([*command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: hexpath" + (f" {command[0]}" if command else ""))
    if command in (["plan"], ["replay"]):
        for option in ("--start", "--goal-cell", "--set", "--config", "--json", "--no-rerun", "--force", "--spawn",
                       "--connect", "--verbose", "-o"):
            assert option in out
    if command == []:
        assert "Exit status: 0 ok, 1 no path found" in out


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "usage: hexpath" in capsys.readouterr().err


def test_config_dump_parses_back_to_defaults(capsys):
    assert main(["config", "--dump"]) == 0
    assert Config.from_toml(capsys.readouterr().out) == Config()


def test_config_prints_the_resolved_file_and_overrides(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text("[vehicle]\nr_min = 8.0\n")
    assert main(["config", "--config", str(f), "--set", "planner.heuristic=euclidean"]) == 0
    data = tomllib.loads(capsys.readouterr().out)
    assert data["vehicle"]["r_min"] == 8.0 and data["planner"]["heuristic"] == "euclidean"


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["plan"], "the following arguments are required: INPUT"),
        (["plan", "x.mcap", "--start", "1"], "argument --start: expected X,Y[,YAW]"),
        (["plan", "x.mcap", "--start", "1,b"], "numbers X and Y"),
        (["plan", "x.mcap", "--start", "1,2,north"], "not an angle: 'north'"),
        (["plan", "x.mcap", "--start", "nan,2"], "finite"),
        (["plan", "x.mcap", "--goal-cell", "1,2,6"], "DIR must be a direction index 0..5"),
        (["plan", "x.mcap", "--goal-cell", "1.5,2"], "expected integers Q,R[,DIR]"),
        (["plan", "x.mcap", "--start", "1,2", "--start-cell", "1,2"], "not allowed with argument --start"),
        (["plan", "x.mcap", "--spawn", "--connect", "a:1"], "not allowed with argument --spawn"),
        (["plan", "x.mcap", "--bogus"], "unrecognized arguments: --bogus"),
        (["replay"], "the following arguments are required: LOG"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
        (["config", "--set", "planner.w_kapa=3"], "unknown key planner.w_kapa (did you mean w_kappa?)"),
        (["config", "--set", "grid.r_c=0.3"], "grid.r_c"),
        (["config", "--set", "nonsense"], "section.key=value"),
        (["config", "--config", "/nonexistent/c.toml"], "No such file or directory: /nonexistent/c.toml"),
        (["plan", "/nonexistent/log.mcap"], "input not found: /nonexistent/log.mcap"),
        (["plan", "x.mcap", "--set", "vehicle.r_min=-1"], "vehicle.r_min must be > 0"),
    ],
)
def test_argument_errors_exit_2_with_one_line(argv, fragment, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    line = _one_error_line(captured.err)
    assert line.startswith("hexpath: error: INVALID_INPUT: ")
    assert fragment in line
    assert captured.out == ""


def test_angles_poses_and_cells():
    assert parse_angle("90deg") == pytest.approx(math.pi / 2)
    assert parse_angle(" -45 DEG ") == pytest.approx(-math.pi / 4)
    assert parse_angle("1.5") == 1.5 and parse_angle("1.5rad") == 1.5
    for bad in ("", "deg", "inf", "nan deg", "ninety"):
        with pytest.raises(argparse.ArgumentTypeError):
            parse_angle(bad)
    assert parse_pose("1, 2") == Pose(1.0, 2.0, None)
    assert parse_pose("1,2,180deg").yaw == pytest.approx(math.pi)
    for bad in ("1", "1,2,3,4", "1,,2", "a,b"):
        with pytest.raises(argparse.ArgumentTypeError):
            parse_pose(bad)
    assert parse_cell("3,-4") == Endpoint((3, -4), None)
    assert parse_cell("3,4,5") == Endpoint((3, 4), 5)
    for bad in ("3", "3,4,-1", "3,4,x", "1,2,3,4"):
        with pytest.raises(argparse.ArgumentTypeError):
            parse_cell(bad)


# ---- plan / replay against a fake runner


def _result(status: Status, message: str = "") -> PlanResult:
    grid = HexGrid(Layout(1.0), 0, 0, np.zeros((2, 2), np.uint8))
    return PlanResult(status, message, grid, None, None, None, None, None, 5.0)


@pytest.fixture()
def fake_run(monkeypatch, tmp_path):
    calls = {}

    def run_plan(input_path, config, **kw):
        calls["plan"] = (input_path, config, kw)
        if "raise" in calls:
            raise calls["raise"]
        result = _result(calls.get("status", Status.OK), calls.get("message", ""))
        return RunOutcome(result, {"plan_json": tmp_path / "x.plan.json"}, {"schema": "hexpath.plan/1"},
                          {"read": 0.5, "total": 0.5})

    monkeypatch.setattr(runner, "run_plan", run_plan)
    plan_json = types.ModuleType("pipeline.plan_json")
    plan_json.format_plan_json = lambda doc: '{"schema": "hexpath.plan/1"}\n'
    monkeypatch.setitem(sys.modules, "pipeline.plan_json", plan_json)
    return calls


def test_plan_passes_options_through(fake_run, capsys):
    argv = ["plan", "in.mcap", "--start", "1,2,90deg", "--goal-cell", "4,5,1", "-o", "outd", "--no-rerun",
            "--png", "--force", "--connect", "127.0.0.1:9876", "--set", "vehicle.r_min=4"]
    assert main(argv) == 0
    path, config, kw = fake_run["plan"]
    assert path == "in.mcap" and config.vehicle.r_min == 4.0
    assert kw["start"] == Pose(1.0, 2.0, pytest.approx(math.pi / 2)) and kw["goal"] == Endpoint((4, 5), 1)
    assert kw["outdir"] == "outd" and kw["rerun"] is False and kw["png"] is True and kw["force"] is True
    assert kw["connect"] == "127.0.0.1:9876" and kw["spawn"] is False
    captured = capsys.readouterr()
    assert captured.out.startswith("ok") and captured.err == ""


def test_plan_defaults_leave_choices_to_the_config(fake_run):
    assert main(["plan", "in.mcap"]) == 0
    kw = fake_run["plan"][2]
    assert kw["start"] is None and kw["goal"] is None and kw["rerun"] is None and kw["png"] is None
    assert kw["outdir"] == "hexpath-out"


def test_plan_json_goes_to_stdout(fake_run, capsys):
    assert main(["plan", "in.mcap", "--json"]) == 0
    assert capsys.readouterr().out == '{"schema": "hexpath.plan/1"}\n'


def test_plan_failure_code_exit_1_and_one_line(fake_run, capsys):
    fake_run["status"], fake_run["message"] = Status.START_OCCUPIED, "start cell (3, 4) is occupied"
    assert main(["plan", "in.mcap"]) == 1
    err = capsys.readouterr().err
    assert _one_error_line(err) == "hexpath: error: START_OCCUPIED: start cell (3, 4) is occupied"


@pytest.mark.parametrize(
    "exc, status, line",
    [
        (RunError(Status.NO_GOAL, "log.mcap has no goal message"), 2, "NO_GOAL: log.mcap has no goal message"),
        (RunError(Status.NO_POSE, "no pose"), 2, "NO_POSE: no pose"),
        (CorruptLog("a.mcap", "bad magic\nat byte 0"), 2, "INVALID_INPUT: cannot read log a.mcap: bad magic at byte 0"),
        (NoMapData("a.mcap", [("/tf", "tf2_msgs/msg/TFMessage")]), 2, "NO_MAP: log a.mcap has no PointCloud2, LaserScan or OccupancyGrid topic; available topics: /tf (tf2_msgs/msg/TFMessage)"),
        (HexgridError("r_c must be positive"), 2, "INVALID_INPUT: r_c must be positive"),
        (PermissionError(13, "Permission denied", "/out/x.rrd"), 2, "INVALID_INPUT: Permission denied: /out/x.rrd"),
        (ZeroDivisionError("division by zero"), 1,
         "INTERNAL_ERROR: ZeroDivisionError: division by zero (run with --verbose for the traceback)"),
    ],
)
def test_library_errors_become_one_line(fake_run, capsys, exc, status, line):
    fake_run["raise"] = exc
    assert main(["plan", "in.mcap"]) == status
    assert _one_error_line(capsys.readouterr().err) == f"hexpath: error: {line}"


def test_verbose_prints_config_timing_and_tracebacks(fake_run, capsys):
    assert main(["plan", "in.mcap", "--verbose"]) == 0
    err = capsys.readouterr().err
    assert "# resolved configuration (r_c = 1.50195 m" in err and "[planner]" in err
    assert "timing (s): read 0.500, total 0.500" in err
    fake_run["raise"] = ZeroDivisionError("boom")
    assert main(["plan", "in.mcap", "-v"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1] == "hexpath: error: INTERNAL_ERROR: ZeroDivisionError: boom"


def test_keyboard_interrupt(fake_run, capsys):
    fake_run["raise"] = KeyboardInterrupt()
    assert main(["plan", "in.mcap"]) == 130
    assert capsys.readouterr().err == "hexpath: interrupted\n"


def _steps(*statuses: Status) -> tuple[ReplayStep, ...]:
    return tuple(ReplayStep(100 * (i + 1), s, "", 0.01 * (i + 1), 3.0 if s is Status.OK else None, i == 2)
                 for i, s in enumerate(statuses))


@pytest.fixture()
def fake_replay(monkeypatch, tmp_path):
    state = {"steps": _steps(Status.OK, Status.NO_VALID_PATH, Status.OK)}

    def run_replay(log_path, config, *, progress, **kw):
        state["kw"] = kw
        for i, _ in enumerate(state["steps"]):
            progress(i + 1, None)
        return ReplayOutcome(state["steps"], {"replay_json": tmp_path / "r.replay.json"}, {"total": 1.0})

    monkeypatch.setattr(runner, "run_replay", run_replay)
    return state


def test_replay_prints_a_summary(fake_replay, capsys):
    assert main(["replay", "drive.mcap", "--progress"]) == 0
    captured = capsys.readouterr()
    assert "plans: 3 (2 ok)" in captured.out and "failures: NO_VALID_PATH 1" in captured.out
    assert "route changes: 1" in captured.out and "p50 20.0 ms" in captured.out
    assert "\rreplay 3 done" in captured.err  # the forced progress bar
    assert main(["replay", "drive.mcap", "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["failures"] == {"NO_VALID_PATH": 1}
    assert captured.err == ""  # stderr of capsys is not a terminal: no bar


def test_replay_with_no_success_exits_1(fake_replay, capsys):
    fake_replay["steps"] = _steps(Status.NO_VALID_PATH)
    assert main(["replay", "drive.mcap"]) == 1
    assert _one_error_line(capsys.readouterr().err) == "hexpath: error: NO_VALID_PATH: none of 1 plans succeeded"
    fake_replay["steps"] = ()
    assert main(["replay", "drive.mcap"]) == 2
    assert _one_error_line(capsys.readouterr().err) == "hexpath: error: NO_MAP: no map update to plan on (none with a recorded pose and goal before it)"


def test_primitives_uses_the_planner_tables(monkeypatch, capsys):
    seen = {}

    def table(extra=None):
        seen["extra"] = extra
        return "ID  turns\n"

    costs = types.ModuleType("planner.primitive_costs")
    costs.format_comparison_table = lambda ratio: f"computed at {ratio:.3f}\n"
    monkeypatch.setattr(planner, "format_primitive_table", table, raising=False)
    monkeypatch.setitem(sys.modules, "planner.primitive_costs", costs)
    assert main(["primitives"]) == 0
    assert capsys.readouterr().out == "ID  turns\n" and seen["extra"] is None
    assert main(["primitives", "--compute", "--set", "grid.r_c=2"]) == 0
    assert capsys.readouterr().out == "computed at 2.500\n"


# ---- progress bar


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_progress_bar_with_total():
    stream, clock = io.StringIO(), Clock()
    bar = ProgressBar("batch", total=4, stream=stream, enabled=True, width=8, clock=clock)
    clock.t = 1.0
    bar.update(1)
    assert stream.getvalue() == "\rbatch [##......] 1/4 1.0/s ETA 3s"
    clock.t = 1.05
    bar.update(2)  # too soon: not redrawn
    assert stream.getvalue().count("\r") == 1
    clock.t = 2.0
    bar.update(4, extra="1 failed")  # the last update is always drawn
    assert stream.getvalue().endswith("\rbatch [########] 4/4 2.0/s in 2s 1 failed")
    bar.close()
    assert stream.getvalue().endswith("\n")


def test_progress_bar_unknown_total_and_disabled():
    stream, clock = io.StringIO(), Clock()
    with ProgressBar("replay", stream=stream, enabled=True, clock=clock) as bar:
        clock.t = 2.0
        bar.update(5)
        assert stream.getvalue() == "\rreplay 5 done 2.5/s"
    quiet = io.StringIO()
    with ProgressBar("replay", stream=quiet, clock=clock) as bar:  # StringIO is not a terminal
        bar.update(3)
    assert quiet.getvalue() == "" and bar.done == 3


def test_help_imports_no_heavy_module():
    import subprocess

    code = ("import sys; from tools.cli import main; main(['plan', '--help']); "
            "heavy = [m for m in ('open3d', 'rerun', 'numba', 'mcap', 'rosbags') if m in sys.modules]; "
            "sys.stderr.write(repr(heavy))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stderr == "[]"
