"""pipeline.batch: discovery, overrides, summaries, isolation of failing/crashing inputs, resume,
Ctrl-C, and the Ray executor, all with a fake plan function (module level: it is pickled to
spawned workers) that reads tiny .hexmap inputs and writes a plan JSON and a real MCAP."""

from __future__ import annotations

import csv
import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from hexgrid.hexmap import parse_hexmap
from pipeline import batch as B
from pipeline.batch import BatchJob, EndpointOverride, PlanReport

HEXMAP = "type hex-axial\nr_c 1.0\nheight 2\nwidth 3\nmap\n...\n.@.\n"


# ------------------------------------------------------------------------------- fake planners

def fake_plan(input_path: Path, outdir: Path, options: dict) -> PlanReport:
    """Parses the hexmap; the file name chooses the behaviour (raise / kill / nopath / slow)."""
    from mcap.writer import Writer

    grid = parse_hexmap(input_path.read_text())
    name = input_path.stem
    if "raise" in name:
        raise RuntimeError("synthetic failure\nsecond line")
    if "killonce" in name:
        marker = Path(options["once_marker"])
        if not marker.exists():
            marker.touch()
            os.kill(os.getpid(), signal.SIGKILL)
    elif "kill" in name:
        os.kill(os.getpid(), signal.SIGKILL)
    if "exit" in name:
        os._exit(3)
    stem = input_path.stem
    if "slow" in name:
        (outdir / f"{stem}.plan.json").write_text("{ partial")  # a half-written file in staging
        time.sleep(float(options.get("sleep", 2.0)))
    nopath = "nopath" in name
    status = "NO_VALID_PATH" if nopath else "ok"
    (outdir / f"{stem}.plan.json").write_text(json.dumps(
        {"schema": "hexpath.plan/1", "status": status, "cells": int(grid.states.size),
         "options": {k: v for k, v in options.items() if isinstance(v, (str, int, float))}}))
    with open(outdir / f"{stem}.hexpath.mcap", "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("s", "jsonschema", b"{}")
        cid = w.register_channel("/t", "json", sid)
        w.add_message(cid, 1, b"{}", 1)
        w.finish()
    return PlanReport(status, 1 if nopath else 0, "no path" if nopath else "",
                      plan_time_s=0.01, path_length_m=None if nopath else 4.0,
                      max_abs_kappa=None if nopath else 0.2)


def write_inputs(root: Path, names) -> list[Path]:
    root.mkdir(parents=True, exist_ok=True)
    out = []
    for n in names:
        p = root / f"{n}.hexmap"
        p.write_text(HEXMAP)
        out.append(p.resolve())
    return out


def jobs_for(paths, **options) -> list[BatchJob]:
    subdirs = B.assign_output_dirs(paths)
    return [BatchJob(p, dict(options), s) for p, s in zip(paths, subdirs)]


def all_files(root: Path) -> list[str]:
    return sorted(os.path.relpath(os.path.join(d, f), root) for d, _, fs in os.walk(root) for f in fs)


# ----------------------------------------------------------------------------------- discovery

def test_discover_files_dirs_globs_sorted_and_deduplicated(tmp_path):
    d = tmp_path / "logs"
    (d / "sub").mkdir(parents=True)
    for rel in ("b.mcap", "a.bag", "sub/z.hexmap", "notes.txt", "sub/x.png"):
        (d / rel).write_text("x")
    (d / "map.yaml").write_text("image: map.pgm\nresolution: 0.05\n")
    (d / "params.yaml").write_text("planner: {}\n")          # not a map: skipped while scanning
    bag2 = d / "sub" / "run1"
    bag2.mkdir()
    (bag2 / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (bag2 / "run1_0.mcap").write_text("x")                     # part of the rosbag2 input
    (d / ".hexpath-batch").mkdir()
    (d / ".hexpath-batch" / "hidden.mcap").write_text("x")

    found = B.discover_inputs([d])
    rel = [os.path.relpath(p, d) for p in found]
    assert rel == ["a.bag", "b.mcap", "map.yaml", "sub/run1", "sub/z.hexmap"]

    # the same files again via a glob, an explicit file and the rosbag2 dir: no duplicates,
    # first occurrence wins the position
    again = B.discover_inputs([d / "sub" / "z.hexmap", str(d / "*.mcap"), d, bag2])
    assert [os.path.relpath(p, d) for p in again] == ["sub/z.hexmap", "b.mcap", "a.bag",
                                                     "map.yaml", "sub/run1"]
    assert all(p.is_absolute() for p in again)
    # an explicitly named .yaml is an input even without image: (plan will judge it)
    assert B.discover_inputs([d / "params.yaml"]) == [(d / "params.yaml").resolve()]


def test_discover_skips_the_output_directory(tmp_path):
    write_inputs(tmp_path / "logs", ["a"])
    write_inputs(tmp_path / "logs" / "out", ["a_previous_output"])
    want = [tmp_path / "logs" / "a.hexmap"]
    assert B.discover_inputs([tmp_path / "logs"], exclude=[tmp_path / "logs" / "out"]) == want
    assert B.discover_inputs([str(tmp_path / "logs" / "**" / "*.hexmap")],
                             exclude=[tmp_path / "logs" / "out"]) == want
    assert len(B.discover_inputs([tmp_path / "logs"])) == 2


def test_discover_recursive_glob(tmp_path):
    write_inputs(tmp_path / "a" / "b", ["m1", "m2"])
    write_inputs(tmp_path / "c", ["m0"])
    (tmp_path / "c" / "m0.png").write_text("x")
    found = B.discover_inputs([str(tmp_path / "**" / "*.hexmap")])
    assert [os.path.relpath(p, tmp_path) for p in found] == ["a/b/m1.hexmap", "a/b/m2.hexmap", "c/m0.hexmap"]
    assert [p.name for p in B.discover_inputs([str(tmp_path / "c" / "*")])] == ["m0.hexmap"]


@pytest.mark.parametrize("args, error", [
    ([], B.NoInputs),
    (["missing.mcap"], B.InputNotFound),
    (["*.nothing"], B.NoInputs),
    (["notes.txt"], B.UnsupportedInput),
    (["empty"], B.NoInputs),
])
def test_discover_bad_arguments(tmp_path, monkeypatch, args, error):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("x")
    (tmp_path / "empty").mkdir()
    with pytest.raises(error) as e:
        B.discover_inputs(args)
    assert isinstance(e.value, B.BatchError)


def test_output_dirs_only_for_colliding_stems(tmp_path):
    paths = [tmp_path / "a" / "map.yaml", tmp_path / "b" / "map.yaml", tmp_path / "c" / "other.yaml"]
    subdirs = B.assign_output_dirs(paths)
    assert subdirs[2] == ""
    assert subdirs[0].startswith("map-") and subdirs[1].startswith("map-") and subdirs[0] != subdirs[1]
    assert B.assign_output_dirs(paths) == subdirs


# ----------------------------------------------------------------------------------- overrides

def test_overrides_csv_and_jsonl(tmp_path):
    inputs = write_inputs(tmp_path / "maps", ["m1", "m2", "m3"])
    f = tmp_path / "over.csv"
    f.write_text('input,start,goal_cell\nmaps/m1.hexmap,"1.0,2.0,90deg",\n'
                 f'{inputs[1]},,"2,1,0"\n')
    got = B.read_overrides(f, inputs)
    assert got == {inputs[0]: EndpointOverride(start="1.0,2.0,90deg"),
                   inputs[1]: EndpointOverride(goal_cell="2,1,0")}
    j = tmp_path / "over.jsonl"
    j.write_text('{"input": "maps/m3.hexmap", "start_cell": [0, 0, 2], "goal": "3.5,1"}\n\n'
                 '{"input": "maps/m1.hexmap", "start": [1.5, 2, 0.25]}\n')
    got = B.read_overrides(j, inputs)
    assert got[inputs[2]] == EndpointOverride(start_cell="0,0,2", goal="3.5,1")
    assert got[inputs[0]] == EndpointOverride(start="1.5,2,0.25")


@pytest.mark.parametrize("name, text, line, fragment", [
    ("o.csv", "input,strat\nmaps/m1.hexmap,1\n", 1, "unknown column 'strat'"),
    ("o.csv", "input,start\n,1\n", 2, "missing 'input'"),
    ("o.csv", "input,start\nmaps/zz.hexmap,1\n", 2, "not among the batch inputs"),
    ("o.csv", "input,start\nmaps/m1.hexmap,1\nmaps/m1.hexmap,2\n", 3, "listed twice"),
    ("o.csv", "input,start,start_cell\nmaps/m1.hexmap,\"1,2\",\"0,0\"\n", 2, "not both"),
    ("o.csv", "input,start\nmaps/m1.hexmap,1,2\n", 2, "more values"),
    ("o.csv", "", 1, "empty"),
    ("o.jsonl", '{"input": "maps/m1.hexmap"}\n{"input": \n', 2, "not JSON"),
    ("o.jsonl", '["maps/m1.hexmap"]\n', 1, "JSON object"),
    ("o.jsonl", '{"input": "maps/m1.hexmap", "goal": 3}\n', 1, "goal"),
    ("o.jsonl", '{"input": "maps/m1.hexmap", "goal": ["a", 1]}\n', 1, "numbers"),
    ("o.jsonl", '{"input": "maps/m1.hexmap", "speed": 1}\n', 1, "unknown key 'speed'"),
])
def test_overrides_bad_files(tmp_path, name, text, line, fragment):
    inputs = write_inputs(tmp_path / "maps", ["m1"])
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(B.OverridesError) as e:
        B.read_overrides(f, inputs)
    assert e.value.line == line and fragment in str(e.value)
    assert str(e.value).startswith(f"{f}:{line}: ")


def test_overrides_missing_file(tmp_path):
    with pytest.raises(B.OverridesError, match="cannot read"):
        B.read_overrides(tmp_path / "nope.csv", [])


# ---------------------------------------------------------------------- running and summaries

def test_batch_runs_all_and_writes_summaries(tmp_path):
    inputs = write_inputs(tmp_path / "in", ["a", "b_nopath", "c"])
    out = tmp_path / "out"
    seen = []
    res = B.run_batch(jobs_for(inputs), out, plan_fn=fake_plan, workers=2, progress=seen.append)
    assert not res.interrupted and res.exit_code == 1
    assert [s.input for s in res.summaries] == [os.fspath(p) for p in inputs]   # job order
    assert [s.status for s in res.summaries] == ["ok", "NO_VALID_PATH", "ok"]
    a = res.summaries[0]
    assert a.outputs == (os.fspath(out / "a.hexpath.mcap"), os.fspath(out / "a.plan.json"))
    assert a.path_length_m == 4.0 and a.max_abs_kappa == 0.2 and a.error is None
    assert res.summaries[1].error == "no path"
    # progress: one call per input, counts monotone, last one complete
    assert [p.done for p in seen] == [1, 2, 3] and seen[-1].failures == 1 and seen[-1].total == 3
    assert seen[-1].eta_s == 0
    rows = [json.loads(line) for line in (out / "summary.jsonl").read_text().splitlines()]
    assert rows == [s.as_dict() for s in res.summaries]
    with open(out / "summary.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [r["status"] for r in table] == ["ok", "NO_VALID_PATH", "ok"]
    assert table[0]["outputs"].split(";") == list(a.outputs)
    assert table[1]["path_length_m"] == "" and table[0]["exit_code"] == "0"
    # no staging or temp files remain
    assert not (out / ".hexpath-batch" / "staging").exists()
    assert not [f for f in all_files(out) if f.endswith(".tmp")]


def test_colliding_stems_get_their_own_directories(tmp_path):
    inputs = write_inputs(tmp_path / "x", ["map"]) + write_inputs(tmp_path / "y", ["map"])
    res = B.run_batch(jobs_for(inputs), tmp_path / "out", plan_fn=fake_plan, workers=1)
    dirs = {Path(s.outputs[0]).parent.name for s in res.summaries}
    assert len(dirs) == 2 and all(d.startswith("map-") for d in dirs)


def test_exit_code_rule():
    s = lambda code: B.InputSummary("x", "s", code)  # noqa: E731
    assert B.batch_exit_code([]) == 0
    assert B.batch_exit_code([s(0), s(0)]) == 0
    assert B.batch_exit_code([s(0), s(1)]) == 1
    assert B.batch_exit_code([s(1), s(2), s(0)]) == 2


def test_duplicate_jobs_and_bad_workers_rejected(tmp_path):
    inputs = write_inputs(tmp_path, ["a"])
    with pytest.raises(B.BatchError, match="twice"):
        B.run_batch([BatchJob(inputs[0]), BatchJob(inputs[0])], tmp_path / "o", plan_fn=fake_plan)
    with pytest.raises(B.BatchError, match="at least 1"):
        B.run_batch(jobs_for(inputs), tmp_path / "o", plan_fn=fake_plan, workers=0)


# -------------------------------------------------------------------------------- isolation

def test_raising_and_killed_inputs_are_recorded_and_the_rest_completes(tmp_path):
    inputs = write_inputs(tmp_path / "in", ["a", "b_raise", "c_kill", "d", "e_exit", "f", "g"])
    out = tmp_path / "out"
    res = B.run_batch(jobs_for(inputs), out, plan_fn=fake_plan, workers=2)
    by = {Path(s.input).stem: s for s in res.summaries}
    assert {k: v.status for k, v in by.items()} == {
        "a": "ok", "b_raise": "error", "c_kill": "crashed", "d": "ok", "e_exit": "crashed",
        "f": "ok", "g": "ok"}
    assert by["b_raise"].error == "RuntimeError: synthetic failure" and by["b_raise"].exit_code == 2
    assert "worker process died" in by["c_kill"].error
    assert res.exit_code == 2
    for k in ("a", "d", "f", "g"):
        assert (out / f"{k}.plan.json").is_file()
    for k in ("b_raise", "c_kill", "e_exit"):   # nothing under a final name for failed inputs
        assert not list(out.glob(f"{k}.*"))
    assert not (out / ".hexpath-batch" / "staging").exists()


@pytest.mark.parametrize("context", ["forkserver", "spawn"])
def test_single_worker_crash_is_attributed_directly(tmp_path, context):
    inputs = write_inputs(tmp_path / "in", ["a_kill", "b"])
    res = B.run_batch(jobs_for(inputs), tmp_path / "out", plan_fn=fake_plan, workers=1,
                      mp_context=context)
    assert [s.status for s in res.summaries] == ["crashed", "ok"]


def test_fork_is_refused(tmp_path):
    with pytest.raises(B.BatchError, match="forkserver"):
        B.run_batch(jobs_for(write_inputs(tmp_path, ["a"])), tmp_path / "o", plan_fn=fake_plan,
                    mp_context="fork")


# ------------------------------------------------------------------------------------ resume

def test_resume_skips_complete_outputs_force_redoes_and_corruption_is_redone(tmp_path):
    inputs = write_inputs(tmp_path / "in", ["a", "b", "c", "d_raise"])
    out = tmp_path / "out"
    first = B.run_batch(jobs_for(inputs), out, plan_fn=fake_plan, workers=1)
    mtimes = {f: (out / f).stat().st_mtime_ns for f in all_files(out) if not f.startswith(".")}

    again = B.run_batch(jobs_for(inputs), out, plan_fn=fake_plan, workers=1)
    assert [s.resumed for s in again.summaries] == [True, True, True, False]   # errors are retried
    assert [s.status for s in again.summaries] == ["ok", "ok", "ok", "error"]
    assert again.summaries[0].outputs == first.summaries[0].outputs
    for f in ("a.plan.json", "b.hexpath.mcap", "c.plan.json"):
        assert (out / f).stat().st_mtime_ns == mtimes[f]

    # corrupt a's plan JSON (same size, not JSON) and truncate b's MCAP: both are redone
    pj = out / "a.plan.json"
    st = pj.stat()
    pj.write_text("x" * st.st_size)
    os.utime(pj, ns=(st.st_atime_ns, st.st_mtime_ns))
    mc = out / "b.hexpath.mcap"
    data = mc.read_bytes()
    mc.write_bytes(data[: len(data) // 2])
    third = B.run_batch(jobs_for(inputs), out, plan_fn=fake_plan, workers=1)
    assert [s.resumed for s in third.summaries] == [False, False, True, False]
    assert json.loads(pj.read_text())["status"] == "ok"

    # different options (e.g. another --set) change the fingerprint: redone
    fourth = B.run_batch(jobs_for(inputs, w_kappa=2.0), out, plan_fn=fake_plan, workers=1)
    assert not any(s.resumed for s in fourth.summaries)
    # --force redoes everything even when complete
    forced = B.run_batch(jobs_for(inputs, w_kappa=2.0), out, plan_fn=fake_plan, workers=1, force=True)
    assert not any(s.resumed for s in forced.summaries)
    assert (out / "c.plan.json").stat().st_mtime_ns != mtimes["c.plan.json"]


def test_resume_notices_a_changed_input(tmp_path):
    inputs = write_inputs(tmp_path / "in", ["a"])
    out = tmp_path / "out"
    B.run_batch(jobs_for(inputs), out, plan_fn=fake_plan, workers=1)
    inputs[0].write_text(HEXMAP.replace("height 2", "height 2 ").replace(".@.", "..."))
    res = B.run_batch(jobs_for(inputs), out, plan_fn=fake_plan, workers=1)
    assert not res.summaries[0].resumed


def test_completion_record_is_checked_against_the_outputs(tmp_path):
    inputs = write_inputs(tmp_path / "in", ["a"])
    out = tmp_path / "out"
    B.run_batch(jobs_for(inputs), out, plan_fn=fake_plan, workers=1)
    (out / "a.hexpath.mcap").unlink()                       # an output gone
    assert not B.run_batch(jobs_for(inputs), out, plan_fn=fake_plan, workers=1).summaries[0].resumed
    for rec in (out / ".hexpath-batch" / "done").iterdir():  # a broken completion record
        rec.write_text("{")
    assert not B.run_batch(jobs_for(inputs), out, plan_fn=fake_plan, workers=1).summaries[0].resumed


# ------------------------------------------------------------------------------------- Ctrl-C

def _check_interrupted(res, out: Path) -> None:
    assert res.interrupted and res.exit_code == 130
    statuses = [s.status for s in res.summaries]
    assert "interrupted" in statuses
    assert not (out / ".hexpath-batch" / "staging").exists()
    files = all_files(out)
    assert not [f for f in files if f.endswith(".tmp")]
    for f in files:                                           # every output is a complete file
        if f.endswith(".json") and not f.startswith(".hexpath-batch"):
            json.loads((out / f).read_text())
    # outputs exist only for inputs that finished
    for s in res.summaries:
        if s.status == "interrupted":
            assert not list(out.glob(f"{Path(s.input).stem}.*"))
    rows = [json.loads(line) for line in (out / "summary.jsonl").read_text().splitlines()]
    assert [r["status"] for r in rows] == statuses


def test_keyboard_interrupt_from_progress_stops_cleanly(tmp_path):
    inputs = write_inputs(tmp_path / "in", ["a", "b_slow", "c_slow", "d", "e"])
    out = tmp_path / "out"

    def progress(p):
        raise KeyboardInterrupt

    t0 = time.perf_counter()
    res = B.run_batch(jobs_for(inputs, sleep=30.0), out, plan_fn=fake_plan, workers=2,
                      progress=progress)
    assert time.perf_counter() - t0 < 25                   # the slow tasks were stopped, not awaited
    assert res.summaries[0].status == "ok"
    _check_interrupted(res, out)


def test_sigint_while_waiting_stops_cleanly(tmp_path):
    inputs = write_inputs(tmp_path / "in", ["a_slow", "b_slow", "c"])
    out = tmp_path / "out"
    timer = threading.Timer(4.0, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        res = B.run_batch(jobs_for(inputs, sleep=60.0), out, plan_fn=fake_plan, workers=2)
    finally:
        timer.cancel()
    assert [s.status for s in res.summaries] == ["interrupted"] * 3
    _check_interrupted(res, out)
    # and the next run completes them
    done = B.run_batch(jobs_for(inputs, sleep=0.01), out, plan_fn=fake_plan, workers=2)
    assert [s.status for s in done.summaries] == ["ok"] * 3


# ------------------------------------------------------------------------------------------ Ray

@pytest.fixture(scope="session")
def ray_local():
    """One local Ray instance for the session (its start-up costs seconds)."""
    ray = pytest.importorskip("ray")
    import sys

    from ray import cloudpickle

    # workers cannot import this test module by name: ship its functions by value
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    repo = Path(__file__).resolve().parents[2]
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": os.fspath(repo)}})
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_runs_tasks_retries_dead_workers_records_failures_and_resumes(ray_local, tmp_path):
    inputs = write_inputs(tmp_path / "in", ["a", "b_raise", "c_nopath", "d_killonce", "e"])
    out = tmp_path / "out"
    seen = []
    res = B.run_batch(jobs_for(inputs, once_marker=os.fspath(tmp_path / "died")), out,
                      plan_fn=fake_plan, ray_address="auto", ray_max_retries=1, progress=seen.append)
    by = {Path(s.input).stem: s for s in res.summaries}
    assert {k: v.status for k, v in by.items()} == {
        "a": "ok", "b_raise": "error", "c_nopath": "NO_VALID_PATH", "d_killonce": "ok", "e": "ok"}
    assert (tmp_path / "died").exists()                     # d's first worker really died
    assert by["b_raise"].error == "RuntimeError: synthetic failure"
    assert len(seen) == 5 and res.exit_code == 2
    assert (out / "a.plan.json").is_file() and (out / "summary.csv").is_file()
    assert not (out / ".hexpath-batch" / "staging").exists()
    again = B.run_batch(jobs_for(inputs, once_marker=os.fspath(tmp_path / "died")), out,
                        plan_fn=fake_plan, ray_address="auto")
    assert [s.resumed for s in again.summaries] == [True, False, True, True, True]
    # a worker that dies on every attempt is recorded as crashed
    killed = write_inputs(tmp_path / "in2", ["f_kill"])
    res = B.run_batch(jobs_for(killed), tmp_path / "out2", plan_fn=fake_plan, ray_address="auto",
                      ray_max_retries=0)
    assert res.summaries[0].status == "crashed" and res.summaries[0].exit_code == 2
    assert res.summaries[0].error


def test_ray_missing_says_how_to_install(monkeypatch, tmp_path):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *a, **k):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    inputs = write_inputs(tmp_path, ["a"])
    with pytest.raises(B.RayUnavailable, match=r"pip install 'hexpath\[ray\]'"):
        B.run_batch(jobs_for(inputs), tmp_path / "o", plan_fn=fake_plan, ray_address="auto")


# ------------------------------------------------------------- the run_plan adapter (in process)

def test_plan_with_pipeline_maps_outcomes_and_run_errors(monkeypatch, tmp_path):
    import dataclasses

    from hexgrid.errors import HexmapParseError
    from pipeline import errors, runner
    from planner.results import Certificate, PlanResult, Status

    cert = Certificate(True, 0.18, 0.2, 0.1, None, None, 0.0, 0.0, None, True, None, 12.5)
    result = PlanResult(Status.OK, "", None, None, None, None, None, cert, 5.0)
    outcome = runner.RunOutcome(result, {}, None, {"import": 1.0, "search": 0.25, "smooth": 0.5})
    calls = []

    def fake_run_plan(input_path, **kw):
        calls.append((input_path, kw))
        return behaviour(input_path)

    monkeypatch.setattr(runner, "run_plan", fake_run_plan)
    behaviour = lambda p: outcome  # noqa: E731
    rep = B.plan_with_pipeline(Path("m.hexmap"), tmp_path, {"config": "C", "start": "S"})
    assert rep == PlanReport("ok", 0, "", plan_time_s=0.75, path_length_m=12.5, max_abs_kappa=0.18)
    assert calls[0][1] == {"outdir": tmp_path, "force": True, "config": "C", "start": "S"}

    nopath = dataclasses.replace(result, status=Status.NO_VALID_PATH, message="boxed in", certificate=None)
    behaviour = lambda p: dataclasses.replace(outcome, result=nopath)  # noqa: E731
    assert B.plan_with_pipeline(Path("m"), tmp_path, {}) == PlanReport(
        "NO_VALID_PATH", 1, "boxed in", plan_time_s=0.75)

    def raising(exc):
        def f(p):
            raise exc
        return f

    cases = [(runner.RunError(Status.NO_GOAL, "no goal message"), "NO_GOAL", 2),
             (HexmapParseError("bad", 3), "INVALID_INPUT", 2)]
    # PipelineErrors are told apart with the ingestion stage's NoMapData (as tools.cli does)
    if hasattr(errors, "NoMapData"):
        cases += [(errors.CorruptLog("x.mcap", "truncated"), "INVALID_INPUT", 2),
                  (errors.NoMapData("x.mcap", []), "NO_MAP", 2)]
    for exc, status, code in cases:
        behaviour = raising(exc)
        rep = B.plan_with_pipeline(Path("m"), tmp_path, {})
        assert (rep.status, rep.exit_code) == (status, code) and rep.message == str(exc)
    behaviour = raising(PermissionError("denied"))
    with pytest.raises(PermissionError):    # not an input verdict: run_task records it as error
        B.plan_with_pipeline(Path("m"), tmp_path, {})
