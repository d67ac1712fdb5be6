"""From logs, maps and clouds to what hexgrid rasterises: an occupancy raster or 2-D obstacle points.

Entry points for the CLI:

- :func:`load_map` — any input (map_server yaml, .hexmap, .pcd/.ply, or a log) -> :class:`MapData`;
- :func:`build_map_from_log` — a log -> MapData from its OccupancyGrid, PointCloud2 or LaserScan
  topic (in that order of preference when no topic is named);
- :func:`vehicle_pose` — the vehicle pose ``map -> base_link`` at a time (default: the latest);
- :func:`last_goal` — the last ``/goal_pose`` (PoseStamped), or None.

Frames: points are accumulated in the ``map`` frame; a log with no ``map`` frame in its TF (e.g. a
drive recorded without localisation, only ``odom -> base_link``) falls back to ``odom``; a log
with neither uses the root of the first sensor frame's TF tree (the sensor frame itself when the
log has no TF; every message must then share it). MapData records the frame used.

Clouds (PointCloud2, .pcd/.ply): each cloud is transformed at its header stamp (the log time when
the stamp is zero) into the map frame
and accumulated into voxels (:class:`~pipeline.voxels.VoxelAccumulator`, bounded by the map, not
the log). Then the ground is removed: a RANSAC plane (:mod:`pipeline.plane_fit`) fitted to the
lowest points, required to be within ``ground_max_tilt_deg`` of horizontal; points whose height
above that plane lies in ``height_band_m`` (default 0.2..2.0 m) are obstacles. If no plane fits,
the ground height is the ``ground_percentile`` of z. Optional statistical outlier removal (open3d).
Scans (LaserScan) are planar already: no ground removal, every valid return is an obstacle.
The output obstacle points are deduplicated on a 2-D grid of ``voxel_m``.
"""

from __future__ import annotations

import bisect
import collections
import itertools
import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hexgrid import CellState, HexGrid, OccupancyRaster

from .errors import EmptyCloud, InputNotFound, NoFreeCell, NoMapData, TopicNotFound, TransformNotFound, UnsupportedInput
from .maps import CLOUD_SUFFIXES, read_cloud, read_hexmap, read_map_yaml
from .messages import (
    StampedPose2D,
    decode_laserscan,
    decode_occupancygrid,
    decode_odometry,
    decode_pose_stamped,
    pointcloud2_xyz,
    stamp_ns,
)
from .plane_fit import fit_plane_ransac
from .sources import LOG_SUFFIXES, LogReader, is_log_path
from .tf import DEFAULT_TOLERANCE_NS, TransformBuffer, read_transforms
from .voxels import VoxelAccumulator


@dataclass(frozen=True)
class CloudConfig:
    """How clouds and scans become obstacle points (lengths in metres)."""

    voxel_m: float = 0.05
    height_band_m: tuple[float, float] = (0.2, 2.0)
    remove_ground: bool = True
    ransac_distance_m: float = 0.08
    ransac_iterations: int = 500
    ransac_max_points: int = 50_000
    ground_max_tilt_deg: float = 15.0
    ground_candidate_fraction: float = 0.5
    ground_percentile: float = 5.0
    outlier_neighbours: int = 0  # 0 disables statistical outlier removal
    outlier_std_ratio: float = 2.0
    tf_tolerance_ns: int = DEFAULT_TOLERANCE_NS

    def __post_init__(self) -> None:
        lo, hi = self.height_band_m
        if not (self.voxel_m > 0 and lo < hi):
            raise ValueError(f"need voxel_m > 0 and height band low < high, got {self.voxel_m}, {self.height_band_m}")


@dataclass(frozen=True)
class MapData:
    """One map, as exactly one of: an occupancy ``raster``, obstacle ``points`` (N, 2) in metres,
    or a ready ``grid`` (a .hexmap). ``bounds`` = (xmin, ymin, xmax, ymax) of the map in
    ``frame_id``; ``stamp_ns`` is the time the map refers to (None for files)."""

    raster: OccupancyRaster | None
    points: np.ndarray | None
    bounds: tuple[float, float, float, float]
    frame_id: str
    stamp_ns: int | None
    source: str
    grid: HexGrid | None = None
    stats: dict[str, float] = field(default_factory=dict)


