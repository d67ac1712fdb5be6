"""sample_logs/: readable by the mcap reader and rosbags, expected topics and counts, consistent
content (TF chain ends at the scene's final pose, clouds in the lidar frame, the SLAM map grows),
room for the reference route, and byte-identical regeneration."""

from __future__ import annotations

import hashlib
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from pipeline.ros_mcap import typestore
from tools import make_sample_logs as gen

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
NAMES = list(gen.SCENES)

EXPECTED = {
    "parking_lot": {"/tf_static": 1, "/tf": 161, "/odom": 161, "/goal_pose": 2, "/points": 16},
    "warehouse": {"/tf_static": 1, "/tf": 161, "/odom": 161, "/goal_pose": 2, "/points": 16},
    "slam_map": {"/tf_static": 1, "/tf": 304, "/odom": 304, "/goal_pose": 2, "/map": 16},
}
TYPES = {
    "/tf_static": "tf2_msgs/msg/TFMessage", "/tf": "tf2_msgs/msg/TFMessage", "/odom": "nav_msgs/msg/Odometry",
    "/goal_pose": "geometry_msgs/msg/PoseStamped", "/points": "sensor_msgs/msg/PointCloud2",
    "/map": "nav_msgs/msg/OccupancyGrid",
}


def _yaw(q) -> float:
    return 2 * math.atan2(q.z, q.w)


@pytest.mark.parametrize("name", NAMES)
def test_mcap_reader_sees_the_expected_topics(name):
    path = SAMPLES / f"{name}.mcap"
    assert path.stat().st_size < 5_000_000
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.id: c for c in summary.channels.values()}
        schemas = {s.id: s for s in summary.schemas.values()}
        counts = {channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
        assert counts == EXPECTED[name]
        for c in channels.values():
            assert c.message_encoding == "cdr"
            assert schemas[c.schema_id].name == TYPES[c.topic] and schemas[c.schema_id].encoding == "ros2msg"
            assert ("offered_qos_profiles" in c.metadata) == (c.topic in ("/tf_static", "/map"))
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    assert times == sorted(times) and times[0] == gen.T0_NS


@pytest.mark.parametrize("name", NAMES)
def test_rosbags_reads_consistent_content(name):
    scene = gen.SCENES[name]()
    by_topic: dict[str, list] = {}
    with AnyReader([SAMPLES / f"{name}.mcap"], default_typestore=typestore()) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {t: TYPES[t] for t in EXPECTED[name]}
        for conn, t_ns, raw in reader.messages():
            by_topic.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
    assert Counter({t: len(v) for t, v in by_topic.items()}) == Counter(EXPECTED[name])

    (static,) = by_topic["/tf_static"][0][1].transforms
    assert (static.header.frame_id, static.child_frame_id) == ("base_link", "lidar")
    # the last map -> odom -> base_link is the scene's final pose (the default start of a plan)
    mo, ob = by_topic["/tf"][-1][1].transforms
    assert (mo.header.frame_id, mo.child_frame_id, ob.header.frame_id, ob.child_frame_id) == (
        "map", "odom", "odom", "base_link")
    pose = gen.compose((mo.transform.translation.x, mo.transform.translation.y, _yaw(mo.transform.rotation)),
                       (ob.transform.translation.x, ob.transform.translation.y, _yaw(ob.transform.rotation)))
    np.testing.assert_allclose(pose, scene.final_pose, atol=1e-9)
    # /odom agrees with odom -> base_link
    t_last, odom = by_topic["/odom"][-1]
    assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_link"
    assert odom.pose.pose.position.x == pytest.approx(ob.transform.translation.x)
    # header stamps equal log times
    for topic, msgs in by_topic.items():
        for t_ns, msg in msgs:
            stamp = msg.transforms[0].header.stamp if topic.startswith("/tf") else msg.header.stamp
            assert stamp.sec * 10**9 + stamp.nanosec == t_ns, topic
    # the last goal is the scene's goal, in the map frame
    _, goal = by_topic["/goal_pose"][-1]
    assert goal.header.frame_id == "map"
    np.testing.assert_allclose((goal.pose.position.x, goal.pose.position.y, _yaw(goal.pose.orientation)),
                               scene.goal, atol=1e-9)

    if "/points" in by_topic:
        for _, cloud in by_topic["/points"]:
            assert cloud.header.frame_id == "lidar" and cloud.height == 1 and cloud.point_step == 12
            assert [(f.name, f.offset, f.datatype) for f in cloud.fields] == [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)]
            xyz = np.frombuffer(cloud.data, dtype="<f4").reshape(-1, 3)
            assert len(xyz) == cloud.width > 5000 and np.isfinite(xyz).all()
            r = np.linalg.norm(xyz, axis=1)
            assert r.min() > gen.RANGE_M[0] and r.max() < gen.RANGE_M[1]
            # ground returns lie 1.8 m below the lidar (within noise), obstacles above
            assert np.abs(xyz[:, 2] + 1.8).min() < 0.05 and xyz[:, 2].max() > -1.5
    else:
        known = []
        for _, grid in by_topic["/map"]:
            assert grid.header.frame_id == "map" and grid.info.resolution == pytest.approx(gen.SLAM_RESOLUTION_M)
            data = np.asarray(grid.data)
            assert data.size == grid.info.width * grid.info.height
            assert set(np.unique(data)) <= {-1, 0, 100}
            known.append(int((data >= 0).sum()))
        assert known == sorted(known) and known[0] < known[-1]  # the map grows
        last = np.asarray(by_topic["/map"][-1][1].data).reshape(grid.info.height, grid.info.width)
        ox, oy = grid.info.origin.position.x, grid.info.origin.position.y

        def value(x, y):
            return last[int((y - oy) / grid.info.resolution), int((x - ox) / grid.info.resolution)]

        assert value(*scene.final_pose[:2]) == 0 and value(*scene.goal[:2]) == 0
        assert value(24.0, 0.15) == 100  # the inner face of the south fence (y = 0.1)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


