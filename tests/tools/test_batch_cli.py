"""``hexpath batch``: arguments, exit statuses, overrides, resume and the summary output."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from pipeline import batch as B
from pipeline.batch import PlanReport
from tools.batch_cmd import format_table
from tools.cli import main

HEXMAP = "type hex-axial\nr_c 1.0\nheight 2\nwidth 3\nmap\n...\n.@.\n"


def recording_plan(input_path: Path, outdir: Path, options: dict) -> PlanReport:
    """Writes the options it got into the plan JSON; 'nopath' / 'raise' in the name fail."""
    if "raise" in input_path.stem:
        raise OSError("cannot read input")
    status = "NO_VALID_PATH" if "nopath" in input_path.stem else "ok"
    cfg = options["config"]
    (outdir / f"{input_path.stem}.plan.json").write_text(json.dumps({
        "status": status, "start": repr(options.get("start")), "goal": repr(options.get("goal")),
        "w_kappa": cfg.planner.w_kappa, "rerun": options["rerun"]}))
    return PlanReport(status, 0 if status == "ok" else 1, plan_time_s=0.001, path_length_m=3.0,
                      max_abs_kappa=0.1)


@pytest.fixture()
def fake_plan(monkeypatch):
    monkeypatch.setattr(B, "plan_with_pipeline", recording_plan)


def hexpath(argv: list[str]) -> int:
    return main(argv)


def make_maps(root: Path, names) -> list[Path]:
    root.mkdir(parents=True, exist_ok=True)
    for n in names:
        (root / f"{n}.hexmap").write_text(HEXMAP)
    return [root / f"{n}.hexmap" for n in names]


def plan_json(out: Path, stem: str) -> dict:
    return json.loads((out / f"{stem}.plan.json").read_text())


def test_batch_applies_plan_options_and_overrides(tmp_path, fake_plan, capsys):
    make_maps(tmp_path / "maps", ["a", "b", "c"])
    over = tmp_path / "over.csv"
    over.write_text('input,start_cell,goal\nmaps/b.hexmap,"0,0,1",\nmaps/c.hexmap,,"5,1,90deg"\n')
    out = tmp_path / "out"
    code = hexpath(["batch", str(tmp_path / "maps"), "-o", str(out), "--workers", "2",
                    "--start", "1,2", "--goal-cell", "2,1,0", "--set", "planner.w_kappa=2.5",
                    "--no-rerun", "--overrides", str(over)])
    assert code == 0
    a, b, c = (plan_json(out, s) for s in "abc")
    assert a["start"] == "Pose(x=1.0, y=2.0, yaw=None)" and a["goal"].startswith("Endpoint(cell=(2, 1), direction=0")
    assert b["start"].startswith("Endpoint(cell=(0, 0), direction=1") and b["goal"] == a["goal"]
    assert c["start"] == a["start"] and c["goal"].startswith("Pose(x=5.0, y=1.0, yaw=1.5707963")
    assert {a["w_kappa"], b["w_kappa"], c["w_kappa"]} == {2.5} and a["rerun"] is False
    table = capsys.readouterr().out
    assert table.splitlines()[0].split() == ["input", "status", "exit", "plan_s", "length_m",
                                             "max|k|", "outputs", "note"]
    assert len(table.splitlines()) == 4 and "a.plan.json" in table


def test_exit_status_rule_and_json_summary(tmp_path, fake_plan, capsys):
    make_maps(tmp_path, ["a", "b_nopath"])
    out = tmp_path / "out"
    assert hexpath(["batch", str(tmp_path / "*.hexmap"), "-o", str(out), "--json"]) == 1
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r["status"] for r in rows] == ["ok", "NO_VALID_PATH"]
    make_maps(tmp_path, ["c_raise"])
    assert hexpath(["batch", str(tmp_path / "*.hexmap"), "-o", str(out)]) == 2
    captured = capsys.readouterr()
    assert "OSError: cannot read input" in captured.out
    assert "3 inputs" in captured.err and "1 unusable" in captured.err
    assert (out / "summary.csv").read_text().count("\n") == 4


def test_rerun_skips_and_force_redoes(tmp_path, fake_plan, capsys):
    make_maps(tmp_path, ["a"])
    out = tmp_path / "out"
    argv = ["batch", str(tmp_path / "a.hexmap"), "-o", str(out)]
    assert hexpath(argv) == 0
    mtime = (out / "a.plan.json").stat().st_mtime_ns
    capsys.readouterr()
    assert hexpath(argv) == 0
    cap = capsys.readouterr()
    assert "ok (resumed)" in cap.out and "1 skipped as complete" in cap.err
    assert (out / "a.plan.json").stat().st_mtime_ns == mtime
    assert hexpath(argv + ["--force"]) == 0
    assert "resumed" not in capsys.readouterr().out
    assert (out / "a.plan.json").stat().st_mtime_ns != mtime


@pytest.mark.parametrize("extra, fragment", [
    (["--set", "planner.w_kappa=-1"], "planner.w_kappa"),
    (["--start", "1,2", "--start-cell", "0,0"], "not allowed with"),
    (["--start", "1,x"], "expected X,Y[,YAW]"),
    (["--goal-cell", "1,2,7"], "direction index 0..5"),
    (["--spawn"], "--connect"),
    (["--workers", "0"], "at least 1"),
    (["--overrides", "missing.csv"], "cannot read overrides file"),
])
def test_unusable_arguments_exit_2_with_one_line(tmp_path, fake_plan, capsys, extra, fragment):
    from pipeline import errors

    if extra[0] == "--set" and not hasattr(errors, "NoMapData"):
        pytest.skip("tools.cli formats ConfigError via pipeline.errors.NoMapData (ingest not merged)")
    make_maps(tmp_path, ["a"])
    code = hexpath(["batch", str(tmp_path / "a.hexmap"), "-o", str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err
    assert code == 2 and fragment in err
    assert err.startswith("hexpath: error: INVALID_INPUT: ") and len(err.strip().splitlines()) == 1


def test_no_inputs_and_missing_input_exit_2(tmp_path, capsys):
    assert hexpath(["batch", str(tmp_path / "*.mcap")]) == 2
    assert "matches nothing" in capsys.readouterr().err
    assert hexpath(["batch", str(tmp_path / "nope.bag")]) == 2
    assert "input not found" in capsys.readouterr().err


def test_workers_and_ray_are_exclusive(capsys):
    assert hexpath(["batch", "x.hexmap", "--workers", "2", "--ray", "auto"]) == 2
    assert "not allowed with" in capsys.readouterr().err


def test_bad_override_value_names_file_and_input(tmp_path, fake_plan, capsys):
    make_maps(tmp_path, ["a"])
    (tmp_path / "o.csv").write_text('input,goal\na.hexmap,"1,y"\n')
    assert hexpath(["batch", str(tmp_path / "a.hexmap"), "--overrides", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert "o.csv" in err and "a.hexmap" in err and "expected X,Y" in err


def test_ray_without_ray_installed_says_how(tmp_path, fake_plan, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *a, **k):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    make_maps(tmp_path, ["a"])
    assert hexpath(["batch", str(tmp_path / "a.hexmap"), "--ray", "auto", "-o", str(tmp_path / "o")]) == 2
    assert "pip install 'hexpath[ray]'" in capsys.readouterr().err


def test_table_formatting():
    rows = [B.InputSummary(os.path.abspath("x.hexmap"), "ok", 0, 0.1234, 12.345, 0.19999,
                           ("/o/x.plan.json", "/o/x.rrd")),
            B.InputSummary("/elsewhere/y.mcap", "crashed", 2, error="worker process died"),
            B.InputSummary("/elsewhere/z.mcap", "ok", 0, resumed=True)]
    lines = format_table(rows).splitlines()
    assert lines[1].split() == ["x.hexmap", "ok", "0", "0.123", "12.35", "0.2000", "x.plan.json", "x.rrd"]
    assert lines[2].split()[:4] == ["/elsewhere/y.mcap", "crashed", "2", "-"]
    assert lines[2].endswith("worker process died")
    assert "ok (resumed)" in lines[3]


def slow_plan(input_path: Path, outdir: Path, options: dict) -> PlanReport:
    import time

    (outdir / f"{input_path.stem}.plan.json").write_text("{ half written")
    time.sleep(60)
    raise AssertionError("not interrupted")


def test_ctrl_c_exits_130_and_leaves_no_partial_outputs(tmp_path, monkeypatch, capsys):
    import signal
    import threading

    monkeypatch.setattr(B, "plan_with_pipeline", slow_plan)
    make_maps(tmp_path, ["a", "b", "c"])
    out = tmp_path / "out"
    timer = threading.Timer(3.0, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        code = hexpath(["batch", str(tmp_path / "*.hexmap"), "-o", str(out), "--workers", "2"])
    finally:
        timer.cancel()
    assert code == 130
    assert "interrupted" in capsys.readouterr().err
    left = sorted(p.name for p in out.rglob("*") if p.is_file())
    assert left == ["summary.csv", "summary.jsonl"]


def test_help_lists_batch_and_its_options(capsys):
    assert hexpath(["batch", "--help"]) == 0
    text = capsys.readouterr().out
    for opt in ("--workers", "--ray", "--overrides", "--force", "--set", "--start-cell", "exit status"):
        assert opt in text


# ------------------------------------------------------------------ with every real stage

def _real_pipeline_or_skip() -> None:
    import importlib

    for module in ("pipeline.mapping", "pipeline.plan_json", "pipeline.mcap_output", "planner.planning"):
        pytest.importorskip(module, reason=f"{module} is not merged yet")
    if "plan" not in importlib.import_module("planner").__all__:
        pytest.skip("planner.plan is not merged yet")


@pytest.mark.slow
def test_real_batch_on_sample_logs_and_a_hexmap_resumes_and_redoes_a_truncated_mcap(tmp_path, capsys):
    _real_pipeline_or_skip()
    samples = Path(__file__).resolve().parents[2] / "sample_logs"
    maps = tmp_path / "maps"
    maps.mkdir()
    (maps / "open.hexmap").write_text("type hex-axial\nr_c 1.6\nheight 4\nwidth 10\nmap\n"
                                      + "..........\n" * 4)
    (maps / "over.csv").write_text('input,start_cell,goal_cell\nopen.hexmap,"0,1","9,2"\n')
    out = tmp_path / "out"
    argv = ["batch", str(samples / "parking_lot.mcap"), str(samples / "warehouse.mcap"), str(maps),
            "--overrides", str(maps / "over.csv"), "-o", str(out), "--no-rerun", "--workers", "2"]
    assert hexpath(argv) == 0, capsys.readouterr().err
    rows = [json.loads(line) for line in (out / "summary.jsonl").read_text().splitlines()]
    assert [Path(r["input"]).name for r in rows] == ["parking_lot.mcap", "warehouse.mcap", "open.hexmap"]
    assert all(r["status"] == "ok" and r["max_abs_kappa"] <= 0.2 + 1e-9 for r in rows)
    for stem in ("parking_lot", "warehouse"):
        doc = json.loads((out / f"{stem}.plan.json").read_text())
        assert doc["status"] == "ok" and doc["certificate"]["ok"] is True
        assert (out / f"{stem}.hexpath.mcap").is_file()
    capsys.readouterr()
    assert hexpath(argv) == 0
    assert "3 skipped as complete" in capsys.readouterr().err
    mcap = out / "warehouse.hexpath.mcap"
    mcap.write_bytes(mcap.read_bytes()[:-100])               # lose the footer: redone
    assert hexpath(argv) == 0
    assert "2 skipped as complete" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == [
        ".hexpath-batch", "open.plan.json", "parking_lot.hexpath.mcap", "parking_lot.plan.json",
        "summary.csv", "summary.jsonl", "warehouse.hexpath.mcap", "warehouse.plan.json"]
