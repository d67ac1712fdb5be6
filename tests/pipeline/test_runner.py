"""pipeline.runner: the orchestration, against fake stages that record how they are called.

The real ingestion, rasterisation, planner and output stages are separate modules; here every one
is replaced by a fake (sys.modules / monkeypatch) so these tests pin the order of the calls, the
arguments taken from the config, the timing record, the output names and the failure handling.
"""

from __future__ import annotations

import json
import sys
import types
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

import hexgrid
import planner
from hexgrid import CellState, HexGrid, Layout
from pipeline import runner
from pipeline.config import Config
from pipeline.errors import InputNotFound
from pipeline.runner import RunError, exit_status, run_plan, run_replay
from planner.results import (
    Endpoint,
    GridPath,
    PlanResult,
    Pose,
    SearchResult,
    SmoothPath,
    Status,
)


class Recorder:
    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple, dict]] = []

    def names(self) -> list[str]:
        return [c[0] for c in self.calls]

    def kwargs(self, name: str) -> dict:
        return next(c[2] for c in self.calls if c[0] == name)


def _map_data(stamp_ns: int = 5_000):
    return types.SimpleNamespace(raster=None, points=np.zeros((3, 2)), bounds=(-1.0, -2.0, 10.0, 10.0),
                                 frame_id="map", stamp_ns=stamp_ns)


def _search(status: Status, cells) -> SearchResult:
    path = None
    if cells is not None:
        cells = np.asarray(cells)
        path = GridPath(cells, np.zeros(len(cells) - 1, int), np.zeros(max(len(cells) - 2, 0), int), np.zeros(0, int))
    return SearchResult(status, "", path, 1.0, 1.0, 0.0, 10, 0.001, "obstacle_aware", "c3")


@pytest.fixture()
def stages(monkeypatch, tmp_path):
    """Fake stage modules; ``stages.plan_results`` is the queue of results the planner returns."""
    rec = Recorder()
    ns = types.SimpleNamespace(rec=rec, plan_results=[], pose=Pose(1.0, 2.0, 0.5), goal=Pose(8.0, 2.0, None),
                               updates=[_map_data(100), _map_data(200), _map_data(300)])

    def log(name):
        def f(*args, **kwargs):
            rec.calls.append((name, args, kwargs))
        return f

    mapping = types.ModuleType("pipeline.mapping")

    def build_map_from_log(path, **kw):
        log("build_map_from_log")(path, **kw)
        return _map_data()

    def vehicle_pose(path, **kw):
        log("vehicle_pose")(path, **kw)
        return ns.pose

    def last_goal(path, **kw):
        log("last_goal")(path, **kw)
        return ns.goal

    def map_updates(path, **kw):
        log("map_updates")(path, **kw)
        return iter(ns.updates)

    mapping.build_map_from_log, mapping.vehicle_pose, mapping.last_goal = build_map_from_log, vehicle_pose, last_goal
    mapping.map_updates = map_updates
    monkeypatch.setitem(sys.modules, "pipeline.mapping", mapping)

    class FakeObstacles:
        @classmethod
        def from_points(cls, xy, bounds):
            log("from_points")(xy, bounds)
            return cls()

        @classmethod
        def from_raster(cls, raster, unknown):
            log("from_raster")(raster, unknown=unknown)
            return cls()

    def grid_of(layout):
        return HexGrid(layout, 0, 0, np.zeros((4, 6), np.uint8))

    def rasterize(obstacles, layout):
        log("rasterize")(obstacles, layout)
        return grid_of(layout)

    def inflate(obstacles, layout, radius_m):
        log("inflate")(obstacles, layout, radius_m=radius_m)
        return grid_of(layout)

    monkeypatch.setattr(hexgrid, "Obstacles", FakeObstacles, raising=False)
    monkeypatch.setattr(hexgrid, "rasterize", rasterize, raising=False)
    monkeypatch.setattr(hexgrid, "inflate", inflate, raising=False)

    def plan(grid, start, goal, **kw):
        log("plan")(grid, start, goal, **kw)
        status, cells = ns.plan_results.pop(0) if ns.plan_results else (Status.OK, [(0, 0), (1, 0), (2, 0)])
        smooth = None
        if status is Status.OK:
            s = np.array([0.0, 2.0])
            smooth = SmoothPath(np.array([[0, 0, 0, 0, 2.0]]), s, s, s * 0, s * 0, s * 0)
        return PlanResult(status, "fake" if status is Status.OK else f"{status.value} happened", grid,
                          Endpoint((0, 0)), Endpoint((2, 0)), _search(status, cells), smooth, None, 5.0,
                          timing={"search": 0.25, "smooth": 0.125})

    monkeypatch.setattr(planner, "plan", plan, raising=False)

    plan_json = types.ModuleType("pipeline.plan_json")

    def write_plan_json(path, result, *, config, input_info=None, timing=None, force=False):
        log("write_plan_json")(path, result, config=config, input_info=input_info, timing=timing, force=force)
        doc = {"schema": "hexpath.plan/1", "status": result.status.value, "timing": timing, "config": config}
        Path(path).write_text(json.dumps(doc))
        return doc

    plan_json.write_plan_json = write_plan_json
    plan_json.format_plan_json = lambda doc: json.dumps(doc) + "\n"
    monkeypatch.setitem(sys.modules, "pipeline.plan_json", plan_json)

    class Sink:
        kind = ""

        def __init__(self, path, *args, **kwargs):
            self.path = Path(path)
            log(f"{self.kind}.open")(path, *args, **kwargs)

        def close(self):
            log(f"{self.kind}.close")()
            self.path.write_bytes(b"x")

        def abort(self):
            log(f"{self.kind}.abort")()

    class MCAPOutput(Sink):
        kind = "mcap"

        def add_plan(self, result, log_time_ns):
            log("mcap.add_plan")(result, log_time_ns)

    class RerunOutput(Sink):
        kind = "rerun"

        def log_plan(self, result, **kw):
            log("rerun.log_plan")(result, **kw)

    for name, attr, cls in (("pipeline.mcap_output", "MCAPOutput", MCAPOutput),
                            ("pipeline.rerun_output", "RerunOutput", RerunOutput)):
        m = types.ModuleType(name)
        setattr(m, attr, cls)
        monkeypatch.setitem(sys.modules, name, m)

    render = types.ModuleType("pipeline.render")

    def render_png(path, result, **kw):
        log("render_png")(path, result, **kw)
        Path(path).write_bytes(b"png")

    render.render_png = render_png
    monkeypatch.setitem(sys.modules, "pipeline.render", render)

    atomic = types.ModuleType("pipeline.atomic")

    @contextmanager
    def atomic_output(path, force=False):
        with open(path, "wb") as f:
            yield f

    atomic.atomic_output = atomic_output
    monkeypatch.setitem(sys.modules, "pipeline.atomic", atomic)
    return ns


