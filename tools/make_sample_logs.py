"""Synthesise hexpath's sample logs: a car with a spinning lidar driving through 3-D scenes.

Every scene is a list of boxes (open3d TriangleMesh boxes on a ground slab); a 16-beam x 1024-column
lidar (VLP-16-like, +-15 deg, 10 Hz, of which every 5th sweep is recorded) is simulated with
``open3d.t.geometry.RaycastingScene`` plus seeded range noise. Each log carries ``/tf``
(map -> odom -> base_link, moving, with a slowly drifting map -> odom correction), ``/tf_static``
(base_link -> lidar), ``/odom`` and ``/goal_pose`` (two goals: a provisional one at the start,
the final one later), and either point clouds on ``/points`` (lidar frame) or a SLAM-style
``/map`` OccupancyGrid that grows as the lidar sees more.

Deterministic: fixed seeds, fixed timestamps, no wall clock; regenerating gives identical bytes.

    python -m tools.make_sample_logs [-o sample_logs] [NAME ...]
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

#: Log start time: 2025-06-15T15:06:40Z, fixed.
T0_NS = 1_750_000_000 * 10**9
TF_PERIOD_NS = 50_000_000  # /tf and /odom at 20 Hz
SWEEP_PERIOD_NS = 100_000_000  # the lidar spins at 10 Hz ...
RECORD_EVERY = 5  # ... and every 5th sweep is recorded (2 Hz) to keep the files small
LIDAR_MOUNT = (0.5, 0.0, 1.8)  # base_link -> lidar translation (m), level
BEAMS_DEG = np.linspace(-15.0, 15.0, 16)
COLUMNS = 1024
RANGE_M = (0.5, 60.0)
RANGE_NOISE_M = 0.015
SLAM_RESOLUTION_M = 0.2


# --------------------------------------------------------------------------------------------
# scenes


@dataclass(frozen=True)
class Box:
    """An axis-aligned-in-yaw box: centre (cx, cy), footprint sx x sy (m), z from z0 to z0 + sz."""

    cx: float
    cy: float
    sx: float
    sy: float
    sz: float
    z0: float = 0.0
    yaw: float = 0.0

    def footprint(self) -> np.ndarray:
        """Corners (4, 2) in the map frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = self.sx / 2, self.sy / 2
        local = np.array([(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)])
        return local @ np.array([[c, s], [-s, c]]) + (self.cx, self.cy)


@dataclass(frozen=True)
class Segment:
    """A piece of a drive: ``length`` metres with curvature ``kappa`` (1/m, left positive)."""

    length: float
    kappa: float = 0.0


@dataclass(frozen=True)
class Scene:
    """A sample: the boxes, the ground extent, the drive (start pose + segments at ``speed``), a
    provisional goal published first, and a reference route from the final pose that a car with
    r_min 5 m can drive; the final goal is the route's end (so the tests can check the scene leaves
    room for it)."""

    name: str
    boxes: tuple[Box, ...]
    extent: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax of the ground
    start: tuple[float, float, float]
    drive: tuple[Segment, ...]
    speed: float
    provisional_goal: tuple[float, float, float]
    route: tuple[Segment, ...]
    seed: int
    occupancy_map: bool = False

    @property
    def duration_ns(self) -> int:
        """The drive's duration rounded up to whole /tf periods (so the last /tf is the final pose)."""
        drive_ns = sum(s.length for s in self.drive) / self.speed * 1e9
        return int(math.ceil(round(drive_ns) / TF_PERIOD_NS)) * TF_PERIOD_NS

    @property
    def final_pose(self) -> tuple[float, float, float]:
        return tuple(float(v) for v in integrate(self.start, self.drive, np.array([sum(s.length for s in self.drive)]))[0])

    @property
    def goal(self) -> tuple[float, float, float]:
        end = integrate(self.final_pose, self.route, np.array([sum(s.length for s in self.route)]))[0]
        return (round(float(end[0]), 3), round(float(end[1]), 3), float(end[2]))


