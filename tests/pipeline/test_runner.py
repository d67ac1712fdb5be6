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
                                 frame_id="map", stamp_ns=stamp_ns, grid=None)


def _search(status: Status, cells) -> SearchResult:
    path = None
    if cells is not None:
        cells = np.asarray(cells)
        path = GridPath(cells, np.zeros(len(cells) - 1, int), np.zeros(max(len(cells) - 2, 0), int), np.zeros(0, int))
    return SearchResult(status, "", path, 1.0, 1.0, 0.0, 10, 0.001, "obstacle_aware", "c3")


def _pose2d(x, y, yaw, frame="map", stamp=0):
    return types.SimpleNamespace(x=x, y=y, yaw=yaw, frame_id=frame, stamp_ns=stamp)


@pytest.fixture()
def stages(monkeypatch, tmp_path):
    """Fake stage modules with the real ones' call shapes; ``stages.plan_results`` is the queue of
    results the planner returns, ``stages.messages`` what the fake log reader holds."""
    rec = Recorder()
    ns = types.SimpleNamespace(rec=rec, plan_results=[], pose=_pose2d(1.0, 2.0, 0.5), goal=_pose2d(8.0, 2.0, 0.0),
                               messages={"/points": [100, 200, 300], "/goal_pose": [50]}, map_grid=None)

    def log(name):
        def f(*args, **kwargs):
            rec.calls.append((name, args, kwargs))
        return f

    errors = sys.modules["pipeline.errors"]
    mapping = types.ModuleType("pipeline.mapping")
    mapping.CloudConfig = lambda **kw: types.SimpleNamespace(**kw)

    def build_map_from_log(path, **kw):
        log("build_map_from_log")(path, **kw)
        return _map_data(kw["at_time_ns"] if kw["at_time_ns"] is not None else 5_000)

    def load_map(path, **kw):
        log("load_map")(path, **kw)
        if ns.map_grid is not None:
            return types.SimpleNamespace(raster=None, points=None, grid=ns.map_grid, bounds=(0, 0, 1, 1),
                                         frame_id="map", stamp_ns=None)
        return _map_data(None)

    def vehicle_pose(path, time_ns=None, **kw):
        log("vehicle_pose")(path, time_ns, **kw)
        if ns.pose is None:
            raise errors.TransformNotFound("map", "base_link", time_ns, "no such frame")
        return ns.pose

    def pose_lookup(reader, **kw):
        return lambda time_ns: vehicle_pose(reader.path, time_ns, **kw)

    def map_snapshots(path, times_ns, **kw):
        log("map_snapshots")(path, list(times_ns), **kw)
        for t in times_ns:
            yield _map_data(t if t is not None else 5_000)

    def last_goal(path, topic=None):
        log("last_goal")(path, topic)
        return ns.goal

    mapping.build_map_from_log, mapping.load_map = build_map_from_log, load_map
    mapping.vehicle_pose, mapping.last_goal = vehicle_pose, last_goal
    mapping.pose_lookup, mapping.map_snapshots = pose_lookup, map_snapshots
    monkeypatch.setitem(sys.modules, "pipeline.mapping", mapping)

    class LogReader:
        def __init__(self, path):
            self.path = path

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return None

        def topics(self):
            return [types.SimpleNamespace(topic=t, msgtype="x", count=len(v)) for t, v in ns.messages.items()]

        def find_topics(self, kind):
            wanted = {"pointcloud": "/points", "map": "/map", "scan": "/scan"}[kind]
            return [t for t in self.topics() if t.topic == wanted]

        def find_topic(self, kind, requested=None):
            return requested or self.find_topics(kind)[0].topic

        def messages(self, topics):
            (topic,) = topics
            for t in ns.messages[topic]:
                yield types.SimpleNamespace(topic=topic, log_time_ns=t, msg=ns.goal if topic == "/goal_pose" else None)

    sources = types.ModuleType("pipeline.sources")
    sources.LogReader = LogReader
    monkeypatch.setitem(sys.modules, "pipeline.sources", sources)
    messages = types.ModuleType("pipeline.messages")
    messages.decode_pose_stamped = lambda msg: msg
    monkeypatch.setitem(sys.modules, "pipeline.messages", messages)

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
                          timing={"search": 0.25, "smooth": 0.125, "certify": 0.0625, "total": 0.5})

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
            self.path = None if path is None else Path(path)
            log(f"{self.kind}.open")(path, *args, **kwargs)

        def close(self):
            log(f"{self.kind}.close")()
            if self.path is not None:
                self.path.write_bytes(b"x")

        def abort(self):
            log(f"{self.kind}.abort")()

        def add_plan(self, result, log_time_ns, **kw):
            log(f"{self.kind}.add_plan")(result, log_time_ns, **kw)

    class MCAPOutput(Sink):
        kind = "mcap"

    class RerunOutput(Sink):
        kind = "rerun"

    mcap_output = types.ModuleType("pipeline.mcap_output")
    mcap_output.MCAPOutput = MCAPOutput
    monkeypatch.setitem(sys.modules, "pipeline.mcap_output", mcap_output)
    rerun_output = types.ModuleType("pipeline.rerun_output")
    rerun_output.open_rerun_output = RerunOutput
    monkeypatch.setitem(sys.modules, "pipeline.rerun_output", rerun_output)

    render = types.ModuleType("pipeline.render")

    def write_plan_png(path, result, **kw):
        log("write_plan_png")(path, result, **kw)
        Path(path).write_bytes(b"png")

    render.write_plan_png = write_plan_png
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
        "mcap.open", "rerun.open", "mcap.add_plan", "rerun.add_plan", "mcap.close", "rerun.close",
        "write_plan_json",
    ]
    # the config's map settings reach the ingestion
    build = stages.rec.kwargs("build_map_from_log")
    assert build["frame"] == "map" and build["at_time_ns"] is None
    assert (build["map_topic"], build["cloud_topic"], build["scan_topic"]) == (None, None, None)
    assert vars(build["config"]) == {"voxel_m": 0.05, "height_band_m": (0.2, 2.0), "remove_ground": True,
                                     "outlier_neighbours": 0}
    assert stages.rec.kwargs("vehicle_pose") == {"base_frame": "base_link", "frame": "map"}
    # one static rerun plan with the occupancy grid and the obstacle points
    rerun_call = next(c for c in stages.rec.calls if c[0] == "rerun.add_plan")
    assert rerun_call[1][1] is None and rerun_call[2]["occupancy"] is not None
    assert rerun_call[2]["points"] is not None and rerun_call[2]["raster"] is None
    kw = stages.rec.kwargs("plan")
    assert kw["r_min"] == 5.0 and kw["start_yaw"] == 0.5 and kw["goal_yaw"] == 0.0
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
    # every stage is timed; the planner's own search / smooth / certify times are taken over
    assert list(outcome.timing)[:7] == list(runner.STAGES)
    assert outcome.timing["search"] == 0.25 and outcome.timing["smooth"] == 0.125
    assert outcome.timing["certify"] == 0.0625 and "plan_total" not in outcome.timing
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