@pytest.fixture()
def log_file(tmp_path) -> Path:
    p = tmp_path / "drive.mcap"
    p.write_bytes(b"not read by the fakes")
    return p


def test_plan_on_a_log_calls_the_stages_in_order(stages, log_file, tmp_path):
    out = tmp_path / "out"
    outcome = run_plan(log_file, Config(), outdir=out)
    names = stages.rec.names()
    assert names == [
        "vehicle_pose", "last_goal", "build_map_from_log", "from_points", "rasterize", "inflate", "plan",
        "mcap.open", "rerun.open", "mcap.add_plan", "rerun.log_plan", "mcap.close", "rerun.close",
        "write_plan_json",
    ]
    kw = stages.rec.kwargs("plan")
    assert kw["r_min"] == 5.0 and kw["start_yaw"] == 0.5 and kw["goal_yaw"] is None
    assert kw["sample_spacing"] == pytest.approx(5 / 3.329 / 4)
    assert kw["cost_table"] == "curvature_penalty" and kw["footprint_radius"] == 1.0 and kw["trace"] is True
    assert stages.rec.kwargs("inflate")["radius_m"] == 1.0
    layout = next(c[1][1] for c in stages.rec.calls if c[0] == "rasterize")
    assert layout.r_c == pytest.approx(5 / 3.329) and layout.origin == (-1.0, -2.0)  # bounds' corner
    # the plan goes into the MCAP at the map's log time
    assert next(c[1][1] for c in stages.rec.calls if c[0] == "mcap.add_plan") == 5_000
    assert outcome.status is Status.OK and outcome.exit_status == 0
    assert outcome.outputs == {
        "plan_json": out / "drive.plan.json", "mcap": out / "drive.hexpath.mcap", "rrd": out / "drive.rrd",
    }
    assert all(p.exists() for p in outcome.outputs.values())
    # every stage is timed; the planner's own search / smooth times are taken over
    assert list(outcome.timing)[:7] == list(runner.STAGES)
    assert outcome.timing["search"] == 0.25 and outcome.timing["smooth"] == 0.125
    assert outcome.timing["total"] == pytest.approx(sum(v for k, v in outcome.timing.items() if k != "total"))
    assert outcome.result.timing == outcome.timing
    # the resolved config is recorded
    assert stages.rec.kwargs("write_plan_json")["config"]["grid"]["r_c"] == pytest.approx(5 / 3.329)


