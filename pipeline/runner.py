"""Orchestration of a hexpath run: read -> map -> rasterise + inflate -> plan -> write.

This module only calls the stages and times them; it holds no algorithm. :func:`run_plan` is
what ``hexpath plan`` does, :func:`run_replay` what ``hexpath replay`` does, and :func:`run` is
the notebook entry point (``pipeline.run(...)``) returning the same :class:`PlanResult` the CLI
writes. Stage modules are imported inside the functions, so importing this module is cheap and
the first stage timed ("import") shows what loading numba / open3d / rerun costs.

The calls into the ingestion (pipeline.mapping, pipeline.sources), rasterisation (hexgrid),
planner (planner.plan) and output stages (pipeline.plan_json, mcap_output, rerun_output, render)
are collected in the small ``_stage_*`` functions and ``_Sinks`` below, so that each contract
lives in one place.
"""

from __future__ import annotations

import importlib
import math
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

from planner.results import Endpoint, PlanResult, Pose, Status

from .config import Config, load_config
from .errors import InputNotFound, PipelineError

__all__ = [
    "InputKind",
    "ReplayOutcome",
    "ReplayStep",
    "RunError",
    "RunOutcome",
    "exit_status",
    "input_kind",
    "run",
    "run_plan",
    "run_replay",
]

#: Stage names of the timing record, in pipeline order (seconds each; "total" is the sum of all).
STAGES = ("import", "read", "map", "rasterise_inflate", "search", "smooth", "write")

#: Statuses that mean the input (not the planning problem) is unusable: exit status 2.
_INPUT_FAILURES = {Status.INVALID_INPUT, Status.NO_MAP, Status.NO_POSE, Status.NO_GOAL}

InputKind = Literal["log", "map_yaml", "hexmap", "cloud"]
_MAP_SUFFIXES = {".yaml": "map_yaml", ".yml": "map_yaml", ".hexmap": "hexmap", ".pcd": "cloud", ".ply": "cloud"}
_LOG_SUFFIXES = (".mcap", ".db3", ".bag")


class RunError(PipelineError):
    """The run cannot start: no start pose, no goal, no map, or an unusable argument.

    ``code`` is the failure code the CLI prints (NO_POSE, NO_GOAL, NO_MAP, INVALID_INPUT).
    """

    def __init__(self, code: Status, message: str) -> None:
        super().__init__(message)
        self.code = code


def exit_status(status: Status) -> int:
    """The CLI exit status of a plan status: 0 ok, 2 unusable input, 1 any other failure code."""
    if status is Status.OK:
        return 0
    return 2 if status in _INPUT_FAILURES else 1


def input_kind(path: str | Path) -> InputKind:
    """What ``path`` is, by suffix (a directory is a rosbag2 log).

    Raises InputNotFound when it does not exist, RunError (INVALID_INPUT) when no kind fits.
    """
    p = Path(path)
    if not p.exists():
        raise InputNotFound(p)
    if p.is_dir() or p.suffix.lower() in _LOG_SUFFIXES:
        return "log"
    kind = _MAP_SUFFIXES.get(p.suffix.lower())
    if kind is None:
        raise RunError(
            Status.INVALID_INPUT,
            f"cannot tell what {p} is from its suffix; expected a log (.mcap, .db3, .bag, rosbag2 "
            "folder), a map (.yaml, .hexmap) or a cloud (.pcd, .ply)",
        )
    return kind


# --------------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class RunOutcome:
    """One ``plan`` run: the plan, the files written (kind -> path), the plan JSON document."""

    result: PlanResult
    outputs: dict[str, Path]
    document: dict[str, Any] | None
    timing: dict[str, float]
    #: what ``recover`` skipped of a damaged log (one line), None when the log was read whole
    recovered: str | None = None

    @property
    def status(self) -> Status:
        return self.result.status

    @property
    def exit_status(self) -> int:
        return exit_status(self.result.status)


@dataclass(frozen=True)
class ReplayStep:
    """One replanning along a replayed log."""

    log_time_ns: int
    status: Status
    message: str
    plan_time_s: float
    length_m: float | None
    route_changed: bool