def _raster_bounds(r: OccupancyRaster) -> tuple[float, float, float, float]:
    c = r.corners_world()
    return float(c[:, 0].min()), float(c[:, 1].min()), float(c[:, 0].max()), float(c[:, 1].max())


def _points_bounds(p: np.ndarray) -> tuple[float, float, float, float]:
    lo, hi = p.min(axis=0), p.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def _raster_map(r: OccupancyRaster, source: str, frame_id: str, stamp: int | None) -> MapData:
    if not np.any(r.states == CellState.FREE):
        raise NoFreeCell(source, r.shape)
    return MapData(r, None, _raster_bounds(r), frame_id, stamp, source)


# --------------------------------------------------------------------------- clouds -> obstacles


def ground_height(points: np.ndarray, cfg: CloudConfig) -> tuple[np.ndarray, str]:
    """Height of each point above the ground (N,), and how the ground was found ("ransac" or
    "percentile"). Ground = RANSAC plane over the lowest ``ground_candidate_fraction`` of points,
    accepted when its normal is within ``ground_max_tilt_deg`` of +z."""
    z = points[:, 2]
    if len(points) >= 3:
        cut = np.quantile(z, cfg.ground_candidate_fraction)
        low = points[z <= cut]
        if len(low) > cfg.ransac_max_points:  # a plane needs no more; a fixed seed keeps it reproducible
            low = low[np.random.default_rng(0).choice(len(low), cfg.ransac_max_points, replace=False)]
        # a fixed seed makes the plane, hence the map, reproducible run to run
        fit = fit_plane_ransac(low, cfg.ransac_distance_m, cfg.ransac_iterations, seed=0)
        if fit is not None and len(fit[1]) >= 3:
            a, b, c, d = (float(v) for v in fit[0])
            if c < 0:
                a, b, c, d = -a, -b, -c, -d
            if math.degrees(math.acos(min(1.0, c))) <= cfg.ground_max_tilt_deg:
                return points @ np.array([a, b, c]) + d, "ransac"
    return z - np.percentile(z, cfg.ground_percentile), "percentile"


def obstacles_from_cloud(points: np.ndarray, cfg: CloudConfig, *, planar: bool = False) -> tuple[np.ndarray, dict]:
    """(N, 3) points in the map frame -> (M, 2) obstacle points (deduplicated on a voxel_m grid)
    and stats. ``planar`` (laser scans) skips ground removal and the height band."""
    stats: dict[str, float] = {"points_3d": float(len(points))}
    p = points
    if not planar and cfg.remove_ground:
        h, how = ground_height(p, cfg)
        lo, hi = cfg.height_band_m
        p = p[(h >= lo) & (h <= hi)]
        stats["ground_ransac"] = float(how == "ransac")
    if cfg.outlier_neighbours > 0 and len(p) > cfg.outlier_neighbours:
        import open3d as o3d

        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
        _, keep = pc.remove_statistical_outlier(cfg.outlier_neighbours, cfg.outlier_std_ratio)
        p = p[np.asarray(keep, dtype=np.int64)]
    if len(p) == 0:
        return np.empty((0, 2)), stats
    # 2-D dedupe: one point per voxel_m column (the mean of the column's points); 1-D keys and
    # bincount, since np.unique(axis=0) and np.add.at are several times slower
    cells = np.floor(p[:, :2] / cfg.voxel_m).astype(np.int64)
    cells -= cells.min(axis=0)
    keys = cells[:, 0] * (int(cells[:, 1].max()) + 1) + cells[:, 1]
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    xy = np.stack([np.bincount(inverse, p[:, 0]), np.bincount(inverse, p[:, 1])], axis=1) / counts[:, None]
    stats["obstacle_points"] = float(len(xy))
    return xy, stats