def _fence(x0: float, y0: float, x1: float, y1: float, height: float, gaps: Sequence[tuple[str, float, float]] = ()) -> list[Box]:
    """A closed rectangular fence 0.2 m thick; ``gaps`` ("n"|"s"|"e"|"w", from, to) leave openings."""
    t = 0.2
    sides = {
        "s": (x0, x1, y0, True),
        "n": (x0, x1, y1, True),
        "w": (y0, y1, x0, False),
        "e": (y0, y1, x1, False),
    }
    boxes = []
    for side, (a0, a1, at, along_x) in sides.items():
        cuts = sorted((g0, g1) for s, g0, g1 in gaps if s == side)
        spans, cursor = [], a0
        for g0, g1 in cuts:
            spans.append((cursor, g0))
            cursor = g1
        spans.append((cursor, a1))
        for b0, b1 in spans:
            if b1 - b0 <= 0:
                continue
            mid, size = (b0 + b1) / 2, b1 - b0
            boxes.append(Box(mid, at, size, t, height) if along_x else Box(at, mid, t, size, height))
    return boxes


def _car(cx: float, cy: float, yaw: float) -> list[Box]:
    """A parked car: body 4.6 x 1.85 m up to 0.9 m and a cabin above it up to 1.5 m."""
    return [Box(cx, cy, 4.6, 1.85, 0.75, 0.15, yaw), Box(cx, cy, 2.6, 1.7, 0.6, 0.9, yaw)]


def parking_lot() -> Scene:
    """Rows of parked cars, kerbs in front of each row, a perimeter fence, and a boom barrier
    closing the west cross aisle. The car drives east along the south aisle; the goal is in the
    north aisle facing west, reached around the east end of the rows."""
    rng = np.random.default_rng(11)
    boxes: list[Box] = _fence(-14.0, -13.0, 58.0, 38.0, 1.2)
    pitch = 2.7
    rows = [(-9.2, 0.0, 40.0), (8.6, 0.0, 40.0), (13.4, 0.0, 40.0), (30.7, 0.0, 40.0)]
    kerbs = [(-6.75, 0.0, 40.0), (6.15, 0.0, 40.0), (15.85, 0.0, 40.0), (28.25, 0.0, 40.0)]
    for y, x0, x1 in rows:
        for k in range(int((x1 - x0) / pitch)):
            if rng.random() < 0.2:  # an empty bay
                continue
            cx = x0 + pitch * (k + 0.5) + rng.uniform(-0.15, 0.15)
            boxes += _car(cx, y + rng.uniform(-0.2, 0.2), math.pi / 2 + rng.uniform(-0.05, 0.05))
    for y, x0, x1 in kerbs:
        boxes.append(Box((x0 + x1) / 2, y, x1 - x0, 0.3, 0.15))  # 0.15 m: under the height band
    # boom barrier across the west cross aisle (x -14..0 at y = 11): two posts and a thin boom
    boxes += [Box(-13.6, 11.0, 0.3, 0.3, 1.1), Box(-0.3, 11.0, 0.3, 0.3, 1.1), Box(-6.95, 11.0, 13.6, 0.1, 0.1, 0.95)]
    return Scene(
        name="parking_lot",
        boxes=tuple(boxes),
        extent=(-20.0, -20.0, 65.0, 45.0),
        start=(-6.0, 0.0, 0.0),
        drive=(Segment(24.0),),
        speed=3.0,
        provisional_goal=(30.0, 0.0, 0.0),
        # east 24 m, left quarter turn (r 6 m), north 10 m, left quarter turn, west 28 m
        route=(Segment(24.0), Segment(6 * math.pi / 2, 1 / 6), Segment(10.0), Segment(6 * math.pi / 2, 1 / 6), Segment(30.0)),
        seed=1,
    )