@dataclass(frozen=True)
class ReplayOutcome:
    steps: tuple[ReplayStep, ...]
    outputs: dict[str, Path]
    timing: dict[str, float]

    @property
    def exit_status(self) -> int:
        """0 when some plan succeeded, 2 when there was nothing to plan on, else 1."""
        if any(s.status is Status.OK for s in self.steps):
            return 0
        return 2 if not self.steps else 1

    def summary(self) -> dict[str, Any]:
        """Plans, failures by code, plan-time percentiles (s) and route changes."""
        times = sorted(s.plan_time_s for s in self.steps)
        failures: dict[str, int] = {}
        for s in self.steps:
            if s.status is not Status.OK:
                failures[s.status.value] = failures.get(s.status.value, 0) + 1
        return {
            "plans": len(self.steps),
            "ok": sum(s.status is Status.OK for s in self.steps),
            "failures": dict(sorted(failures.items())),
            "plan_time_s": {
                "p50": _percentile(times, 50),
                "p90": _percentile(times, 90),
                "max": times[-1] if times else None,
            },
            "route_changes": sum(s.route_changed for s in self.steps),
        }


def _percentile(sorted_values: Sequence[float], pct: float) -> float | None:
    """Nearest-rank percentile of an ascending sequence; None when it is empty."""
    if not sorted_values:
        return None
    rank = max(1, math.ceil(pct / 100 * len(sorted_values)))
    return float(sorted_values[rank - 1])


class _Timer:
    """Accumulates wall time per stage name into ``self.timing``."""

    def __init__(self) -> None:
        self.timing: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add(stage, time.perf_counter() - t0)

    def add(self, stage: str, seconds: float) -> None:
        self.timing[stage] = self.timing.get(stage, 0.0) + float(seconds)

    def record(self) -> dict[str, float]:
        out = {k: self.timing.get(k, 0.0) for k in STAGES}
        out.update({k: v for k, v in self.timing.items() if k not in out})
        out["total"] = sum(out.values())
        return out


# --------------------------------------------------------------------------------------------
# stage calls (one per stage API)

#: Neighbours of the statistical outlier removal when ``[map] outlier_removal`` is on.
OUTLIER_NEIGHBOURS = 20


def _module(name: str):
    return importlib.import_module(name)


def _import_stages(kind: InputKind, rerun: bool, png: bool) -> None:
    """Load the stage modules up front so that their import cost is timed as its own stage."""
    names = ["hexgrid", "planner", "pipeline.mapping", "pipeline.plan_json"]
    if kind == "log":
        names.append("pipeline.mcap_output")
    if rerun:
        names.append("pipeline.rerun_output")
    if png:
        names.append("pipeline.render")
    for name in names:
        _module(name)


def _cloud_config(config: Config):
    """The ingestion's cloud processing settings from ``[map]``."""
    m = config.map
    return _module("pipeline.mapping").CloudConfig(
        voxel_m=m.voxel_m,
        height_band_m=(m.height_min, m.height_max),
        remove_ground=m.ground == "ransac",
        outlier_neighbours=OUTLIER_NEIGHBOURS if m.outlier_removal else 0,
    )


def _stage_read_map_file(path: Path, config: Config):
    """MapData of a map file: a raster (.yaml), points (.pcd/.ply) or a ready grid (.hexmap)."""
    return _module("pipeline.mapping").load_map(path, config=_cloud_config(config))


def _map_options(config: Config) -> dict[str, Any]:
    m = config.map
    return {"map_topic": m.topic("map"), "cloud_topic": m.topic("cloud"), "scan_topic": m.topic("scan"),
            "frame": m.map_frame, "config": _cloud_config(config)}


def _stage_log_map(path: Path, config: Config):
    """MapData of a whole log: its OccupancyGrid, else its clouds or scans."""
    return _module("pipeline.mapping").build_map_from_log(path, at_time_ns=None, **_map_options(config))


def _stage_log_maps(path: Path, config: Config, times_ns: Sequence[int]) -> Iterator[Any]:
    """MapData of a log as it stood at each of ``times_ns`` (ascending), from one pass (replay)."""
    return _module("pipeline.mapping").map_snapshots(path, times_ns, **_map_options(config))