@pytest.mark.parametrize("name", NAMES)
def test_scene_leaves_room_for_the_default_vehicle(name):
    """The reference route (arcs of radius >= 6 m) from the final pose to the goal keeps more than
    footprint radius + hex circumradius (1 + 2 * 1.502 / sqrt(3) = 2.73 m) from every obstacle in
    the 0.2-2 m height band, so the default planner has a free lane of cells along it."""
    scene = gen.SCENES[name]()
    assert all(seg.kappa <= 1 / 5.0 for seg in scene.route)
    s = np.linspace(0.0, sum(seg.length for seg in scene.route), 800)
    route = gen.integrate(scene.final_pose, scene.route, s)
    np.testing.assert_allclose(route[-1], scene.goal, atol=1e-3)
    d = np.full(len(route), np.inf)
    for box in scene.boxes:
        if box.z0 + box.sz < 0.2 or box.z0 > 2.0:
            continue
        c = box.footprint()
        for k in range(4):
            d = np.minimum(d, _segment_distance(route[:, :2], c[k], c[(k + 1) % 4]))
    assert d.min() > 1.0 + 2 * (5.0 / 3.329) / math.sqrt(3) + 1.0


def test_kinematics_hand_checked():
    # a quarter circle of radius 2 to the left from the origin facing +x ends at (2, 2) facing +y
    poses = gen.integrate((0.0, 0.0, 0.0), (gen.Segment(math.pi), gen.Segment(math.pi, 0.5)),
                          np.array([0.0, math.pi, 2 * math.pi, 10.0]))
    np.testing.assert_allclose(poses[1], (math.pi, 0.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(poses[2], (math.pi + 2.0, 2.0, math.pi / 2), atol=1e-12)
    np.testing.assert_allclose(poses[3], poses[2], atol=1e-12)  # past the end: standing still
    a = (1.0, 2.0, 0.3)
    np.testing.assert_allclose(gen.compose(gen.invert(a), a), (0.0, 0.0, 0.0), atol=1e-12)


def test_regeneration_is_byte_identical(tmp_path):
    assert gen.main(["-o", str(tmp_path)]) == 0
    for name in NAMES:
        fresh = hashlib.sha256((tmp_path / f"{name}.mcap").read_bytes()).hexdigest()
        committed = hashlib.sha256((SAMPLES / f"{name}.mcap").read_bytes()).hexdigest()
        assert fresh == committed, f"{name}.mcap differs from a fresh generation; rerun tools/make_sample_logs.py"


def test_unknown_sample_name_is_an_error(capsys):
    with pytest.raises(SystemExit) as info:
        gen.main(["car_park"])
    assert info.value.code == 2 and "unknown sample car_park" in capsys.readouterr().err
