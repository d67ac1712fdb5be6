"""The rerun review recording (.rrd) — the only hexpath module that imports rerun (0.41.x).

Entity tree (it mirrors the data flow):

* ``world/map`` — the obstacle map as points (occupied raster cells or obstacle points);
* ``world/hex/occupancy``, ``world/hex/inflated`` — the hex grid before / after inflation: one
  closed outline per cell (LineStrips2D) and a disc of radius r_c as fill (Points2D), both in the
  paper's Table I colours (free light grey, occupied dark grey, unknown mid grey);
* ``world/plan/search`` — cells the search touched (open green, closed pink, dead yellow, start
  red, target blue; Fig. 3), ``world/plan/search/parents`` the parent -> child arrows;
* ``world/plan/grid_path`` — the cell-centre polyline; ``world/plan/smooth_path`` — the smooth
  path, one segment per sample interval, coloured by |kappa| / kappa_max (green -> red);
* ``world/plan/start``, ``world/plan/goal`` — arrows at the poses;
* ``plots/curvature`` — kappa(s) on the ``s`` timeline (a duration timeline whose "seconds" are
  metres of arc length).

One plan: everything is static (logged once). Replay: each plan is logged at its ``log_time``
timestamp (and kappa(s) on both timelines). The blueprint is a 2D map view beside a curvature plot.
:class:`NullRerunOutput` is the do-nothing stand-in when rerun output is off.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from hexgrid import HexGrid, OccupancyRaster
from planner.results import PlanResult, TraceState

from .atomic import CloseOrAbort, atomic_path, discard
from .hexdraw import class_colour, curvature_colours, endpoint_pose, grid_classes, raster_points, trace_classes

__all__ = [
    "NullRerunOutput",
    "RerunOutput",
    "blueprint",
    "log_curvature",
    "log_endpoints",
    "log_grid_path",
    "log_hex_grid",
    "log_map",
    "log_search",
    "log_smooth_path",
    "open_rerun_output",
]

LOG_TIMELINE = "log_time"
S_TIMELINE = "s"
_MAP_COLOUR = (30, 30, 30)
_PARENT_COLOUR = (90, 90, 90)
_GRID_PATH_COLOUR = (0, 0, 0)


def _colours(codes: np.ndarray) -> np.ndarray:
    """RGB (N, 3) uint8 of class codes (N,)."""
    if len(codes) == 0:
        return np.zeros((0, 3), dtype=np.uint8)
    palette = np.array([class_colour(c) for c in range(int(codes.max()) + 1)], dtype=np.uint8)
    return palette[codes]


def blueprint() -> rrb.Blueprint:
    """The default layout: the 2D map (``world``) beside the curvature plot (``plots``)."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="world", name="map"),
            rrb.TimeSeriesView(origin="plots", name="curvature"),
            column_shares=[3, 1],
        ),
        collapse_panels=True,
    )


def log_map(rec: rr.RecordingStream, *, raster: OccupancyRaster | None = None,
            points: np.ndarray | None = None, static: bool = True) -> None:
    """``world/map``: occupied raster cells (centres) and/or obstacle points (N, 2) in metres."""
    parts = []
    radius = 0.05  # obstacle points: 5 cm dots
    if raster is not None:
        parts.append(raster_points(raster))
        radius = 0.5 * raster.resolution_m
    if points is not None:
        parts.append(np.asarray(points, dtype=float).reshape(-1, 2))
    if not parts:
        return
    pts = np.concatenate(parts)
    rec.log("world/map", rr.Points2D(pts, radii=radius, colors=_MAP_COLOUR, draw_order=1.0), static=static)


def _log_cells(rec: rr.RecordingStream, entity: str, grid: HexGrid, cells: np.ndarray,
               codes: np.ndarray, draw_order: float, static: bool) -> None:
    colours = _colours(codes)
    corners = grid.layout.corners(cells) if len(cells) else np.zeros((0, 6, 2))
    outlines = np.concatenate([corners, corners[:, :1]], axis=1)  # closed hexagons (N, 7, 2)
    rec.log(
        entity,
        # one (N, 7, 2) array: rerun converts it in one go (a list of N arrays is ~40x slower)
        rr.LineStrips2D(outlines, colors=colours, radii=0.03 * grid.layout.r_c, draw_order=draw_order),
        rr.Points2D(grid.layout.cell_to_world(cells) if len(cells) else np.zeros((0, 2)),
                    radii=grid.layout.r_c, colors=colours, class_ids=codes, draw_order=draw_order - 0.5),
        static=static,
    )


