"""Message decoders: PointCloud2 layouts/endianness, LaserScan limits, OccupancyGrid, poses."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexgrid import CellState
from pipeline.errors import MessageFormatError
from pipeline.messages import (
    decode_laserscan,
    decode_occupancygrid,
    decode_odometry,
    decode_pointcloud2,
    decode_pose_stamped,
    yaw_of_quaternion,
)
from pipeline.sources import LogReader

PTS = np.array([[1.0, 2.0, 3.0], [-4.5, 0.25, 1e3], [0.0, -0.0, -7.75], [12.5, -3.0, 0.5]])


def _oracle(msg) -> np.ndarray:
    """Independent decode: struct.unpack per point (slow, obviously right)."""
    order = ">" if msg.is_bigendian else "<"
    code = {1: "b", 2: "B", 3: "h", 4: "H", 5: "i", 6: "I", 7: "f", 8: "d"}
    fields = {f.name: f for f in msg.fields}
    data = bytes(msg.data)
    out = []
    for r in range(msg.height):
        for c in range(msg.width):
            base = r * msg.row_step + c * msg.point_step
            p = [struct.unpack_from(order + code[fields[n].datatype], data, base + fields[n].offset)[0] for n in "xyz"]
            if all(math.isfinite(v) for v in p):
                out.append(p)
    return np.array(out, dtype=float).reshape(-1, 3)


@pytest.mark.parametrize(
    "layout,kwargs",
    [
        ((("x", "f4"), ("y", "f4"), ("z", "f4")), {}),
        ((("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4")), {}),  # Velodyne-like
        ((("x", "f4"), ("y", "f4"), ("z", "f4")), {"pad": 4}),  # PCL's 16-byte PointXYZ
        ((("intensity", "u2"), ("z", "f8"), ("ring", "u1"), ("x", "f8"), ("y", "f8")), {}),  # odd order, doubles
        ((("x", "f4"), ("y", "f4"), ("z", "f4")), {"bigendian": True}),
        ((("x", "f8"), ("y", "f8"), ("z", "f8"), ("t", "u4")), {"bigendian": True, "pad": 3}),
        ((("x", "f4"), ("y", "f4"), ("z", "f4")), {"height": 2, "row_pad": 5}),  # organised, padded rows
    ],
)
def test_pointcloud2_layouts_match_oracle(ros, layout, kwargs):
    msg = ros.pointcloud2(PTS, 0, "lidar", layout=layout, **kwargs)
    got = decode_pointcloud2(msg)
    np.testing.assert_array_equal(got, _oracle(msg))
    np.testing.assert_allclose(got, PTS, rtol=1e-6)


def test_pointcloud2_integer_fields(ros):
    pts = np.array([[1, -2, 3], [100, 50, -7]])
    msg = ros.pointcloud2(pts, 0, "f", layout=(("x", "i2"), ("y", "i4"), ("z", "i1")))
    np.testing.assert_array_equal(decode_pointcloud2(msg), pts)


def test_pointcloud2_drops_nan_and_inf(ros):
    pts = np.array([[1, 2, 3], [np.nan, 0, 0], [0, np.inf, 0], [4, 5, -np.inf], [7, 8, 9]], dtype=float)
    got = decode_pointcloud2(ros.pointcloud2(pts, 0, "f"))
    np.testing.assert_array_equal(got, [[1, 2, 3], [7, 8, 9]])


def test_pointcloud2_nan_only_is_empty(ros):
    got = decode_pointcloud2(ros.pointcloud2(np.full((5, 3), np.nan), 0, "f"))
    assert got.shape == (0, 3)


def test_pointcloud2_survives_cdr_round_trip(ros, tmp_path):
    """Through a real MCAP file (CDR), the big-endian, padded cloud decodes identically."""
    msg = ros.pointcloud2(PTS, 5, "lidar", layout=(("y", "f8"), ("x", "f8"), ("z", "f4")), bigendian=True, pad=2)
    path = ros.write_mcap(tmp_path / "c.mcap", [("/points", "sensor_msgs/msg/PointCloud2", 5, msg)])
    with LogReader(path) as log:
        (m,) = list(log.messages())
    np.testing.assert_allclose(decode_pointcloud2(m.msg), PTS, rtol=1e-6)


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 30),
    order=st.permutations(["x", "y", "z", "extra"]),
    types=st.lists(st.sampled_from(["f4", "f8"]), min_size=3, max_size=3),
    extra=st.sampled_from(["u1", "i2", "u4", "f8"]),
    big=st.booleans(),
    pad=st.integers(0, 7),
    seed=st.integers(0, 2**31 - 1),
)
def test_pointcloud2_random_layouts(ros, n, order, types, extra, big, pad, seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-100, 100, (n, 3))
    tmap = dict(zip("xyz", types)) | {"extra": extra}
    msg = ros.pointcloud2(pts, 0, "f", layout=tuple((f, tmap[f]) for f in order), bigendian=big, pad=pad)
    got = decode_pointcloud2(msg)
    np.testing.assert_array_equal(got, _oracle(msg))


def test_pointcloud2_bad_sizes(ros):
    msg = ros.pointcloud2(PTS, 0, "f")
    short = ros.T["sensor_msgs/msg/PointCloud2"](**{**msg.__dict__, "data": msg.data[:-1]})
    with pytest.raises(MessageFormatError, match="expected height 1 x row_step 48 = 48"):
        decode_pointcloud2(short)
    narrow = ros.T["sensor_msgs/msg/PointCloud2"](**{**msg.__dict__, "row_step": 10})
    with pytest.raises(MessageFormatError, match="row_step 10 < width 4"):
        decode_pointcloud2(narrow)


def test_pointcloud2_missing_field_and_bad_offset(ros):
    msg = ros.pointcloud2(PTS[:, :2], 0, "f", layout=(("x", "f4"), ("y", "f4")))
    with pytest.raises(MessageFormatError, match="no field 'z' \\(fields: x, y\\)"):
        decode_pointcloud2(msg)
    msg = ros.pointcloud2(PTS, 0, "f")
    msg.fields[2].offset = 46
    with pytest.raises(MessageFormatError, match="exceeds point_step 12"):
        decode_pointcloud2(msg)
    msg.fields[2].offset = 8
    msg.fields[2].datatype = 9
    with pytest.raises(MessageFormatError, match="unknown datatype 9"):
        decode_pointcloud2(msg)


def test_laserscan_limits(ros):
    ranges = [1.0, 0.05, 20.0, np.nan, np.inf, 2.0, 10.0]
    msg = ros.laserscan(ranges, 0, "laser", angle_min=0.0, angle_increment=math.pi / 2, range_min=0.1, range_max=10.0)
    pts = decode_laserscan(msg)
    # kept: beam 0 (1 m at 0), beam 5 (2 m at 5*90 deg = 90 deg), beam 6 (10 m at 540 = 180 deg)
    np.testing.assert_allclose(pts, [[1, 0, 0], [0, 2, 0], [-10, 0, 0]], atol=1e-9)


def test_occupancygrid_values_and_rotated_origin(ros):
    vals = np.array([[-1, 0, 25, 26], [64, 65, 100, 101]], dtype=np.int16).astype(np.int8)  # 101 wraps to int8 101
    msg = ros.occupancy_grid(vals, 0, 0.5, origin=(3.0, -2.0, math.radians(120)))
    r = decode_occupancygrid(msg)
    U, F, O = CellState.UNKNOWN, CellState.FREE, CellState.OCCUPIED
    np.testing.assert_array_equal(r.states, [[U, F, F, U], [U, O, O, U]])
    assert r.resolution_m == 0.5
    assert r.origin == pytest.approx((3.0, -2.0, math.radians(120)))
    # cell (row 0, col 1)'s centre lies 0.75 m along the frame's x axis, rotated by 120 deg
    c = r.frame_to_world([[0.75, 0.25]])[0]
    a = math.radians(120)
    assert c == pytest.approx([3 + 0.75 * math.cos(a) - 0.25 * math.sin(a), -2 + 0.75 * math.sin(a) + 0.25 * math.cos(a)])


def test_occupancygrid_bad_length(ros):
    msg = ros.occupancy_grid(np.zeros((3, 4)), 0, 0.1)
    msg.data = msg.data[:-2]
    with pytest.raises(MessageFormatError, match="data has 10 cells, expected 4x3 = 12"):
        decode_occupancygrid(msg)


def test_poses(ros):
    p = decode_pose_stamped(ros.pose_stamped(1.5, -2.0, 2.5, 3_000_000_007, "map"))
    assert (p.x, p.y, p.frame_id, p.stamp_ns) == (1.5, -2.0, "map", 3_000_000_007)
    assert p.yaw == pytest.approx(2.5)
    odom = ros.T["nav_msgs/msg/Odometry"](
        header=ros.header(10, "odom"), child_frame_id="base_link",
        pose=ros.T["geometry_msgs/msg/PoseWithCovariance"](pose=ros.pose(4.0, 5.0, -3.0), covariance=np.zeros(36)),
        twist=ros.T["geometry_msgs/msg/TwistWithCovariance"](
            twist=ros.T["geometry_msgs/msg/Twist"](linear=ros.T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                                                  angular=ros.T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)),
    )
    o = decode_odometry(odom)
    assert (o.x, o.y, o.frame_id) == (4.0, 5.0, "odom") and o.yaw == pytest.approx(-3.0)


@settings(max_examples=50, deadline=None)
@given(st.floats(-math.pi + 1e-6, math.pi), st.floats(0.1, 10))
def test_yaw_of_quaternion_unnormalised(yaw, scale):
    assert yaw_of_quaternion(0, 0, scale * math.sin(yaw / 2), scale * math.cos(yaw / 2)) == pytest.approx(yaw, abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(-128, 127), min_size=1, max_size=300), st.integers(0, 100), st.integers(0, 100))
def test_occupancy_lut_equals_masks(values, a, b):
    """The int8 lookup-table path equals the plain comparison rule for every value and threshold."""
    from pipeline.maps import classify_occupancy

    occ, free = max(a, b), min(a, b)
    v = np.array(values, dtype=np.int8)
    np.testing.assert_array_equal(classify_occupancy(v, occ, free), classify_occupancy(v.astype(np.int16), occ, free))