def test_given_start_and_goal_skip_the_log_lookups(stages, log_file, tmp_path):
    outcome = run_plan(
        log_file, Config(), start=Endpoint((1, 2), 4), goal=Pose(3.0, 4.0, 1.0), outdir=tmp_path / "o",
        rerun=False, png=True,
    )
    names = stages.rec.names()
    assert "vehicle_pose" not in names and "last_goal" not in names and "rerun.open" not in names
    args = next(c for c in stages.rec.calls if c[0] == "plan")
    assert args[1][1] == hexgrid.Hex(1, 2)
    assert args[2]["start_yaw"] == pytest.approx(4 * np.pi / 3)  # direction 4's angle
    assert args[2]["goal_yaw"] == 1.0
    assert outcome.outputs["png"].exists()


def test_no_pose_and_no_goal_are_input_errors(stages, log_file, tmp_path):
    stages.pose = None
    with pytest.raises(RunError, match="no map -> base_link transform") as info:
        run_plan(log_file, Config(), outdir=tmp_path / "o")
    assert info.value.code is Status.NO_POSE
    stages.pose, stages.goal = Pose(0, 0), None
    with pytest.raises(RunError, match="/goal_pose") as info:
        run_plan(log_file, Config(), outdir=tmp_path / "o")
    assert info.value.code is Status.NO_GOAL and exit_status(info.value.code) == 2


def test_map_file_needs_start_and_goal(stages, tmp_path, monkeypatch):
    f = tmp_path / "room.hexmap"
    f.write_text("unused")
    grid = HexGrid(Layout(1.0), 0, 0, np.full((3, 3), CellState.FREE, np.uint8))
    maps = types.ModuleType("pipeline.maps")
    maps.load_map = lambda path, **kw: grid
    monkeypatch.setitem(sys.modules, "pipeline.maps", maps)
    with pytest.raises(RunError, match="--start") as info:
        run_plan(f, Config(), outdir=None)
    assert info.value.code is Status.INVALID_INPUT
    outcome = run_plan(f, Config(), start=Endpoint((0, 0)), goal=Endpoint((2, 0)), outdir=None)
    # a .hexmap is planned as given: no rasterisation or inflation, no obstacles for the certificate
    assert "inflate" not in stages.rec.names() and outcome.outputs == {}
    assert stages.rec.kwargs("plan")["obstacles"] is None and stages.rec.kwargs("plan")["footprint_radius"] is None


def test_failed_plan_is_written_and_exit_status_1(stages, log_file, tmp_path):
    stages.plan_results = [(Status.START_OCCUPIED, None)]
    outcome = run_plan(log_file, Config(), outdir=tmp_path / "o", rerun=False)
    assert outcome.status is Status.START_OCCUPIED and outcome.exit_status == 1
    assert json.loads(outcome.outputs["plan_json"].read_text())["status"] == "START_OCCUPIED"


def test_existing_outputs_fail_before_any_work_unless_forced(stages, log_file, tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "drive.rrd").write_bytes(b"old")
    with pytest.raises(RunError, match=r"drive.rrd exists \(use --force"):
        run_plan(log_file, Config(), outdir=out)
    assert stages.rec.names() == []
    run_plan(log_file, Config(), outdir=out, force=True)
    assert (out / "drive.rrd").read_bytes() == b"x"


