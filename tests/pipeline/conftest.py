"""Builders for synthetic ROS 2 messages and MCAP logs used by the pipeline tests."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pipeline.ros_mcap import RosMcapWriter, typestore

TS = typestore()
T = TS.types

#: PointField datatype codes by numpy kind+size
PF_CODE = {"i1": 1, "u1": 2, "i2": 3, "u2": 4, "i4": 5, "u4": 6, "f4": 7, "f8": 8}


def header(stamp_ns: int, frame: str):
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000),
        frame_id=frame,
    )


def quat_yaw(yaw: float):
    return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def pose(x: float, y: float, yaw: float, z: float = 0.0):
    return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=z), orientation=quat_yaw(yaw))


def pointcloud2(points: np.ndarray, stamp_ns: int, frame: str, *, layout=(("x", "f4"), ("y", "f4"), ("z", "f4")),
                bigendian: bool = False, pad: int = 0, row_pad: int = 0, height: int = 1, offsets=None,
                point_step=None):
    """A PointCloud2 with the named fields (names x/y/z get the point columns, others get the row
    index), optional per-point padding bytes, per-row padding bytes and a height."""
    points = np.asarray(points, dtype=float)
    n = len(points)
    order = ">" if bigendian else "<"
    names = [f for f, _ in layout]
    fmts = [np.dtype(order + c) for _, c in layout]
    if offsets is None:
        offsets, off = [], 0
        for dt in fmts:
            offsets.append(off)
            off += dt.itemsize
        step = off + pad
    else:
        step = point_step
    dt = np.dtype({"names": names, "formats": fmts, "offsets": offsets, "itemsize": step})
    arr = np.zeros(n, dtype=dt)
    for name in names:
        if name in "xyz" and len(name) == 1:
            arr[name] = points[:, "xyz".index(name)]
        else:
            arr[name] = np.arange(n) % 100
    assert n % height == 0
    width = n // height
    rows = arr.tobytes()
    row_step = width * step + row_pad
    data = b"".join(rows[r * width * step:(r + 1) * width * step] + b"\xee" * row_pad for r in range(height))
    fields = [T["sensor_msgs/msg/PointField"](name=nm, offset=o, datatype=PF_CODE[c], count=1)
              for (nm, c), o in zip(layout, offsets)]
    return T["sensor_msgs/msg/PointCloud2"](
        header=header(stamp_ns, frame), height=height, width=width, fields=fields, is_bigendian=bigendian,
        point_step=step, row_step=row_step, data=np.frombuffer(data, dtype=np.uint8).copy(), is_dense=False,
    )


def laserscan(ranges, stamp_ns: int, frame: str, angle_min=-math.pi / 2, angle_increment=math.pi / 180,
              range_min=0.1, range_max=10.0):
    return T["sensor_msgs/msg/LaserScan"](
        header=header(stamp_ns, frame), angle_min=angle_min,
        angle_max=angle_min + angle_increment * (len(ranges) - 1), angle_increment=angle_increment,
        time_increment=0.0, scan_time=0.1, range_min=range_min, range_max=range_max,
        ranges=np.asarray(ranges, dtype=np.float32), intensities=np.zeros(0, dtype=np.float32),
    )


def transform(parent: str, child: str, stamp_ns: int, x: float, y: float, yaw: float, z: float = 0.0):
    return T["geometry_msgs/msg/TransformStamped"](
        header=header(stamp_ns, parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z), rotation=quat_yaw(yaw)),
    )


def tf_message(*transforms):
    return T["tf2_msgs/msg/TFMessage"](transforms=list(transforms))


def occupancy_grid(values: np.ndarray, stamp_ns: int, resolution: float, origin=(0.0, 0.0, 0.0), frame="map"):
    values = np.asarray(values, dtype=np.int8)
    h, w = values.shape
    info = T["nav_msgs/msg/MapMetaData"](
        map_load_time=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), resolution=resolution, width=w, height=h,
        origin=pose(*origin))
    return T["nav_msgs/msg/OccupancyGrid"](header=header(stamp_ns, frame), info=info, data=values.reshape(-1).copy())


def pose_stamped(x, y, yaw, stamp_ns, frame="map"):
    return T["geometry_msgs/msg/PoseStamped"](header=header(stamp_ns, frame), pose=pose(x, y, yaw))


def write_mcap(path: Path, messages) -> Path:
    """messages: iterable of (topic, msgtype, log_time_ns, msg); topics ending in tf_static latched."""
    with open(path, "wb") as f:
        w = RosMcapWriter(f)
        for topic, msgtype, t, msg in messages:
            w.add_topic(topic, msgtype, latched=topic.endswith("tf_static"))
            w.write(topic, msg, t)
        w.finish()
    return path


@pytest.fixture(scope="session")
def ros():  # stateless, so safe to share across hypothesis examples
    """The builders above, as one namespace."""
    import types

    return types.SimpleNamespace(
        T=T, TS=TS, header=header, pose=pose, pointcloud2=pointcloud2, laserscan=laserscan, transform=transform,
        tf_message=tf_message, occupancy_grid=occupancy_grid, pose_stamped=pose_stamped, write_mcap=write_mcap,
        quat_yaw=quat_yaw,
    )