def _stage_pose_lookup(path: Path, config: Config) -> Callable[[int | None], Pose]:
    """``pose_at(t)``: the recorded map -> base_link pose at ``t`` (None: the latest); the log's
    TF is read once, here. ``pose_at`` raises RunError NO_POSE where there is none."""
    errors = _module("pipeline.errors")
    with _module("pipeline.sources").LogReader(path) as log:
        lookup = _module("pipeline.mapping").pose_lookup(
            log, base_frame=config.map.base_frame, frame=config.map.map_frame
        )

    def pose_at(t_ns: int | None) -> Pose:
        try:
            p = lookup(t_ns)
        except errors.TransformNotFound as exc:
            raise RunError(Status.NO_POSE, f"{exc}; give --start or --start-cell") from None
        return Pose(p.x, p.y, p.yaw)

    return pose_at


def _stage_vehicle_pose(path: Path, config: Config) -> Pose:
    """The latest recorded map -> base_link pose; RunError NO_POSE if none."""
    return _stage_pose_lookup(path, config)(None)


def _as_goal(p: Any, config: Config) -> Pose:
    """A decoded goal message as a map-frame Pose (goals in another frame are refused)."""
    frame = str(p.frame_id).lstrip("/")
    if frame not in ("", config.map.map_frame):
        raise RunError(
            Status.NO_GOAL,
            f"the goal on {config.map.goal_topic} is in frame {frame!r}, not {config.map.map_frame!r}; "
            "give --goal or --goal-cell",
        )
    return Pose(p.x, p.y, p.yaw)


def _no_goal(path: Path, config: Config) -> RunError:
    return RunError(
        Status.NO_GOAL, f"{path} has no goal message on {config.map.goal_topic}; give --goal or --goal-cell"
    )


def _stage_last_goal(path: Path, config: Config) -> Pose:
    """The last goal message of the log; RunError NO_GOAL when there is none."""
    errors = _module("pipeline.errors")
    try:
        p = _module("pipeline.mapping").last_goal(path, config.map.goal_topic)
    except errors.TopicNotFound:
        raise _no_goal(path, config) from None
    if p is None:
        raise _no_goal(path, config)
    return _as_goal(p, config)


def _stage_goals(path: Path, config: Config) -> list[tuple[int, Pose]]:
    """Every goal message of the log as (log time, Pose), in log-time order (replay)."""
    sources, messages = _module("pipeline.sources"), _module("pipeline.messages")
    with sources.LogReader(path) as log:
        if not any(t.topic == config.map.goal_topic for t in log.topics()):
            return []
        return [(m.log_time_ns, _as_goal(messages.decode_pose_stamped(m.msg), config))
                for m in log.messages([config.map.goal_topic])]


def _stage_update_times(path: Path, config: Config) -> list[int]:
    """Log times of the map updates (replay): every OccupancyGrid, else every ``every_n_clouds``-th
    cloud or scan and the last one. The source is chosen as the map is (grid, clouds, scans)."""
    sources, errors = _module("pipeline.sources"), _module("pipeline.errors")
    m = config.map
    named = {name: m.topic(name) for name in ("map", "cloud", "scan") if m.topic(name) is not None}
    with sources.LogReader(path) as log:
        for kind, name in (("map", "map"), ("pointcloud", "cloud"), ("scan", "scan")):
            if (name in named) if named else bool(log.find_topics(kind)):
                topic = log.find_topic(kind, named.get(name))
                break
        else:
            raise errors.NoMapData(path, [(t.topic, t.msgtype) for t in log.topics()])
        times = [msg.log_time_ns for msg in log.messages([topic])]
    if kind == "map" or not times:
        return times
    n = config.replay.every_n_clouds
    picked = times[n - 1 :: n]
    return picked if picked and picked[-1] == times[-1] else [*picked, times[-1]]