def _points_map(points3: np.ndarray, cfg: CloudConfig, source: str, frame: str, stamp: int | None,
                planar: bool) -> MapData:
    if len(points3) == 0:
        raise EmptyCloud(source, "no finite points in any cloud or scan")
    xy, stats = obstacles_from_cloud(points3, cfg, planar=planar)
    if len(xy) == 0:
        lo, hi = cfg.height_band_m
        raise EmptyCloud(source, f"no point within the obstacle height band {lo}..{hi} m above the ground")
    # The map's extent is everything observed (ground included), not only the obstacles.
    b = _points_bounds(points3[:, :2])
    return MapData(None, xy, b, frame, stamp, source, stats=stats)


# --------------------------------------------------------------------------- logs


def _map_frame(buf: TransformBuffer, requested: str | None) -> str | None:
    if requested is not None:
        return requested
    for f in ("map", "odom"):
        if buf.has_frame(f):
            return f
    return None


def _at_times(messages: Iterable, times_ns: Sequence[int | None], take: Callable[[object], None],
              snapshot: Callable[[int | None], MapData]) -> Iterator[MapData]:
    """Hand every message (in log-time order) to ``take`` and yield ``snapshot(t)`` for each of
    ``times_ns`` (ascending; None = the end of the log) once every message logged at or before t
    has been taken: the map as it stood at t, from one pass."""
    pending = collections.deque(times_ns)
    for m in messages:
        while pending and pending[0] is not None and m.log_time_ns > pending[0]:
            yield snapshot(pending.popleft())
        if not pending:
            return
        take(m)
    while pending:
        yield snapshot(pending.popleft())


def _accumulate(log: LogReader, topic: str, kind: str, buf: TransformBuffer, frame: str | None,
                cfg: CloudConfig, times_ns: Sequence[int | None], source: str) -> Iterator[MapData]:
    """Second pass: every cloud/scan on ``topic`` into voxels in ``frame``; yields the map as it
    stood at each of ``times_ns`` (ascending; None = the end of the log) from the one pass."""
    acc = VoxelAccumulator(cfg.voxel_m)
    last_stamp = None

    def take(m) -> None:
        nonlocal frame, last_stamp
        header = m.msg.header
        t = stamp_ns(header) or m.log_time_ns  # some drivers leave the stamp zero: use the log time
        sensor = str(header.frame_id).lstrip("/")
        if frame is None:  # no map/odom frame: the root of the sensor's TF tree (or the sensor frame)
            frame = buf.root(sensor)
        if sensor == frame:
            matrix = None
        elif buf.has_frame(sensor) or buf.has_frame(frame):
            matrix = buf.lookup(frame, sensor, t)
        else:
            raise TransformNotFound(frame, sensor, t, "the log has no transform for this frame")
        if kind == "pointcloud":
            x, y, z = pointcloud2_xyz(m.msg)
            acc.add_xyz(x, y, z, matrix)
        else:
            acc.add_points(decode_laserscan(m.msg), matrix)
        last_stamp = t if last_stamp is None else max(last_stamp, t)

    def snapshot(_t: int | None) -> MapData:
        md = _points_map(acc.points(), cfg, source, frame or "", last_stamp, planar=(kind == "scan"))
        md.stats.update(points_in=float(acc.points_in), voxels=float(len(acc)), voxel_bytes=float(acc.nbytes))
        return md

    yield from _at_times(log.messages([topic]), times_ns, take, snapshot)


def _grids(log: LogReader, topic: str, times_ns: Sequence[int | None], source: str) -> Iterator[MapData]:
    """The last OccupancyGrid on ``topic`` with log time <= each of ``times_ns`` (None: the last)."""
    chosen = None

    def take(m) -> None:
        nonlocal chosen
        chosen = m

    def snapshot(t: int | None) -> MapData:
        if chosen is None:
            raise TopicNotFound(topic, [(i.topic, i.msgtype) for i in log.topics()],
                                kind=f"OccupancyGrid before t={t} ns")
        r = decode_occupancygrid(chosen.msg)
        return _raster_map(r, source, str(chosen.msg.header.frame_id).lstrip("/"), stamp_ns(chosen.msg.header))

    yield from _at_times(log.messages([topic]), times_ns, take, snapshot)