def test_output_failure_aborts_the_sinks(stages, log_file, tmp_path, monkeypatch):
    def broken(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(sys.modules["pipeline.mcap_output"].MCAPOutput, "add_plan", broken)
    with pytest.raises(OSError, match="disk full"):
        run_plan(log_file, Config(), outdir=tmp_path / "o")
    assert "mcap.abort" in stages.rec.names() and "rerun.abort" in stages.rec.names()
    assert "write_plan_json" not in stages.rec.names()


def test_input_kinds(tmp_path):
    for name, kind in (("a.mcap", "log"), ("b.bag", "log"), ("c.db3", "log"), ("m.yaml", "map_yaml"),
                       ("h.hexmap", "hexmap"), ("p.pcd", "cloud"), ("q.PLY", "cloud")):
        (tmp_path / name).write_bytes(b"")
        assert runner.input_kind(tmp_path / name) == kind
    (tmp_path / "bagdir").mkdir()
    assert runner.input_kind(tmp_path / "bagdir") == "log"
    (tmp_path / "x.txt").write_bytes(b"")
    with pytest.raises(RunError, match="cannot tell what"):
        runner.input_kind(tmp_path / "x.txt")
    with pytest.raises(InputNotFound):
        runner.input_kind(tmp_path / "missing.mcap")


def test_exit_status_mapping():
    assert exit_status(Status.OK) == 0
    for s in (Status.START_OCCUPIED, Status.GOAL_OUTSIDE_MAP, Status.NO_VALID_PATH, Status.TIMEOUT,
              Status.SMOOTHING_FAILED):
        assert exit_status(s) == 1
    for s in (Status.INVALID_INPUT, Status.NO_MAP, Status.NO_POSE, Status.NO_GOAL):
        assert exit_status(s) == 2


def test_replay_plans_at_every_update(stages, log_file, tmp_path):
    # second plan continues the first route from its next cell, the third takes another route
    stages.plan_results = [
        (Status.OK, [(0, 0), (1, 0), (2, 0)]),
        (Status.OK, [(1, 0), (2, 0)]),
        (Status.NO_VALID_PATH, None),
    ]
    stages.updates.append(_map_data(400))
    stages.plan_results.append((Status.OK, [(1, 0), (1, 1), (2, 0)]))
    seen = []
    outcome = run_replay(log_file, Config(), outdir=tmp_path / "o", progress=lambda d, t: seen.append(d))
    assert [s.log_time_ns for s in outcome.steps] == [100, 200, 300, 400]
    assert [s.route_changed for s in outcome.steps] == [False, False, False, True]
    assert seen == [1, 2, 3, 4]
    poses = [c[2]["at_ns"] for c in stages.rec.calls if c[0] == "vehicle_pose"]
    assert poses == [100, 200, 300, 400]
    assert [c[1][1] for c in stages.rec.calls if c[0] == "mcap.add_plan"] == [100, 200, 300, 400]
    # one layout for the whole replay, so cells stay comparable
    layouts = {id(c[1][1]) for c in stages.rec.calls if c[0] == "rasterize"}
    assert len(layouts) == 1
    assert stages.rec.kwargs("map_updates")["every_n_clouds"] == 5
    summary = outcome.summary()
    assert summary["plans"] == 4 and summary["ok"] == 3 and summary["failures"] == {"NO_VALID_PATH": 1}
    assert summary["route_changes"] == 1 and summary["plan_time_s"]["p50"] is not None
    assert outcome.exit_status == 0
    report = json.loads(outcome.outputs["replay_json"].read_text())
    assert report["summary"] == json.loads(json.dumps(summary)) and len(report["steps"]) == 4


def test_replay_skips_updates_before_the_goal_and_reports_nothing_to_plan(stages, log_file, tmp_path):
    stages.goal = None
    outcome = run_replay(log_file, Config(), outdir=tmp_path / "o", rerun=False)
    assert outcome.steps == () and outcome.exit_status == 2
    assert outcome.summary()["plan_time_s"] == {"p50": None, "p90": None, "max": None}


def test_replay_needs_a_log(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text("x")
    with pytest.raises(RunError, match="replay needs a log"):
        run_replay(f, Config(), outdir=tmp_path / "o")


def test_notebook_api_accepts_tuples_mappings_and_overrides(stages, log_file):
    import pipeline

    result = pipeline.run(log_file, config={"vehicle": {"r_min": 4.0}}, overrides=["planner.w_kappa=2"],
                          start=(1.0, 2.0, 0.0), goal=(5.0, 6.0))
    assert isinstance(result, PlanResult) and result.ok
    kw = stages.rec.kwargs("plan")
    assert kw["r_min"] == 4.0 and kw["w_kappa"] == 2.0
    assert "write_plan_json" not in stages.rec.names()
    with pytest.raises(RunError, match=r"\(x, y\) or \(x, y, yaw\)"):
        pipeline.run(log_file, start=(1.0,), goal=(5.0, 6.0))


def test_percentile_is_nearest_rank():
    assert runner._percentile([1.0, 2.0, 3.0, 4.0], 50) == 2.0
    assert runner._percentile([1.0, 2.0, 3.0, 4.0], 90) == 4.0
    assert runner._percentile([7.0], 90) == 7.0