def _rack(x0: float, y0: float, x1: float, y1: float, rng: np.random.Generator) -> list[Box]:
    """A pallet rack: uprights every 2.7 m along its long side, beams at three levels, random pallets."""
    along_x = (x1 - x0) >= (y1 - y0)
    length = (x1 - x0) if along_x else (y1 - y0)
    depth = (y1 - y0) if along_x else (x1 - x0)
    n_bays = max(1, int(round(length / 2.7)))
    bay = length / n_bays
    boxes = []

    def at(u: float, v: float) -> tuple[float, float]:  # (along, across) -> map
        return (x0 + u, y0 + v) if along_x else (x0 + v, y0 + u)

    for k in range(n_bays + 1):
        for v in (0.05, depth - 0.05):
            cx, cy = at(k * bay, v)
            boxes.append(Box(cx, cy, 0.1, 0.1, 4.5))
    for z in (0.1, 1.6, 3.1):
        for v in (0.05, depth - 0.05):
            cx, cy = at(length / 2, v)
            boxes.append(Box(cx, cy, *((length, 0.1) if along_x else (0.1, length)), 0.12, z))
    for k in range(n_bays):
        for z in (0.22, 1.72, 3.22):
            if rng.random() < 0.65:
                cx, cy = at((k + 0.5) * bay, depth / 2)
                w, d = bay - 0.3, depth - 0.2
                boxes.append(Box(cx, cy, *((w, d) if along_x else (d, w)), rng.uniform(0.8, 1.3), z))
    return boxes


def warehouse() -> Scene:
    """A hall with pallet stacks in a staging area, two rack blocks leaving a 9 m wide, 16 m long
    passage, and racks beyond it. The car drives east through the staging area; the goal is in
    the aisle beyond the passage, facing north."""
    rng = np.random.default_rng(12)
    boxes: list[Box] = _fence(0.0, 0.0, 64.0, 40.0, 4.0)
    for y0 in (1.0, 9.0):  # south rack block, 24..40 x 0..15.5
        boxes += _rack(24.0, y0, 40.0, y0 + 1.2, rng)
    boxes += _rack(24.0, 14.3, 40.0, 15.5, rng)
    boxes += _rack(24.0, 24.5, 40.0, 25.7, rng)  # north rack block, 24..40 x 24.5..40
    for y0 in (31.0, 38.0):
        boxes += _rack(24.0, y0, 40.0, y0 + 1.2, rng)
    boxes += _rack(52.0, 8.0, 53.2, 32.0, rng)  # a rack running north-south beyond the passage
    boxes += _rack(62.0, 4.0, 63.2, 36.0, rng)
    for cx, cy in ((4.0, 4.0), (9.0, 3.0), (14.0, 36.0), (4.0, 33.0), (19.0, 5.0)):  # staging stacks
        boxes.append(Box(cx, cy, 2.4, 2.0, float(rng.uniform(1.0, 2.5)), 0.0, float(rng.uniform(0, 0.3))))
    return Scene(
        name="warehouse",
        boxes=tuple(boxes),
        extent=(-5.0, -5.0, 70.0, 45.0),
        start=(4.0, 20.0, 0.0),
        drive=(Segment(12.0),),
        speed=1.5,
        provisional_goal=(20.0, 30.0, math.radians(100)),
        # east 24 m through the passage, left turn by 80 deg (r 6 m), 7 m on (a heading of exactly
        # 90 deg would tie between two hex directions)
        route=(Segment(24.0), Segment(6 * math.radians(80), 1 / 6), Segment(7.0)),
        seed=2,
    )