def test_no_pose_and_no_goal_are_input_errors(stages, log_file, tmp_path, monkeypatch):
    stages.pose = None
    with pytest.raises(RunError, match="no transform 'base_link' -> 'map'.*; give --start or --start-cell") as info:
        run_plan(log_file, Config(), outdir=tmp_path / "o")
    assert info.value.code is Status.NO_POSE
    stages.pose, stages.goal = _pose2d(0, 0, 0), None
    with pytest.raises(RunError, match="no goal message on /goal_pose; give --goal") as info:
        run_plan(log_file, Config(), outdir=tmp_path / "o")
    assert info.value.code is Status.NO_GOAL and exit_status(info.value.code) == 2
    stages.goal = _pose2d(1, 1, 0, frame="odom")
    with pytest.raises(RunError, match="in frame 'odom', not 'map'") as info:
        run_plan(log_file, Config(), outdir=tmp_path / "o")

    def missing_topic(path, topic=None):
        raise sys.modules["pipeline.errors"].TopicNotFound(topic, [("/tf", "tf2_msgs/msg/TFMessage")])

    monkeypatch.setattr(sys.modules["pipeline.mapping"], "last_goal", missing_topic)
    with pytest.raises(RunError, match="no goal message on /goal_pose") as info:
        run_plan(log_file, Config(), outdir=tmp_path / "o")
    assert info.value.code is Status.NO_GOAL


def test_map_file_needs_start_and_goal(stages, tmp_path):
    f = tmp_path / "room.hexmap"
    f.write_text("unused")
    stages.map_grid = HexGrid(Layout(2.0), 0, 0, np.full((3, 3), CellState.FREE, np.uint8))
    with pytest.raises(RunError, match="--start") as info:
        run_plan(f, Config(), outdir=None)
    assert info.value.code is Status.INVALID_INPUT
    outcome = run_plan(f, Config(), start=Endpoint((0, 0)), goal=Endpoint((2, 0)), outdir=None)
    # a .hexmap is planned as given: no rasterisation or inflation, no obstacles for the certificate
    assert "inflate" not in stages.rec.names() and outcome.outputs == {}
    assert stages.rec.kwargs("plan")["obstacles"] is None and stages.rec.kwargs("plan")["footprint_radius"] is None
    assert stages.rec.calls[0][0] == "load_map"


