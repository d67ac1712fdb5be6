"""Transform buffer: chains, interpolation (lerp + slerp), static vs dynamic, time policy, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.errors import TransformNotFound
from pipeline.mapping import vehicle_pose
from pipeline.tf import TransformBuffer, transform_points

S = 1_000_000_000


def q(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def se2(x, y, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def buffer():
    b = TransformBuffer(tolerance_ns=S // 10)
    # map -> odom static, odom -> base_link moving, base_link -> laser static (ROS 1 style names)
    b.set_transform("map", "odom", 0, (10.0, 0.0, 0.0), q(math.pi / 2), static=True)
    b.set_transform("odom", "base_link", 1 * S, (0.0, 0.0, 0.0), q(0.0))
    b.set_transform("odom", "base_link", 3 * S, (2.0, 4.0, 0.0), q(math.pi / 2))
    b.set_transform("/base_link", "/laser", 0, (0.5, 0.0, 0.2), q(math.pi), static=True)
    return b


def test_interpolated_chain_hand_checked():
    b = buffer()
    # at t = 2 s: odom->base_link halfway: (1, 2) and yaw 45 deg (slerp of 0 and 90 deg)
    m = b.lookup("map", "laser", 2 * S)
    expected = se2(10, 0, math.pi / 2) @ se2(1, 2, math.pi / 4) @ se2(0.5, 0, math.pi)
    expected[2, 3] = 0.2
    np.testing.assert_allclose(m, expected, atol=1e-12)
    x, y, yaw = b.pose_2d("map", "base_link", 2 * S)
    # map = R(90)(1, 2) + (10, 0) = (8, 1)
    assert (x, y) == pytest.approx((8.0, 1.0)) and yaw == pytest.approx(3 * math.pi / 4)


def test_inverse_direction_and_points():
    b = buffer()
    m = b.lookup("laser", "map", 3 * S)
    np.testing.assert_allclose(m @ b.lookup("map", "laser", 3 * S), np.eye(4), atol=1e-12)
    # the laser origin expressed in map is the translation of map<-laser
    p = transform_points(b.lookup("map", "laser", 3 * S), np.zeros((1, 3)))[0]
    np.testing.assert_allclose(p, b.lookup("map", "laser", 3 * S)[:3, 3])


def test_slerp_takes_short_arc():
    b = TransformBuffer()
    b.set_transform("a", "b", 0, (0, 0, 0), q(math.radians(170)))
    b.set_transform("a", "b", 10, (0, 0, 0), q(math.radians(-170)))
    _, _, yaw = b.pose_2d("a", "b", 5)
    assert abs(abs(yaw) - math.pi) < 1e-9  # through 180, not through 0


def test_time_policy_clamp_within_tolerance_else_error():
    b = buffer()
    assert b.pose_2d("odom", "base_link", 3 * S + S // 20)[:2] == pytest.approx((2.0, 4.0))  # 50 ms late: clamp
    with pytest.raises(TransformNotFound, match=r"0\.500 s after the last odom->base_link transform"):
        b.lookup("map", "base_link", 3 * S + S // 2)
    with pytest.raises(TransformNotFound, match="before the first"):
        b.lookup("map", "laser", 0)


def test_unknown_and_disconnected_frames():
    b = buffer()
    b.set_transform("world", "gps", 0, (0, 0, 0), q(0), static=True)
    with pytest.raises(TransformNotFound, match="unknown frame 'camera'") as e:
        b.lookup("map", "camera", S)
    assert e.value.target == "map" and e.value.source == "camera"
    with pytest.raises(TransformNotFound, match="not connected"):
        b.lookup("map", "gps", 2 * S)


def test_latest_time():
    b = buffer()
    assert b.latest_time_ns("map", "laser") == 3 * S
    assert b.latest_time_ns("base_link", "laser") == 0


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-math.pi, math.pi)), min_size=2, max_size=5),
       st.floats(0, 1))
def test_chain_equals_product_of_se2(edges, u):
    """A chain f0 <- f1 <- ... of two-sample edges at fraction u equals the product of the
    interpolated SE(2) matrices (independent oracle with yaw interpolated on the short arc)."""
    b = TransformBuffer()
    for i, (x, y, yaw) in enumerate(edges):
        b.set_transform(f"f{i}", f"f{i + 1}", 0, (0, 0, 0), q(0))
        b.set_transform(f"f{i}", f"f{i + 1}", 1000, (x, y, 0), q(yaw))
    t = int(round(u * 1000))
    u = t / 1000
    expected = np.eye(4)
    for x, y, yaw in edges:
        expected = expected @ se2(u * x, u * y, u * yaw)
    np.testing.assert_allclose(b.lookup("f0", f"f{len(edges)}", t), expected, atol=1e-9)


def test_tf_from_log_and_vehicle_pose(ros, tmp_path):
    msgs = [
        ("/tf_static", "tf2_msgs/msg/TFMessage", 0, ros.tf_message(ros.transform("map", "odom", 0, 1.0, 2.0, 0.0))),
        ("/tf", "tf2_msgs/msg/TFMessage", 1 * S, ros.tf_message(ros.transform("odom", "base_link", 1 * S, 0.0, 0.0, 0.0))),
        ("/tf", "tf2_msgs/msg/TFMessage", 2 * S, ros.tf_message(ros.transform("odom", "base_link", 2 * S, 4.0, 0.0, 1.0))),
    ]
    path = ros.write_mcap(tmp_path / "tf.mcap", msgs)
    p = vehicle_pose(path)  # latest: t = 2 s
    assert (p.x, p.y, p.yaw, p.frame_id, p.stamp_ns) == pytest.approx((5.0, 2.0, 1.0, "map", 2 * S))
    p = vehicle_pose(path, int(1.5 * S))
    assert (p.x, p.y, p.yaw) == pytest.approx((3.0, 2.0, 0.5))
    with pytest.raises(TransformNotFound, match="no TF for 'base_footprint'"):
        vehicle_pose(path, base_frame="base_footprint")
