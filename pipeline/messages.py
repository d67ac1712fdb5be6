"""Decoders from deserialised ROS messages (rosbags objects) to numpy values.

- ``sensor_msgs/msg/PointCloud2`` -> (N, 3) float64 points: ONE numpy structured dtype built from
  ``fields``, ``point_step`` and ``is_bigendian`` is laid over the data buffer with the message's
  ``row_step`` as row stride (so row padding and extra fields cost nothing); NaN/inf points are
  dropped. No per-point Python.
- ``sensor_msgs/msg/LaserScan`` -> (N, 3) points in the scan frame (z = 0), keeping only finite
  ranges within ``[range_min, range_max]`` (REP-117: out-of-range readings are not obstacles).
- ``nav_msgs/msg/OccupancyGrid`` -> OccupancyRaster (values via :func:`pipeline.maps.classify_occupancy`:
  >= 65 occupied, 0..25 free, else unknown), origin (x, y, yaw) with the yaw of the origin
  quaternion (roll and pitch of a map origin are ignored: a 2-D map lies in the plane).
- ``geometry_msgs/msg/PoseStamped``, ``nav_msgs/msg/Odometry`` -> :class:`StampedPose2D`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hexgrid import OccupancyRaster

from .errors import MessageFormatError
from .maps import classify_occupancy

POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
LASERSCAN = "sensor_msgs/msg/LaserScan"
OCCUPANCYGRID = "nav_msgs/msg/OccupancyGrid"

#: Largest point_step decoded (numpy's structured itemsize limit, 2**31 - 1 bytes).
_MAX_POINT_STEP = 2**31 - 1

#: sensor_msgs/PointField datatype codes -> numpy scalar type (byte order added per message).
POINTFIELD_DTYPES: dict[int, str] = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


@dataclass(frozen=True)
class StampedPose2D:
    """A planar pose: (x, y) metres and yaw radians in ``frame_id`` at ``stamp_ns``."""

    x: float
    y: float
    yaw: float
    frame_id: str
    stamp_ns: int


def stamp_ns(header: Any) -> int:
    """A std_msgs/Header stamp as integer nanoseconds."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z, radians in (-pi, pi]) of a quaternion; need not be normalised."""
    # w^2 + x^2 - y^2 - z^2 rather than 1 - 2(y^2 + z^2): invariant to the quaternion's scale
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z) if (x or y or z or w) else 0.0


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) in ROS order (x, y, z, w), normalised
    first (a zero quaternion becomes the identity)."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(n > 0, q / np.where(n > 0, n, 1.0), np.array([0.0, 0.0, 0.0, 1.0]))
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def pointcloud2_dtype(fields: Any, point_step: int, is_bigendian: bool, names: tuple[str, ...] = ("x", "y", "z")) -> np.dtype:
    """The structured dtype (itemsize ``point_step``) holding ``names`` at their field offsets.

    Raises MessageFormatError when a field is missing, has an unknown datatype, or does not fit
    inside ``point_step``.
    """
    order = ">" if is_bigendian else "<"
    by_name = {}
    for f in fields:
        by_name.setdefault(str(f.name), f)
    formats, offsets = [], []
    for name in names:
        f = by_name.get(name)
        if f is None:
            have = ", ".join(by_name) or "none"
            raise MessageFormatError(POINTCLOUD2, f"no field {name!r} (fields: {have})")
        code = POINTFIELD_DTYPES.get(int(f.datatype))
        if code is None:
            raise MessageFormatError(POINTCLOUD2, f"field {name!r} has unknown datatype {f.datatype}")
        dt = np.dtype(order + code)
        if int(f.offset) < 0 or int(f.offset) + dt.itemsize > point_step:
            raise MessageFormatError(
                POINTCLOUD2, f"field {name!r} at offset {f.offset} ({dt.itemsize} B) exceeds point_step {point_step}"
            )
        formats.append(dt)
        offsets.append(int(f.offset))
    return np.dtype({"names": list(names), "formats": formats, "offsets": offsets, "itemsize": int(point_step)})