def log_hex_grid(rec: rr.RecordingStream, entity: str, grid: HexGrid, *, static: bool = True) -> None:
    """``world/hex/occupancy`` or ``world/hex/inflated``: every map cell (OUTSIDE left out)."""
    cells, codes = grid_classes(grid)
    _log_cells(rec, entity, grid, cells, codes, 2.0, static)


def log_search(rec: rr.RecordingStream, result: PlanResult, *, static: bool = True) -> None:
    """``world/plan/search`` (cells the search touched) and ``world/plan/search/parents``."""
    trace = result.search.trace if result.search is not None else None
    if trace is None:
        return
    grid = result.grid
    cells, codes = trace_classes(grid, trace)
    touched = (codes != TraceState.FREE) & (codes != TraceState.OCCUPIED)
    _log_cells(rec, "world/plan/search", grid, cells[touched], codes[touched], 4.0, static)
    arrows = np.asarray(trace.arrows).reshape(-1, 2, 2)
    if len(arrows):
        a = grid.layout.cell_to_world(arrows[:, 0])
        b = grid.layout.cell_to_world(arrows[:, 1])
        rec.log("world/plan/search/parents",
                rr.Arrows2D(origins=a, vectors=0.8 * (b - a), colors=_PARENT_COLOUR,
                            radii=0.04 * grid.layout.r_c, draw_order=5.0),
                static=static)


def log_grid_path(rec: rr.RecordingStream, result: PlanResult, *, static: bool = True) -> None:
    """``world/plan/grid_path``: the cell centres of the grid path as one strip."""
    path = result.search.path if result.search is not None else None
    if path is None or len(path.cells) == 0:
        rec.log("world/plan/grid_path", rr.Clear(recursive=False), static=static)
        return
    centres = result.grid.layout.cell_to_world(path.cells)
    rec.log("world/plan/grid_path",
            rr.LineStrips2D([centres], colors=_GRID_PATH_COLOUR, radii=0.08 * result.grid.layout.r_c,
                            draw_order=6.0),
            static=static)


def log_smooth_path(rec: rr.RecordingStream, result: PlanResult, *, static: bool = True) -> None:
    """``world/plan/smooth_path``: one segment per sample interval, coloured by |kappa|/kappa_max."""
    sp = result.smooth
    if sp is None or len(sp.s) < 2:
        rec.log("world/plan/smooth_path", rr.Clear(recursive=False), static=static)
        return
    xy = np.column_stack([sp.x, sp.y])
    segments = np.stack([xy[:-1], xy[1:]], axis=1)
    kappa_mid = 0.5 * (np.asarray(sp.kappa[:-1]) + np.asarray(sp.kappa[1:]))
    colours = curvature_colours(kappa_mid, 1.0 / result.r_min)
    rec.log("world/plan/smooth_path",
            rr.LineStrips2D(segments, colors=colours, radii=0.1 * result.grid.layout.r_c,
                            draw_order=7.0),
            static=static)


def log_endpoints(rec: rr.RecordingStream, result: PlanResult, *, static: bool = True) -> None:
    """``world/plan/start`` and ``world/plan/goal``: an arrow along the pose's yaw (or the
    direction constraint; a dot when neither is known)."""
    layout = result.grid.layout
    for name, ep, state in (("start", result.start, TraceState.START), ("goal", result.goal, TraceState.TARGET)):
        if ep is None:
            continue
        xy, yaw = endpoint_pose(layout, ep)
        colour = class_colour(state)
        if yaw is None:
            rec.log(f"world/plan/{name}", rr.Points2D([xy], radii=0.4 * layout.r_c, colors=colour,
                                                      labels=name, draw_order=8.0), static=static)
        else:
            vec = 2.0 * layout.r_c * np.array([np.cos(yaw), np.sin(yaw)])
            rec.log(f"world/plan/{name}",
                    rr.Arrows2D(origins=[xy], vectors=[vec], colors=colour, radii=0.15 * layout.r_c,
                                labels=name, draw_order=8.0),
                    static=static)


def log_curvature(rec: rr.RecordingStream, result: PlanResult, log_time_ns: int | None = None) -> None:
    """``plots/curvature``: kappa(s) as a time series on the ``s`` timeline (also stamped with the
    plan's ``log_time`` in replay)."""
    sp = result.smooth
    if sp is None or len(sp.s) == 0:
        return
    s = np.asarray(sp.s, dtype=float)
    indexes = [rr.TimeColumn(S_TIMELINE, duration=s)]
    if log_time_ns is not None:
        indexes.append(rr.TimeColumn(LOG_TIMELINE, timestamp=np.full(len(s), int(log_time_ns)).astype("datetime64[ns]")))
    rec.send_columns("plots/curvature", indexes=indexes,
                     columns=rr.Scalars.columns(scalars=np.asarray(sp.kappa, dtype=float)))