def _stage_hex_grids(map_data: Any, config: Config, layout: Any = None):
    """(layout, obstacles, occupancy grid, inflated planning grid) of a raster or points map.

    The layout's origin is the raster's origin (rotated with it) or the bounds' lower corner,
    unless ``layout`` is given (replay keeps the first one so cells stay comparable).
    """
    hexgrid = _module("hexgrid")
    if map_data.raster is not None:
        obstacles = hexgrid.Obstacles.from_raster(map_data.raster, unknown=config.map.unknown)
        x0, y0, yaw = map_data.raster.origin
    else:
        obstacles = hexgrid.Obstacles.from_points(map_data.points, map_data.bounds)
        x0, y0, yaw = map_data.bounds[0], map_data.bounds[1], 0.0
    if layout is None:
        layout = hexgrid.Layout(config.r_c, origin=(x0, y0), rotation=yaw + config.rotation_rad)
    occupancy = hexgrid.rasterize(obstacles, layout)
    grid = hexgrid.inflate(obstacles, layout, config.vehicle.footprint_radius)
    return layout, obstacles, occupancy, grid


def _endpoint_args(endpoint: Pose | Endpoint, layout: Any) -> tuple[Any, float | None]:
    """(the planner's start/goal argument, yaw): a cell with a direction index becomes that
    direction's angle, a pose its own yaw."""
    if isinstance(endpoint, Endpoint):
        hexgrid = _module("hexgrid")
        cell = hexgrid.Hex(int(endpoint.cell[0]), int(endpoint.cell[1]))
        yaw = None if endpoint.direction is None else float(layout.direction_angle(endpoint.direction))
        return cell, yaw
    return endpoint, endpoint.yaw


def _stage_plan(grid: Any, start: Pose | Endpoint, goal: Pose | Endpoint, config: Config, obstacles: Any) -> PlanResult:
    start_arg, start_yaw = _endpoint_args(start, grid.layout)
    goal_arg, goal_yaw = _endpoint_args(goal, grid.layout)
    p = config.planner
    return _module("planner").plan(
        grid,
        start_arg,
        goal_arg,
        r_min=config.vehicle.r_min,
        start_yaw=start_yaw,
        goal_yaw=goal_yaw,
        model=p.model,
        cost_table=p.cost_table_arg,
        w_n=p.w_n,
        w_kappa=p.w_kappa,
        heuristic=p.heuristic,
        timeout_s=p.timeout_s,
        sample_spacing=config.sample_spacing,
        obstacles=obstacles,
        footprint_radius=config.vehicle.footprint_radius if obstacles is not None else None,
        trace=True,
    )


class _Sinks:
    """The optional outputs of a run (MCAP, rerun, PNG) behind one add/close/abort interface;
    ``paths`` (from :func:`_output_paths`) says which files to write."""

    def __init__(self, paths: Mapping[str, Path], input_path: Path, config: Config, *, force: bool,
                 spawn: bool, connect: str | None) -> None:
        self.paths = {k: v for k, v in paths.items() if k in ("mcap", "rrd", "png")}
        self._force = force
        self._mcap = self._rerun = None
        try:
            if "mcap" in self.paths:
                self._mcap = _module("pipeline.mcap_output").MCAPOutput(
                    self.paths["mcap"], input_path, force=force, config=config.to_dict()
                )
            if "rrd" in self.paths or spawn or connect:
                self._rerun = _module("pipeline.rerun_output").open_rerun_output(
                    self.paths.get("rrd"), force=force, spawn=spawn, connect=connect,
                    recording_id=f"hexpath:{_stem(input_path)}",
                )
        except BaseException:
            self.abort()
            raise

    def add(self, result: PlanResult, log_time_ns: int | None, map_data: Any, occupancy: Any, *,
            timeline: bool) -> None:
        """Write one plan; ``timeline``: on the rerun log-time timeline (replay), else static."""
        raster = None if map_data is None else map_data.raster
        points = None if map_data is None else map_data.points
        if self._mcap is not None:
            self._mcap.add_plan(result, 0 if log_time_ns is None else log_time_ns)
        if self._rerun is not None:
            self._rerun.add_plan(result, log_time_ns if timeline else None, occupancy=occupancy, raster=raster,
                                 points=points)
        if "png" in self.paths:
            _module("pipeline.render").write_plan_png(self.paths["png"], result, force=self._force, raster=raster,
                                                      points=points)

    def close(self) -> None:
        for sink in (self._mcap, self._rerun):
            if sink is not None:
                sink.close()

    def abort(self) -> None:
        """Drop the unfinished outputs."""
        for sink in (self._mcap, self._rerun):
            if sink is not None:
                sink.abort()