def pointcloud2_xyz(msg: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Strided views (no copy) of a PointCloud2's x, y, z fields, each of shape (height * width,)
    when the rows are unpadded, else (height, width); NaN/inf are NOT removed here.

    Validates ``len(data) == height * row_step`` and ``row_step >= width * point_step``
    (MessageFormatError otherwise).
    """
    height, width = int(msg.height), int(msg.width)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    nbytes = len(msg.data)
    if point_step <= 0:
        raise MessageFormatError(POINTCLOUD2, f"point_step must be positive, got {point_step}")
    if point_step > _MAX_POINT_STEP:  # numpy's itemsize is a C int; a real point is a few dozen bytes
        raise MessageFormatError(POINTCLOUD2, f"point_step {point_step} exceeds {_MAX_POINT_STEP} bytes")
    if row_step < width * point_step:
        raise MessageFormatError(POINTCLOUD2, f"row_step {row_step} < width {width} x point_step {point_step}")
    if nbytes != height * row_step:
        raise MessageFormatError(
            POINTCLOUD2,
            f"data has {nbytes} bytes, expected height {height} x row_step {row_step} = {height * row_step}",
        )
    dt = pointcloud2_dtype(msg.fields, point_step, bool(msg.is_bigendian))
    buf = msg.data if isinstance(msg.data, np.ndarray) else np.frombuffer(msg.data, dtype=np.uint8)
    if height * width == 0:
        pts = np.empty(0, dtype=dt)
    elif row_step == width * point_step:
        pts = np.ndarray(shape=(height * width,), dtype=dt, buffer=buf)
    else:
        # Padded rows: rows row_step apart, points point_step apart; still a view.
        pts = np.ndarray(shape=(height, width), dtype=dt, buffer=buf, strides=(row_step, point_step))
    return pts["x"], pts["y"], pts["z"]


def decode_pointcloud2(msg: Any) -> np.ndarray:
    """PointCloud2 -> (N, 3) float64 xyz in the message's frame, non-finite points dropped.

    Raises MessageFormatError as :func:`pointcloud2_xyz`.
    """
    x, y, z = pointcloud2_xyz(msg)
    out = np.empty((x.size, 3), dtype=np.float64)
    for i, v in enumerate((x, y, z)):
        out[:, i] = v.reshape(-1)
    return out[np.isfinite(out).all(axis=1)]


def decode_laserscan(msg: Any) -> np.ndarray:
    """LaserScan -> (N, 3) float64 points (z = 0) in the scan frame; only finite ranges within
    ``[range_min, range_max]`` are kept."""
    r = np.asarray(msg.ranges, dtype=np.float64)
    angles = float(msg.angle_min) + float(msg.angle_increment) * np.arange(r.size)
    keep = np.isfinite(r) & (r >= float(msg.range_min)) & (r <= float(msg.range_max))
    r, a = r[keep], angles[keep]
    return np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(r)], axis=1)


def decode_occupancygrid(msg: Any, occupied_pct: float = 65.0, free_pct: float = 25.0) -> OccupancyRaster:
    """OccupancyGrid -> OccupancyRaster (row-major data, row 0 at the origin, as the message).

    Raises MessageFormatError when ``len(data) != width * height``, the size is zero or the
    resolution is not positive.
    """
    info = msg.info
    w, h = int(info.width), int(info.height)
    data = np.asarray(msg.data)
    if w <= 0 or h <= 0:
        raise MessageFormatError(OCCUPANCYGRID, f"empty grid {w}x{h}")
    if data.size != w * h:
        raise MessageFormatError(OCCUPANCYGRID, f"data has {data.size} cells, expected {w}x{h} = {w * h}")
    res = float(info.resolution)
    if not (math.isfinite(res) and res > 0):
        raise MessageFormatError(OCCUPANCYGRID, f"resolution must be positive, got {res}")
    values = data.astype(np.int8, copy=False).reshape(h, w)
    p, q = info.origin.position, info.origin.orientation
    yaw = yaw_of_quaternion(float(q.x), float(q.y), float(q.z), float(q.w))
    origin = (float(p.x), float(p.y), yaw)
    if not all(math.isfinite(v) for v in origin):
        raise MessageFormatError(OCCUPANCYGRID, f"non-finite origin {origin}")
    return OccupancyRaster(classify_occupancy(values, occupied_pct, free_pct), res, origin)


def _pose_2d(pose: Any, header: Any) -> StampedPose2D:
    p, q = pose.position, pose.orientation
    yaw = yaw_of_quaternion(float(q.x), float(q.y), float(q.z), float(q.w))
    return StampedPose2D(float(p.x), float(p.y), yaw, str(header.frame_id), stamp_ns(header))


def decode_pose_stamped(msg: Any) -> StampedPose2D:
    """geometry_msgs/PoseStamped -> StampedPose2D in the header frame."""
    return _pose_2d(msg.pose, msg.header)


def decode_odometry(msg: Any) -> StampedPose2D:
    """nav_msgs/Odometry -> StampedPose2D of ``child_frame_id`` in the header frame."""
    return _pose_2d(msg.pose.pose, msg.header)