def test_map_yaml_is_rasterised_and_png_rendered(stages, tmp_path):
    f = tmp_path / "office.yaml"
    f.write_text("unused")
    outcome = run_plan(f, Config(), start=Pose(0.0, 0.0), goal=Pose(1.0, 1.0), outdir=tmp_path / "o", png=True)
    names = stages.rec.names()
    assert "inflate" in names and "mcap.open" not in names  # no output MCAP without an input log
    assert set(outcome.outputs) == {"plan_json", "rrd", "png"}
    assert stages.rec.kwargs("write_plan_png")["points"] is not None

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
    # 11 clouds at 100..1100 ns: with every_n_clouds = 3 the updates are clouds 3, 6, 9 and the last
    stages.messages["/points"] = [100 * k for k in range(1, 12)]
    stages.messages["/goal_pose"] = [350]  # no goal before it: the first update (300) is skipped
    stages.plan_results = [(Status.OK, [(0, 0), (1, 0), (2, 0)]), (Status.NO_VALID_PATH, None)]
    seen = []
    outcome = run_replay(log_file, Config().with_overrides(["replay.every_n_clouds=3"]), outdir=tmp_path / "o",
                         progress=lambda d, t: seen.append((d, t)))
    times = [600, 900, 1100]
    assert [s.log_time_ns for s in outcome.steps] == times
    assert [s.status for s in outcome.steps] == [Status.OK, Status.NO_VALID_PATH, Status.OK]
    assert seen == [(1, 3), (2, 3), (3, 3)]  # the updates with a pose and a goal
    assert [c[1][1] for c in stages.rec.calls if c[0] == "vehicle_pose"] == times
    # the log is read once for all the maps, not once per update
    assert [c[1][1] for c in stages.rec.calls if c[0] == "map_snapshots"] == [times]
    assert "build_map_from_log" not in stages.rec.names()
    assert [c[1][1] for c in stages.rec.calls if c[0] == "mcap.add_plan"] == times
    assert [c[1][1] for c in stages.rec.calls if c[0] == "rerun.add_plan"] == times  # on the timeline
    # one layout for the whole replay, so cells stay comparable
    layouts = {id(c[1][1]) for c in stages.rec.calls if c[0] == "rasterize"}
    assert len(layouts) == 1
    summary = outcome.summary()
    assert summary["plans"] == 3 and summary["ok"] == 2 and summary["failures"] == {"NO_VALID_PATH": 1}
    assert summary["route_changes"] == 0 and summary["plan_time_s"]["p50"] is not None
    assert outcome.exit_status == 0
    report = json.loads(outcome.outputs["replay_json"].read_text())
    assert report["summary"] == json.loads(json.dumps(summary)) and len(report["steps"]) == 3


def test_replay_counts_route_changes(stages, log_file, tmp_path):
    stages.messages["/points"] = [100, 200, 300, 400]
    stages.plan_results = [
        (Status.OK, [(0, 0), (1, 0), (2, 0)]),
        (Status.OK, [(1, 0), (2, 0)]),  # the rest of the previous route
        (Status.NO_VALID_PATH, None),
        (Status.OK, [(1, 0), (1, 1), (2, 0)]),  # another route
    ]
    outcome = run_replay(log_file, Config().with_overrides(["replay.every_n_clouds=1"]), outdir=tmp_path / "o",
                         rerun=False)
    assert [s.route_changed for s in outcome.steps] == [False, False, False, True]
    assert outcome.summary()["route_changes"] == 1


def test_replay_on_occupancy_grids_plans_at_every_map(stages, log_file, tmp_path):
    stages.messages = {"/map": [10, 20, 30], "/goal_pose": [5]}
    outcome = run_replay(log_file, Config(), outdir=tmp_path / "o", rerun=False)
    assert [s.log_time_ns for s in outcome.steps] == [10, 20, 30]


def test_replay_with_fixed_goal_and_start(stages, log_file, tmp_path):
    stages.messages = {"/points": [100, 200], "/goal_pose": []}
    outcome = run_replay(log_file, Config().with_overrides(["replay.every_n_clouds=1"]), outdir=tmp_path / "o",
                         start=Pose(0.0, 0.0), goal=Pose(5.0, 5.0), rerun=False)
    assert len(outcome.steps) == 2 and "vehicle_pose" not in stages.rec.names()


def test_replay_skips_updates_before_the_goal_and_reports_nothing_to_plan(stages, log_file, tmp_path):
    stages.messages["/goal_pose"] = [10_000]  # after the last update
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