def _output_paths(outdir: Path, stem: str, kind: InputKind, config: Config, *, rerun: bool, png: bool,
                  replay: bool) -> dict[str, Path]:
    """What a run writes (kind -> path): the plan / replay JSON, and the enabled sinks."""
    paths = {"replay_json" if replay else "plan_json": outdir / f"{stem}.{'replay' if replay else 'plan'}.json"}
    if kind == "log" and config.output.mcap:
        paths["mcap"] = outdir / f"{stem}.hexpath.mcap"
    if rerun:
        paths["rrd"] = outdir / f"{stem}.rrd"
    if png:
        paths["png"] = outdir / f"{stem}.png"
    return paths


def _check_outputs_free(paths: Mapping[str, Path], force: bool) -> None:
    """Fail before any work when an output exists and ``force`` is not given."""
    existing = [p for p in paths.values() if p.exists()]
    if existing and not force:
        raise RunError(Status.INVALID_INPUT, f"output {existing[0]} exists (use --force to overwrite)")


def _stem(path: Path) -> str:
    return path.stem if path.suffix else path.name


# --------------------------------------------------------------------------------------------
# plan


@dataclass(frozen=True)
class _Prepared:
    """Everything the planner call and the outputs need from the input."""

    map_data: Any  # MapData, or None for a .hexmap
    obstacles: Any  # hexgrid.Obstacles for the certificate's clearance, None for a .hexmap
    occupancy: Any  # the hex grid before inflation (None for a .hexmap)
    grid: Any  # the planning grid
    start: Pose | Endpoint
    goal: Pose | Endpoint
    log_time_ns: int | None


def _prepare(
    input_path: Path,
    kind: InputKind,
    config: Config,
    start: Pose | Endpoint | None,
    goal: Pose | Endpoint | None,
    timer: _Timer,
) -> _Prepared:
    """Read the input and build the planning grid (a .hexmap is the grid as given)."""
    with timer("read"):
        if kind == "log":
            start = start if start is not None else _stage_vehicle_pose(input_path, config)
            goal = goal if goal is not None else _stage_last_goal(input_path, config)
        else:
            for name, value in (("start", start), ("goal", goal)):
                if value is None:
                    raise RunError(Status.INVALID_INPUT,
                                   f"a {kind} input records no {name}; give --{name} or --{name}-cell")
            map_data = _stage_read_map_file(input_path, config)
    with timer("map"):
        if kind == "log":
            map_data = _stage_log_map(input_path, config)
    if map_data.grid is not None:
        _check_grid_ratio(map_data.grid.layout.r_c, config)
        return _Prepared(None, None, None, map_data.grid, start, goal, None)
    with timer("rasterise_inflate"):
        _, obstacles, occupancy, grid = _stage_hex_grids(map_data, config)
    return _Prepared(map_data, obstacles, occupancy, grid, start, goal, map_data.stamp_ns)


def _check_grid_ratio(r_c: float, config: Config) -> None:
    """RunError (INVALID_INPUT) when a ready grid's (.hexmap) r_c is too small for vehicle.r_min
    under the model: the config checks its own r_c, but a .hexmap brings its own, and planning on
    it would only end, after every re-search, in SMOOTHING_FAILED."""
    from .config import MODEL_LIMITS

    limit = MODEL_LIMITS[config.planner.model]
    ratio = config.vehicle.r_min / r_c
    if ratio > limit * (1 + 1e-9):
        raise RunError(
            Status.INVALID_INPUT,
            f"the map's r_c = {r_c:g} m is too small for vehicle.r_min = {config.vehicle.r_min:g} m: r_min / r_c = "
            f"{ratio:.4g} exceeds the {config.planner.model} model's limit {limit:g} "
            f"(use vehicle.r_min <= {limit * r_c:.4g} or a map with r_c >= {config.vehicle.r_min / limit:.4g})",
        )


def _fold_plan_timing(result: PlanResult, timer: _Timer, elapsed: float) -> None:
    """Add the planner's own stage times (search, smooth, certify) to the run's timer; ``elapsed``
    (the whole call) counts as search when the planner reports none."""
    inner = {k: v for k, v in result.timing.items() if k != "total"}
    if not inner:
        timer.add("search", elapsed)
    for k, v in inner.items():
        timer.add(k, v)