def map_snapshots(
    path: str | Path,
    times_ns: Sequence[int | None],
    *,
    map_topic: str | None = None,
    cloud_topic: str | None = None,
    scan_topic: str | None = None,
    frame: str | None = None,
    config: CloudConfig | None = None,
) -> Iterator[MapData]:
    """The map of a log as it stood at each of ``times_ns`` (ascending log times in ns; None = the
    whole log), from ONE pass over it: the OccupancyGrid valid at that time, else the PointCloud2
    clouds, else the LaserScans logged up to that time, accumulated in the map frame (module doc).
    Each snapshot equals ``build_map_from_log(at_time_ns=t)``; replay uses this so that a log with
    n map updates is read once, not n times.

    Naming a topic selects that source. Raises (when the snapshot that needs it is taken)
    TopicNotFound / AmbiguousTopic, NoMapData, TransformNotFound, EmptyCloud, NoFreeCell,
    CorruptLog, MessageFormatError; ValueError for unsorted times or several named topics.
    """
    if any(a is None or (b is not None and b < a) for a, b in itertools.pairwise(times_ns)):
        raise ValueError("times_ns must be ascending, with None (the end of the log) only last")
    cfg = config or CloudConfig()
    named = [t for t in (map_topic, cloud_topic, scan_topic) if t is not None]
    if len(named) > 1:
        raise ValueError("name at most one of map_topic, cloud_topic, scan_topic")
    with LogReader(path) as log:
        if map_topic is not None or (not named and log.find_topics("map")):
            topic = log.find_topic("map", map_topic)
            yield from _grids(log, topic, times_ns, f"{path}:{topic}")
            return
        if cloud_topic is not None or (not named and log.find_topics("pointcloud")):
            kind, topic = "pointcloud", log.find_topic("pointcloud", cloud_topic)
        elif scan_topic is not None or log.find_topics("scan"):
            kind, topic = "scan", log.find_topic("scan", scan_topic)
        else:
            raise NoMapData(path, [(t.topic, t.msgtype) for t in log.topics()])
        buf = read_transforms(log, cfg.tf_tolerance_ns)
        yield from _accumulate(log, topic, kind, buf, _map_frame(buf, frame), cfg, times_ns, f"{path}:{topic}")


def build_map_from_log(path: str | Path, *, at_time_ns: int | None = None, **options) -> MapData:
    """A map from a log: the OccupancyGrid at ``at_time_ns`` (default the latest), else the
    PointCloud2 clouds, else the LaserScans logged up to ``at_time_ns`` (default all), accumulated
    in the map frame (module doc). ``options``: ``map_topic``, ``cloud_topic``, ``scan_topic``,
    ``frame``, ``config`` as for :func:`map_snapshots`, whose single snapshot this is.

    Naming a topic selects that source. Raises TopicNotFound / AmbiguousTopic, NoMapData,
    TransformNotFound, EmptyCloud, NoFreeCell, CorruptLog, MessageFormatError.
    """
    snapshots = map_snapshots(path, [at_time_ns], **options)
    try:
        return next(snapshots)
    finally:
        snapshots.close()