def yard() -> Scene:
    """A fenced container yard mapped by SLAM: the car drives east, turns north and stops; the map
    on /map grows every second. The goal is in the north lane facing west, reachable only
    through space the lidar has seen (unknown counts as occupied)."""
    rng = np.random.default_rng(13)
    boxes: list[Box] = _fence(0.0, 0.0, 48.0, 40.0, 2.0)
    for k in range(6):  # a row of containers 6 x 2.4 x 2.6 m, end to end with small gaps
        boxes.append(Box(7.0 + 3.2 * k, 19.0, 2.6, 6.0, 2.6, 0.0, float(rng.uniform(-0.03, 0.03))))
    for cx, cy in ((40.0, 4.0), (44.0, 30.0), (6.0, 34.0)):
        boxes.append(Box(cx, cy, 6.0, 2.4, 2.6))
    return Scene(
        name="slam_map",
        boxes=tuple(boxes),
        extent=(-5.0, -5.0, 53.0, 45.0),
        start=(4.0, 8.0, 0.0),
        drive=(Segment(18.0), Segment(8 * math.radians(70), 1 / 8), Segment(10.0)),
        speed=2.5,
        provisional_goal=(30.0, 34.0, math.radians(70)),
        # left turn by 110 deg (r 6 m) to face west, west 12 m
        route=(Segment(6 * math.radians(110), 1 / 6), Segment(12.0)),
        seed=3,
        occupancy_map=True,
    )


SCENES: dict[str, Callable[[], Scene]] = {"parking_lot": parking_lot, "warehouse": warehouse, "slam_map": yard}


# --------------------------------------------------------------------------------------------
# kinematics


def integrate(start: tuple[float, float, float], segments: Sequence[Segment], s: np.ndarray) -> np.ndarray:
    """Poses (N, 3) x, y, yaw at arc lengths ``s`` (m) along straight/arc ``segments`` from ``start``."""
    x, y, yaw = start
    out = np.empty((len(s), 3))
    s = np.asarray(s, dtype=float)
    s0 = 0.0
    done = np.zeros(len(s), dtype=bool)
    for seg in segments:
        sel = ~done & (s <= s0 + seg.length + 1e-12)
        u = s[sel] - s0
        if seg.kappa == 0.0:
            out[sel] = np.stack([x + u * math.cos(yaw), y + u * math.sin(yaw), np.full(u.shape, yaw)], axis=1)
            x, y = x + seg.length * math.cos(yaw), y + seg.length * math.sin(yaw)
        else:
            r = 1.0 / seg.kappa
            th = yaw + u * seg.kappa
            out[sel] = np.stack([x + r * (np.sin(th) - math.sin(yaw)), y - r * (np.cos(th) - math.cos(yaw)), th], axis=1)
            th1 = yaw + seg.length * seg.kappa
            x, y = x + r * (math.sin(th1) - math.sin(yaw)), y - r * (math.cos(th1) - math.cos(yaw))
            yaw = th1
        done |= sel
        s0 += seg.length
    if not done.all():  # past the end: stand at the final pose
        out[~done] = (x, y, yaw)
    return out


def odom_drift(t_s: float) -> tuple[float, float, float]:
    """The map -> odom correction (x, y, yaw) a SLAM system would publish at time t (s)."""
    return (0.02 * t_s, -0.012 * t_s, 0.0015 * t_s)


def compose(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def invert(a: tuple[float, float, float]) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


# --------------------------------------------------------------------------------------------
# lidar


def build_raycasting_scene(scene: Scene):
    """The open3d RaycastingScene of the ground slab (top at z = 0) and every box."""
    import open3d as o3d

    rc = o3d.t.geometry.RaycastingScene()
    xmin, ymin, xmax, ymax = scene.extent
    ground = Box((xmin + xmax) / 2, (ymin + ymax) / 2, xmax - xmin, ymax - ymin, 0.5, -0.5)
    for box in (ground, *scene.boxes):
        mesh = o3d.geometry.TriangleMesh.create_box(box.sx, box.sy, box.sz)
        v = np.asarray(mesh.vertices) - (box.sx / 2, box.sy / 2, 0.0)
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        v = v @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) + (box.cx, box.cy, box.z0)
        rc.add_triangles(v.astype(np.float32), np.asarray(mesh.triangles).astype(np.uint32))
    return rc