def run_plan(
    input_path: str | Path,
    config: Config,
    *,
    start: Pose | Endpoint | None = None,
    goal: Pose | Endpoint | None = None,
    outdir: str | Path | None = "hexpath-out",
    rerun: bool | None = None,
    png: bool | None = None,
    force: bool = False,
    spawn: bool = False,
    connect: str | None = None,
    recover: bool = False,
) -> RunOutcome:
    """Plan once on ``input_path`` (a log, a map_server .yaml, a .hexmap or a .pcd/.ply cloud).

    ``start`` / ``goal``: a world :class:`Pose` (yaw optional) or an :class:`Endpoint` cell with an
    optional direction index; for a log they default to the last recorded map -> base_link pose
    and the last goal message. ``outdir`` receives ``<stem>.plan.json`` (always), ``<stem>.rrd``
    (``rerun``, default from the config), ``<stem>.hexpath.mcap`` (log input, ``[output] mcap``)
    and ``<stem>.png`` (``png``); None writes nothing. A plan that fails is a result, written like
    a success; see :func:`exit_status`.

    ``recover``: a damaged (e.g. truncated) .mcap log is read up to its last complete record, from
    a repaired copy in a temporary folder (the input is never written); ``RunOutcome.recovered``
    says how much was skipped. A log that is whole is read as usual.

    Raises RunError (NO_POSE, NO_GOAL, INVALID_INPUT), the stages' PipelineError / HexgridError
    subclasses (unreadable input, existing outputs without ``force``) and OSError.
    """
    input_path = Path(input_path)
    kind = input_kind(input_path)
    if recover and kind == "log" and input_path.is_file() and input_path.suffix.lower() == ".mcap":
        with tempfile.TemporaryDirectory(prefix="hexpath-recover-") as folder:
            read_path, note = _recovered_copy(input_path, Path(folder))
            outcome = _run_plan(input_path, read_path, kind, config, start, goal, outdir, rerun, png, force,
                                spawn, connect, note)
        return replace(outcome, recovered=note)
    return _run_plan(input_path, input_path, kind, config, start, goal, outdir, rerun, png, force, spawn, connect)


def _recovered_copy(input_path: Path, folder: Path) -> tuple[Path, str | None]:
    """(path to read, note): the input itself when it is whole, else its readable prefix in ``folder``."""
    mcap_check = _module("pipeline.mcap_check")
    if mcap_check.scan_mcap(input_path).error is None:
        return input_path, None
    copy = folder / input_path.name
    layout = mcap_check.write_readable_prefix(input_path, copy)
    skipped = layout.size - layout.complete_end
    return copy, (f"recovered {layout.complete_end} of {layout.size} bytes ({layout.chunks} complete chunks), "
                  f"skipped {skipped} bytes: {layout.error}")


def _run_plan(input_path: Path, read_path: Path, kind: InputKind, config: Config, start: Pose | Endpoint | None,
              goal: Pose | Endpoint | None, outdir: str | Path | None, rerun: bool | None, png: bool | None,
              force: bool, spawn: bool, connect: str | None, recovered: str | None = None) -> RunOutcome:
    """:func:`run_plan` reading ``read_path`` (the input, or its recovered copy) for ``input_path``."""
    rerun = config.output.rerun if rerun is None else rerun
    png = config.output.png if png is None else png
    writing = outdir is not None
    timer = _Timer()
    with timer("import"):
        _import_stages(kind, rerun and writing, png and writing)
    if writing:
        outdir = Path(outdir)
        paths = _output_paths(outdir, _stem(input_path), kind, config, rerun=rerun, png=png, replay=False)
        _check_outputs_free(paths, force)
    prep = _prepare(read_path, kind, config, start, goal, timer)
    t0 = time.perf_counter()
    result = _stage_plan(prep.grid, prep.start, prep.goal, config, prep.obstacles)
    _fold_plan_timing(result, timer, time.perf_counter() - t0)
    if not writing:
        timing = timer.record()
        return RunOutcome(replace(result, timing=timing), {}, None, timing)
    with timer("write"):
        outdir.mkdir(parents=True, exist_ok=True)
        sinks = _Sinks(paths, read_path, config, force=force, spawn=spawn, connect=connect)
        try:
            sinks.add(result, prep.log_time_ns, prep.map_data, prep.occupancy, timeline=False)
            sinks.close()
        except BaseException:
            sinks.abort()
            raise
    timing = timer.record()
    result = replace(result, timing=timing)
    document = _module("pipeline.plan_json").write_plan_json(
        paths["plan_json"], result, config=config.to_dict(), input_info=_input_info(input_path, kind, recovered),
        timing=timing, force=force,
    )
    return RunOutcome(result, paths, document, timing)