class RerunOutput(CloseOrAbort):
    """A rerun recording of one plan or of a replay, saved atomically to ``path`` on :meth:`close`.

    Args:
        path: the .rrd file (None: only stream to a viewer).
        force: replace an existing file.
        spawn: also start a local viewer and stream to it (never in tests or headless runs).
        connect: also stream to a running viewer at this gRPC URL (``rerun+http://host:port/proxy``).
        recording_id: fixed id (reproducible files); random when None.

    Raises:
        OutputExists: ``path`` exists and ``force`` is False.
    """

    def __init__(self, path: str | os.PathLike[str] | None, *, force: bool = False, spawn: bool = False,
                 connect: str | None = None, recording_id: str | None = None) -> None:
        self.path = None if path is None else Path(path)
        self._atomic = None if self.path is None else atomic_path(self.path, force=force)
        tmp = None if self._atomic is None else self._atomic.__enter__()
        self.rec = rr.RecordingStream("hexpath", recording_id=recording_id)
        try:
            sinks: list = []
            if tmp is not None:
                sinks.append(rr.FileSink(str(tmp)))
            if spawn:
                self.rec.spawn(connect=False)
            if spawn or connect:
                sinks.append(rr.GrpcSink(connect) if connect else rr.GrpcSink())
            self.rec.set_sinks(*sinks, default_blueprint=blueprint())
        except BaseException as exc:
            if self._atomic is not None:
                self._atomic.__exit__(type(exc), exc, exc.__traceback__)
            raise
        self._static_done = False
        self._closed = False

    def add_plan(self, result: PlanResult, log_time_ns: int | None = None, *,
                 occupancy: HexGrid | None = None, raster: OccupancyRaster | None = None,
                 points: np.ndarray | None = None) -> None:
        """Log a plan; static when ``log_time_ns`` is None, else at that ``log_time``.

        ``occupancy`` (the hex grid before inflation), ``raster`` and ``points`` (the map) are
        optional; ``result.grid`` is the inflated planning grid.
        """
        static = log_time_ns is None
        if not static:
            self.rec.set_time(LOG_TIMELINE, timestamp=np.datetime64(int(log_time_ns), "ns"))
        log_map(self.rec, raster=raster, points=points, static=static)
        if occupancy is not None:
            log_hex_grid(self.rec, "world/hex/occupancy", occupancy, static=static)
        log_hex_grid(self.rec, "world/hex/inflated", result.grid, static=static)
        log_search(self.rec, result, static=static)
        log_grid_path(self.rec, result, static=static)
        log_smooth_path(self.rec, result, static=static)
        log_endpoints(self.rec, result, static=static)
        log_curvature(self.rec, result, log_time_ns)

    def close(self) -> None:
        """Finish the recording and publish the .rrd. Disconnecting flushes every sink; a viewer
        that cannot be reached delays this by rerun's connect timeout but never loses the file."""
        if self._closed:
            return
        self._closed = True
        try:
            self.rec.disconnect()  # drops the sinks: the file sink writes its footer and closes
        except BaseException as exc:
            if self._atomic is not None:
                self._atomic.__exit__(type(exc), exc, exc.__traceback__)
            raise
        if self._atomic is not None:
            self._atomic.__exit__(None, None, None)

    def abort(self) -> None:
        """Stop logging and discard the file."""
        if self._closed:
            return
        self._closed = True
        self.rec.disconnect()
        if self._atomic is not None:
            discard(self._atomic)


class NullRerunOutput:
    """The stand-in when rerun output is off: same methods, does nothing."""

    path = None

    def add_plan(self, result: PlanResult, log_time_ns: int | None = None, **_: object) -> None:
        pass

    def close(self) -> None:
        pass

    def abort(self) -> None:
        pass

    def __enter__(self) -> "NullRerunOutput":
        return self

    def __exit__(self, *exc: object) -> None:
        pass


def open_rerun_output(path: str | os.PathLike[str] | None, *, enabled: bool = True, force: bool = False,
                      spawn: bool = False, connect: str | None = None,
                      recording_id: str | None = None) -> RerunOutput | NullRerunOutput:
    """A :class:`RerunOutput`, or a :class:`NullRerunOutput` when disabled or with nowhere to go."""
    if not enabled or (path is None and not spawn and not connect):
        return NullRerunOutput()
    return RerunOutput(path, force=force, spawn=spawn, connect=connect, recording_id=recording_id)