def beam_directions() -> tuple[np.ndarray, np.ndarray]:
    """Unit ray directions (16 * 1024, 3) in the lidar frame, ring-major, and each ray's ring index."""
    el = np.radians(BEAMS_DEG)[:, None]
    az = (2 * math.pi * np.arange(COLUMNS) / COLUMNS)[None, :]
    d = np.stack(np.broadcast_arrays(np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)), axis=-1)
    ring = np.repeat(np.arange(len(BEAMS_DEG)), COLUMNS)
    return d.reshape(-1, 3), ring


def sweep(rc, pose: tuple[float, float, float], rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One lidar sweep from base pose (x, y, yaw): (points (N, 3) float32 in the lidar frame,
    the same points in the map frame (N, 3) float64, ring index (N,)). Misses are dropped."""
    d, ring = beam_directions()
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    origin = np.array([x + c * LIDAR_MOUNT[0] - s * LIDAR_MOUNT[1], y + s * LIDAR_MOUNT[0] + c * LIDAR_MOUNT[1], LIDAR_MOUNT[2]])
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    d_world = d @ rot.T
    rays = np.concatenate([np.broadcast_to(origin, d.shape), d_world], axis=1).astype(np.float32)
    t_hit = rc.cast_rays(rays)["t_hit"].numpy().astype(np.float64)
    noisy = t_hit + rng.normal(0.0, RANGE_NOISE_M, t_hit.shape)
    keep = np.isfinite(t_hit) & (noisy > RANGE_M[0]) & (noisy < RANGE_M[1])
    r = noisy[keep][:, None]
    local = (r * d[keep]).astype(np.float32)
    world = origin + r * d_world[keep]
    return local, world, ring[keep]


# --------------------------------------------------------------------------------------------
# SLAM-style occupancy map


class SlamMap:
    """Accumulates what the lidar has seen into an OccupancyGrid raster: a cell is occupied once a
    return above the ground (z > 0.2 m) fell into it, free once a downward ray passed over it."""

    def __init__(self, extent: tuple[float, float, float, float], resolution: float) -> None:
        self.origin = (extent[0], extent[1])
        self.resolution = resolution
        self.width = int(round((extent[2] - extent[0]) / resolution))
        self.height = int(round((extent[3] - extent[1]) / resolution))
        self.seen_free = np.zeros((self.height, self.width), dtype=np.uint8)
        self.seen_occupied = np.zeros((self.height, self.width), dtype=bool)

    def _pixels(self, xy: np.ndarray) -> np.ndarray:
        return np.floor((xy - self.origin) / self.resolution).astype(np.int64)

    def add_sweep(self, sensor_xy: np.ndarray, world: np.ndarray, ring: np.ndarray) -> None:
        import cv2

        # free space: per downward ring, the fan of rays from the sensor to its returns
        for k in np.flatnonzero(BEAMS_DEG < 0):
            pts = world[ring == k, :2]
            if len(pts) < 3:
                continue
            az = np.arctan2(pts[:, 1] - sensor_xy[1], pts[:, 0] - sensor_xy[0])
            poly = self._pixels(pts[np.argsort(az, kind="stable")])
            cv2.fillPoly(self.seen_free, [poly.astype(np.int32).reshape(-1, 1, 2)], 1)
        hits = self._pixels(world[world[:, 2] > 0.2, :2])
        ok = (hits[:, 0] >= 0) & (hits[:, 0] < self.width) & (hits[:, 1] >= 0) & (hits[:, 1] < self.height)
        self.seen_occupied[hits[ok, 1], hits[ok, 0]] = True

    def data(self) -> np.ndarray:
        """OccupancyGrid data (height * width,) int8: -1 unknown, 0 free, 100 occupied."""
        out = np.full((self.height, self.width), -1, dtype=np.int8)
        out[self.seen_free > 0] = 0
        out[self.seen_occupied] = 100
        return out.reshape(-1)


# --------------------------------------------------------------------------------------------
# messages


def _messages():
    from pipeline.ros_mcap import typestore

    return typestore().types


def _stamp(t_ns: int):
    return _messages()["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def _header(t_ns: int, frame: str):
    return _messages()["std_msgs/msg/Header"](stamp=_stamp(t_ns), frame_id=frame)


def _pose_msg(x: float, y: float, z: float, yaw: float):
    m = _messages()
    return m["geometry_msgs/msg/Pose"](
        position=m["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z)),
        orientation=m["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
    )


def _transform(t_ns: int, parent: str, child: str, x: float, y: float, z: float, yaw: float):
    m = _messages()
    return m["geometry_msgs/msg/TransformStamped"](
        header=_header(t_ns, parent),
        child_frame_id=child,
        transform=m["geometry_msgs/msg/Transform"](
            translation=m["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z)),
            rotation=m["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
        ),
    )


def _cloud(t_ns: int, points: np.ndarray):
    m = _messages()
    field = m["sensor_msgs/msg/PointField"]
    fields = [field(name=n, offset=4 * i, datatype=field.FLOAT32, count=1) for i, n in enumerate("xyz")]
    data = np.ascontiguousarray(points, dtype="<f4").view(np.uint8).reshape(-1)
    return m["sensor_msgs/msg/PointCloud2"](
        header=_header(t_ns, "lidar"), height=1, width=len(points), fields=fields, is_bigendian=False,
        point_step=12, row_step=12 * len(points), data=data, is_dense=True,
    )


def _occupancy_grid(t_ns: int, slam: SlamMap):
    m = _messages()
    info = m["nav_msgs/msg/MapMetaData"](
        map_load_time=_stamp(t_ns), resolution=float(slam.resolution), width=slam.width, height=slam.height,
        origin=_pose_msg(slam.origin[0], slam.origin[1], 0.0, 0.0),
    )
    return m["nav_msgs/msg/OccupancyGrid"](header=_header(t_ns, "map"), info=info, data=slam.data())


def _odometry(t_ns: int, pose: tuple[float, float, float], speed: float, yaw_rate: float):
    m = _messages()
    cov = np.zeros(36)
    cov[[0, 7, 35]] = (0.01, 0.01, 0.005)
    twist = m["geometry_msgs/msg/Twist"](
        linear=m["geometry_msgs/msg/Vector3"](x=float(speed), y=0.0, z=0.0),
        angular=m["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=float(yaw_rate)),
    )
    return m["nav_msgs/msg/Odometry"](
        header=_header(t_ns, "odom"), child_frame_id="base_link",
        pose=m["geometry_msgs/msg/PoseWithCovariance"](pose=_pose_msg(*pose[:2], 0.0, pose[2]), covariance=cov),
        twist=m["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov.copy()),
    )


# --------------------------------------------------------------------------------------------
# the log


def write_log(scene: Scene, path: Path) -> dict[str, int]:
    """Simulate ``scene`` and write its MCAP to ``path``; returns message counts per topic."""
    from pipeline.ros_mcap import RosMcapWriter

    m = _messages()
    rng = np.random.default_rng(scene.seed)
    rc = build_raycasting_scene(scene)
    duration = scene.duration_ns
    counts: dict[str, int] = {}
    events: list[tuple[int, int, str, object]] = []  # (log time, order, topic, message)

    def emit(t_ns: int, topic: str, msg: object) -> None:
        events.append((t_ns, len(events), topic, msg))
        counts[topic] = counts.get(topic, 0) + 1

    emit(T0_NS, "/tf_static", m["tf2_msgs/msg/TFMessage"](transforms=[_transform(T0_NS, "base_link", "lidar", *LIDAR_MOUNT, 0.0)]))
    tf_times = np.arange(0, duration + 1, TF_PERIOD_NS)
    travelled = tf_times * 1e-9 * scene.speed
    poses = integrate(scene.start, scene.drive, travelled)
    kappas = _curvature_at(scene.drive, travelled)
    drive_length = sum(seg.length for seg in scene.drive)
    for dt, pose, kappa, s in zip(tf_times, poses, kappas, travelled):
        t_ns = T0_NS + int(dt)
        moving = s < drive_length
        drift = odom_drift(dt * 1e-9)
        odom_pose = compose(invert(drift), tuple(pose))
        emit(t_ns, "/tf", m["tf2_msgs/msg/TFMessage"](transforms=[
            _transform(t_ns, "map", "odom", drift[0], drift[1], 0.0, drift[2]),
            _transform(t_ns, "odom", "base_link", odom_pose[0], odom_pose[1], 0.0, odom_pose[2]),
        ]))
        v = scene.speed if moving else 0.0
        emit(t_ns, "/odom", _odometry(t_ns, odom_pose, v, v * kappa))
    # goals: a provisional one before the first cloud, the final one a third of the way in
    for g, dt in zip((scene.provisional_goal, scene.goal), (10_000_000, duration // 3)):
        t_ns = T0_NS + dt
        emit(t_ns, "/goal_pose", m["geometry_msgs/msg/PoseStamped"](header=_header(t_ns, "map"), pose=_pose_msg(g[0], g[1], 0.0, g[2])))

    sweep_times = np.arange(SWEEP_PERIOD_NS // 4, duration + 1, SWEEP_PERIOD_NS * RECORD_EVERY)
    sweep_poses = integrate(scene.start, scene.drive, sweep_times * 1e-9 * scene.speed)
    slam = SlamMap(scene.extent, SLAM_RESOLUTION_M) if scene.occupancy_map else None
    for k, (dt, pose) in enumerate(zip(sweep_times, sweep_poses)):
        t_ns = T0_NS + int(dt)
        local, world, ring = sweep(rc, tuple(pose), rng)
        if slam is None:
            emit(t_ns, "/points", _cloud(t_ns, local))
        else:
            c, s = math.cos(pose[2]), math.sin(pose[2])
            slam.add_sweep(np.array([pose[0] + c * LIDAR_MOUNT[0], pose[1] + s * LIDAR_MOUNT[0]]), world, ring)
            if k % 2 == 1 or k == len(sweep_times) - 1:  # the map is published once a second
                emit(t_ns + 20_000_000, "/map", _occupancy_grid(t_ns + 20_000_000, slam))

    events.sort(key=lambda e: (e[0], e[1]))
    types = {
        "/tf_static": "tf2_msgs/msg/TFMessage", "/tf": "tf2_msgs/msg/TFMessage", "/odom": "nav_msgs/msg/Odometry",
        "/goal_pose": "geometry_msgs/msg/PoseStamped", "/points": "sensor_msgs/msg/PointCloud2",
        "/map": "nav_msgs/msg/OccupancyGrid",
    }
    latched = {"/tf_static", "/map"}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as stream:
        writer = RosMcapWriter(stream)
        for topic in ("/tf_static", "/tf", "/odom", "/goal_pose", "/points", "/map"):
            if topic in counts:
                writer.add_topic(topic, types[topic], latched=topic in latched)
        for t_ns, _, topic, msg in events:
            writer.write(topic, msg, t_ns)
        writer.finish()
    tmp.replace(path)
    return counts


def _curvature_at(segments: Sequence[Segment], s: np.ndarray) -> np.ndarray:
    edges = np.cumsum([seg.length for seg in segments])
    idx = np.minimum(np.searchsorted(edges, s, side="left"), len(segments) - 1)
    return np.array([segments[i].kappa for i in idx])


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="make_sample_logs", description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", metavar="NAME", help=f"which logs (default all: {', '.join(SCENES)})")
    parser.add_argument("-o", "--outdir", type=Path, default=Path("sample_logs"), help="output folder (default sample_logs)")
    args = parser.parse_args(argv)
    unknown = [n for n in args.names if n not in SCENES]
    if unknown:
        parser.error(f"unknown sample {', '.join(unknown)} (choose from {', '.join(SCENES)})")
    for name in args.names or SCENES:
        path = args.outdir / f"{name}.mcap"
        counts = write_log(SCENES[name](), path)
        summary = ", ".join(f"{t} {n}" for t, n in counts.items())
        print(f"{path}: {path.stat().st_size / 1e6:.2f} MB ({summary})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