def _input_info(path: Path, kind: InputKind, recovered: str | None = None) -> dict[str, Any]:
    info: dict[str, Any] = {"path": str(path), "kind": kind}
    if recovered is not None:
        info["recovered"] = recovered
    return info


# --------------------------------------------------------------------------------------------
# replay


def _route_changed(previous: PlanResult | None, current: PlanResult) -> bool:
    """True when ``current``'s grid path is not the rest of ``previous``'s from the new start cell."""
    if previous is None or not current.ok or previous.search is None or previous.search.path is None:
        return False
    old = [tuple(c) for c in previous.search.path.cells.tolist()]
    new = [tuple(c) for c in current.search.path.cells.tolist()]
    if new[0] not in old:
        return True
    return old[old.index(new[0]):] != new


def run_replay(
    log_path: str | Path,
    config: Config,
    *,
    start: Pose | Endpoint | None = None,
    goal: Pose | Endpoint | None = None,
    outdir: str | Path = "hexpath-out",
    rerun: bool | None = None,
    force: bool = False,
    spawn: bool = False,
    connect: str | None = None,
    progress: Callable[[int, int | None], None] | None = None,
) -> ReplayOutcome:
    """Replan at every map update of ``log_path`` from the vehicle's pose at that time to the goal
    valid at that time (or the fixed ``start`` / ``goal``), writing every plan into the output MCAP
    at its log time and onto the rerun timeline, plus ``<stem>.replay.json`` (per-plan rows and
    the summary). ``progress(done, total)`` is called as the plans are made (``total``: the map
    updates that have a pose and a goal). The log is read once for all the maps.

    Map updates: every OccupancyGrid, or every ``[replay] every_n_clouds``-th cloud / scan (and
    the last). Updates without a pose or a goal yet are skipped; a failed plan is a step with its
    code.
    Raises like :func:`run_plan`.
    """
    log_path = Path(log_path)
    if input_kind(log_path) != "log":
        raise RunError(Status.INVALID_INPUT, f"replay needs a log (.mcap, .db3, .bag, rosbag2 folder), got {log_path}")
    rerun = config.output.rerun if rerun is None else rerun
    timer = _Timer()
    with timer("import"):
        _import_stages("log", rerun, False)
    outdir = Path(outdir)
    paths = _output_paths(outdir, _stem(log_path), "log", config, rerun=rerun, png=False, replay=True)
    _check_outputs_free(paths, force)
    with timer("read"):
        times = _stage_update_times(log_path, config)
        goals = [] if goal is not None else _stage_goals(log_path, config)
        todo = _replay_endpoints(log_path, config, times, start, goal, goals)
    outdir.mkdir(parents=True, exist_ok=True)
    sinks = _Sinks(paths, log_path, config, force=force, spawn=spawn, connect=connect)
    steps: list[ReplayStep] = []
    layout = previous = None
    snapshots = _stage_log_maps(log_path, config, [t for t, _, _ in todo])
    try:
        for k, (t_ns, pose, g) in enumerate(todo):
            if progress is not None and k:
                progress(k, len(todo))
            with timer("map"):
                map_data = next(snapshots)
            with timer("rasterise_inflate"):
                layout, obstacles, occupancy, grid = _stage_hex_grids(map_data, config, layout)
            t0 = time.perf_counter()
            result = _stage_plan(grid, pose, g, config, obstacles)
            plan_time = time.perf_counter() - t0
            _fold_plan_timing(result, timer, plan_time)
            with timer("write"):
                sinks.add(result, t_ns, map_data, occupancy, timeline=True)
            steps.append(
                ReplayStep(
                    log_time_ns=t_ns,
                    status=result.status,
                    message=result.message,
                    plan_time_s=plan_time,
                    length_m=result.smooth.length if result.smooth is not None else None,
                    route_changed=_route_changed(previous, result),
                )
            )
            if result.ok:
                previous = result
        if progress is not None:
            progress(len(todo), len(todo))
        with timer("write"):
            sinks.close()
    except BaseException:
        sinks.abort()
        raise
    finally:
        snapshots.close()
    outcome = ReplayOutcome(tuple(steps), paths, timer.record())
    _write_replay_report(paths["replay_json"], outcome, config, force)
    return outcome