def load_map(path: str | Path, *, config: CloudConfig | None = None, **log_options) -> MapData:
    """Any map input -> MapData: map_server ``.yaml`` (raster), ``.hexmap`` (grid), ``.pcd``/``.ply``
    (obstacle points; frame "cloud"), or a log (``log_options`` go to :func:`build_map_from_log`).

    Raises InputNotFound, UnsupportedInput, MapFormatError, EmptyCloud, NoFreeCell, and the log
    errors of build_map_from_log.
    """
    p = Path(path)
    cfg = config or CloudConfig()
    suffix = p.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return _raster_map(read_map_yaml(p), str(p), "map", None)
    if suffix == ".hexmap":
        g = read_hexmap(p)
        if not np.any(g.states == CellState.FREE):
            raise NoFreeCell(str(p), g.shape)
        corners = g.layout.corners(g.cells())
        b = (float(corners[..., 0].min()), float(corners[..., 1].min()),
             float(corners[..., 0].max()), float(corners[..., 1].max()))
        return MapData(None, None, b, "map", None, str(p), grid=g)
    if suffix in CLOUD_SUFFIXES:
        return _points_map(read_cloud(p), cfg, str(p), "cloud", None, planar=False)
    if suffix in LOG_SUFFIXES or is_log_path(p):
        return build_map_from_log(p, config=cfg, **log_options)
    if not p.exists():
        raise InputNotFound(p)
    raise UnsupportedInput(p, "expected a map .yaml, .hexmap, .pcd/.ply, or a log (.mcap, .db3, .bag, rosbag2 dir)")


# --------------------------------------------------------------------------- poses


def pose_lookup(
    log: LogReader,
    *,
    base_frame: str = "base_link",
    frame: str | None = None,
    tolerance_ns: int = DEFAULT_TOLERANCE_NS,
) -> Callable[[int | None], StampedPose2D]:
    """Read an open log's TF (or, without TF for ``base_frame``, its Odometry) once; returns
    ``pose_at(time_ns)``: the pose of ``base_frame`` in the map frame (``map``, else ``odom``; or
    ``frame``) at ``time_ns`` (None: the latest time every dynamic transform of the chain covers;
    Odometry: the last message at or before it). ``pose_at`` raises TransformNotFound when there
    is no pose for that time."""
    buf = read_transforms(log, tolerance_ns)
    target = _map_frame(buf, frame)
    if target is not None and buf.has_frame(base_frame):

        def from_tf(time_ns: int | None) -> StampedPose2D:
            t = time_ns if time_ns is not None else buf.latest_time_ns(target, base_frame)
            x, y, yaw = buf.pose_2d(target, base_frame, t)
            return StampedPose2D(x, y, yaw, target, int(t))

        return from_tf
    odometry = [(m.log_time_ns, m.msg) for m in log.messages([log.find_topic("odometry")])] if log.find_topics("odometry") else []
    times = [t for t, _ in odometry]

    def from_odometry(time_ns: int | None) -> StampedPose2D:
        k = len(odometry) if time_ns is None else bisect.bisect_right(times, time_ns)
        if k == 0:
            raise TransformNotFound(frame or "map", base_frame, time_ns,
                                    f"no TF for {base_frame!r} and no Odometry messages in the log"
                                    + ("" if not odometry else " at or before that time"))
        return decode_odometry(odometry[k - 1][1])

    return from_odometry


def vehicle_pose(
    path: str | Path,
    time_ns: int | None = None,
    *,
    base_frame: str = "base_link",
    frame: str | None = None,
    tolerance_ns: int = DEFAULT_TOLERANCE_NS,
) -> StampedPose2D:
    """The pose of ``base_frame`` in the map frame (``map``, else ``odom``; or ``frame``) at
    ``time_ns`` (default: the latest time every dynamic transform of the chain covers).

    Without TF for ``base_frame``, the Odometry topic's pose at or before ``time_ns`` (default the
    last) is used. Raises TransformNotFound when neither gives a pose.
    """
    with LogReader(path) as log:
        return pose_lookup(log, base_frame=base_frame, frame=frame, tolerance_ns=tolerance_ns)(time_ns)


def last_goal(path: str | Path, topic: str | None = None) -> StampedPose2D | None:
    """The last PoseStamped on ``topic`` (default ``/goal_pose``, None when the log has none).
    A named topic that does not exist raises TopicNotFound."""
    with LogReader(path) as log:
        if topic is None:
            if not any(t.topic == "/goal_pose" and t.count > 0 for t in log.find_topics("pose")):
                return None
            topic = "/goal_pose"
        else:
            topic = log.find_topic("pose", topic)
        last = None
        for m in log.messages([topic]):
            last = m
        return None if last is None else decode_pose_stamped(last.msg)