def _replay_endpoints(log_path: Path, config: Config, times: Sequence[int], start: Pose | Endpoint | None,
                      goal: Pose | Endpoint | None, goals: Sequence[tuple[int, Pose]]) -> list[tuple[int, Any, Any]]:
    """(time, start, goal) of every map update that has a goal and a vehicle pose by then (the
    fixed ``start`` / ``goal`` when given); the others are skipped."""
    todo: list[tuple[int, Any, Any]] = []
    pose_at = _stage_pose_lookup(log_path, config) if start is None else None
    for t_ns in times:
        g = goal if goal is not None else next((p for t, p in reversed(goals) if t <= t_ns), None)
        if g is None:  # no goal yet at this time
            continue
        try:
            pose = start if pose_at is None else pose_at(t_ns)
        except RunError:  # no pose yet at this time
            continue
        todo.append((t_ns, pose, g))
    return todo


def _write_replay_report(path: Path, outcome: ReplayOutcome, config: Config, force: bool) -> None:
    import json

    atomic_output = _module("pipeline.atomic").atomic_output
    document = {
        "schema": "hexpath.replay/1",
        "summary": outcome.summary(),
        "steps": [
            {
                "log_time_ns": s.log_time_ns,
                "status": s.status.value,
                "message": s.message,
                "plan_time_s": s.plan_time_s,
                "length_m": s.length_m,
                "route_changed": s.route_changed,
            }
            for s in outcome.steps
        ],
        "timing": outcome.timing,
        "config": config.to_dict(),
    }
    with atomic_output(path, force=force) as f:
        f.write((json.dumps(document, indent=2) + "\n").encode("utf-8"))


# --------------------------------------------------------------------------------------------
# notebook API


def run(
    input_path: str | Path,
    *,
    config: Config | str | Path | Mapping[str, Any] | None = None,
    overrides: Sequence[str] = (),
    start: Pose | Endpoint | tuple[float, ...] | None = None,
    goal: Pose | Endpoint | tuple[float, ...] | None = None,
    outdir: str | Path | None = None,
    force: bool = False,
) -> PlanResult:
    """Plan on ``input_path`` from a notebook; the same PlanResult the CLI writes.

    ``config``: a Config, a TOML file path, a nested mapping, or None (defaults); ``overrides``
    are ``"section.key=value"`` strings. ``start`` / ``goal`` may be ``(x, y)`` / ``(x, y, yaw)``
    tuples (metres, radians). Nothing is written unless ``outdir`` is given.

        >>> result = pipeline.run("sample_logs/parking_lot.mcap")  # doctest: +SKIP
        >>> result.status, result.smooth.length, result.certificate.ok  # doctest: +SKIP
    """
    if isinstance(config, Config):
        cfg = config.with_overrides(overrides)
    elif isinstance(config, Mapping):
        cfg = Config.from_dict(config).with_overrides(overrides)
    else:
        cfg = load_config(config, overrides)
    return run_plan(
        input_path, cfg, start=_as_endpoint(start), goal=_as_endpoint(goal), outdir=outdir, force=force
    ).result


def _as_endpoint(value: Pose | Endpoint | tuple[float, ...] | None) -> Pose | Endpoint | None:
    if value is None or isinstance(value, (Pose, Endpoint)):
        return value
    values = tuple(float(v) for v in value)
    if len(values) not in (2, 3):
        raise RunError(Status.INVALID_INPUT, f"a start / goal tuple is (x, y) or (x, y, yaw), got {value!r}")
    return Pose(values[0], values[1], values[2] if len(values) == 3 else None)
