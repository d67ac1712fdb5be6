"""The log reader: real .db3 / ROS 1 / .mcap logs, topic discovery, and every bad-input error."""

from __future__ import annotations

import os

import numpy as np
import pytest

from pipeline.errors import AmbiguousTopic, CorruptLog, InputNotFound, TopicNotFound, UnsupportedInput
from pipeline.sources import LogReader, read_messages

MAC = "macfirst_floor_take_2_0"


def counts(path) -> dict[str, tuple[str, int]]:
    with LogReader(path) as log:
        return {t.topic: (t.msgtype, t.count) for t in log.topics()}


def test_bare_db3(shared_data):
    c = counts(shared_data / "logs" / f"{MAC}.db3")
    assert c == {
        "/scan": ("sensor_msgs/msg/LaserScan", 357), "/tf": ("tf2_msgs/msg/TFMessage", 953),
        "/tf_static": ("tf2_msgs/msg/TFMessage", 2), "/odom": ("nav_msgs/msg/Odometry", 920),
        "/cmd_vel": ("geometry_msgs/msg/Twist", 192), "/robot_description": ("std_msgs/msg/String", 1),
    }


def test_rosbag2_directory_equals_bare_file(shared_data, tmp_path):
    """A rosbag2 directory made of symlinks (metadata.yaml + the .db3) reads the same messages."""
    logs = shared_data / "logs"
    d = tmp_path / "bag"
    d.mkdir()
    os.symlink(logs / f"{MAC}.db3", d / f"{MAC}.db3")
    os.symlink(logs / f"{MAC}.metadata.yaml", d / "metadata.yaml")
    a = [(m.topic, m.log_time_ns) for m in read_messages(logs / f"{MAC}.db3", ["/scan", "/tf"])]
    b = [(m.topic, m.log_time_ns) for m in read_messages(d, ["/scan", "/tf"])]
    assert a == b and len(a) == 357 + 953
    # a directory without metadata.yaml but one storage file is read too
    os.unlink(d / "metadata.yaml")
    assert counts(d)["/scan"] == ("sensor_msgs/msg/LaserScan", 357)


def test_db3_messages_in_time_order_and_decoded(shared_data):
    times, scans = [], 0
    for m in read_messages(shared_data / "logs" / f"{MAC}.db3"):
        times.append(m.log_time_ns)
        if m.topic == "/scan":
            scans += 1
            assert m.msg.header.frame_id == "rplidar_link" and len(m.msg.ranges) == 720
    assert len(times) == 2425 and np.all(np.diff(times) >= 0)
    assert scans == 357


@pytest.mark.parametrize(
    "name,expected",
    [
        ("plotjuggler_tilt_laser.bag", {"/scan": ("sensor_msgs/msg/LaserScan", 178), "/tf": ("tf/msg/tfMessage", 711)}),
        ("robot_localization_test1.bag", {"/husky_velocity_controller/odom": ("nav_msgs/msg/Odometry", 3952),
                                          "/imu/data": ("sensor_msgs/msg/Imu", 11865)}),
        ("reductstore_nissan_demo.mcap", {"/nissan/gps/duro/current_pose": ("geometry_msgs/msg/PoseStamped", 314),
                                          "/nissan/vehicle_speed": ("std_msgs/msg/Float32", 470)}),
    ],
)
def test_real_logs(shared_data, name, expected):
    c = counts(shared_data / "logs" / name)
    assert {k: c[k] for k in expected} == expected
    topic = next(iter(expected))
    n = sum(1 for _ in read_messages(shared_data / "logs" / name, [topic]))
    assert n == expected[topic][1]


def test_ros1_tf_and_scan_frames(shared_data):
    with LogReader(shared_data / "logs" / "plotjuggler_tilt_laser.bag") as log:
        assert log.find_topic("tf") == "/tf"
        m = next(log.messages(["/scan"]))
        assert m.msg.header.frame_id == "/laser" and len(m.msg.ranges) == 1078


def test_scan_tools_2010_bag_is_read_by_the_chunk_fallback(shared_data):
    """rosbags asserts on this bag's 20-byte index entries; the chunk reader reads all 360 scans."""
    path = shared_data / "logs" / "scan_tools_laser_scan_matcher_demo.bag"
    with LogReader(path) as log:
        assert [(t.topic, t.msgtype, t.count) for t in log.topics()] == [("/scan", "sensor_msgs/msg/LaserScan", 360)]
        msgs = list(log.messages())
        assert (log.end_time_ns - log.start_time_ns) / 1e9 == pytest.approx(35.8, abs=0.2)
    assert len(msgs) == 360 and np.all(np.diff([m.log_time_ns for m in msgs]) >= 0)
    scan = msgs[0].msg
    assert scan.header.frame_id == "/laser" and len(scan.ranges) == 681
    assert scan.range_max == pytest.approx(5.6) and scan.angle_min == pytest.approx(-2.086, abs=1e-3)


def test_scan_tools_bag_truncated_is_a_clean_error(shared_data, tmp_path):
    p = tmp_path / "cut.bag"
    data = (shared_data / "logs" / "scan_tools_laser_scan_matcher_demo.bag").read_bytes()
    p.write_bytes(data[:13] + b"\x00" * 200)  # header destroyed
    with pytest.raises(CorruptLog) as e:
        with LogReader(p) as log:
            list(log.messages())
    assert "\n" not in str(e.value)


def test_find_topic(shared_data):
    with LogReader(shared_data / "logs" / f"{MAC}.db3") as log:
        assert log.find_topic("scan") == "/scan"
        assert log.find_topic("odometry", "/odom") == "/odom"
        with pytest.raises(TopicNotFound) as e:
            log.find_topic("pointcloud")
        assert ("/scan", "sensor_msgs/msg/LaserScan") in e.value.available
        assert "available topics: " in str(e.value) and "/scan (sensor_msgs/msg/LaserScan)" in str(e.value)
        with pytest.raises(TopicNotFound, match="topic '/odom' of type sensor_msgs/msg/LaserScan not found"):
            log.find_topic("scan", "/odom")  # exists, but the wrong type


def test_ambiguous_topic(ros, tmp_path):
    scan = ros.laserscan([1.0, 2.0], 0, "laser")
    p = ros.write_mcap(tmp_path / "two.mcap", [("/front/scan", "sensor_msgs/msg/LaserScan", 0, scan),
                                               ("/rear/scan", "sensor_msgs/msg/LaserScan", 1, scan)])
    with LogReader(p) as log:
        with pytest.raises(AmbiguousTopic) as e:
            log.find_topic("scan")
        assert [t for t, _ in e.value.candidates] == ["/front/scan", "/rear/scan"]
        assert log.find_topic("scan", "/rear/scan") == "/rear/scan"


def test_synthetic_mcap_round_trip(ros, tmp_path):
    msgs = [("/goal_pose", "geometry_msgs/msg/PoseStamped", t, ros.pose_stamped(t, 0, 0, t)) for t in (3, 1, 2)]
    p = ros.write_mcap(tmp_path / "g.mcap", msgs)
    got = list(read_messages(p))
    assert [m.log_time_ns for m in got] == [1, 2, 3]  # time order, not write order
    assert [m.msg.pose.position.x for m in got] == [1.0, 2.0, 3.0]


# ------------------------------------------------------------------ bad input


def test_missing_and_unsupported(tmp_path):
    with pytest.raises(InputNotFound, match="log not found"):
        LogReader(tmp_path / "nope.mcap")
    (tmp_path / "a.txt").write_text("hi")
    with pytest.raises(UnsupportedInput, match="not a log"):
        LogReader(tmp_path / "a.txt")
    (tmp_path / "d").mkdir()
    with pytest.raises(UnsupportedInput, match="0 storage files"):
        LogReader(tmp_path / "d")
    (tmp_path / "e.mcap").write_bytes(b"")
    with pytest.raises(CorruptLog, match="file is empty"):
        LogReader(tmp_path / "e.mcap")


def test_empty_log_has_no_topics(ros, tmp_path):
    p = ros.write_mcap(tmp_path / "empty.mcap", [])
    with LogReader(p) as log:
        assert log.topics() == [] and list(log.messages()) == []
        with pytest.raises(TopicNotFound, match="the log has no topics"):
            log.find_topic("scan")


def _good_mcap(ros, tmp_path) -> bytes:
    msgs = [("/scan", "sensor_msgs/msg/LaserScan", i * 1000, ros.laserscan(np.ones(50), i * 1000, "laser"))
            for i in range(20)]
    return ros.write_mcap(tmp_path / "good.mcap", msgs).read_bytes()


@pytest.mark.parametrize("cut", [0.99, 0.5, 0.1, 8])
def test_truncated_mcap(ros, tmp_path, cut):
    data = _good_mcap(ros, tmp_path)
    p = tmp_path / "cut.mcap"
    p.write_bytes(data[: int(len(data) * cut) if cut < 1 else cut])
    with pytest.raises(CorruptLog) as e:
        with LogReader(p) as log:
            list(log.messages())
    assert "\n" not in str(e.value) and str(p) in str(e.value)


def test_corrupted_mcap_bytes(ros, tmp_path):
    data = bytearray(_good_mcap(ros, tmp_path))
    mid = len(data) // 2
    data[mid : mid + 64] = b"\xff" * 64
    p = tmp_path / "bad.mcap"
    p.write_bytes(bytes(data))
    with pytest.raises(CorruptLog):
        with LogReader(p) as log:
            list(log.messages())


def test_truncated_ros1_bag(shared_data, tmp_path):
    p = tmp_path / "cut.bag"
    p.write_bytes((shared_data / "logs" / "plotjuggler_tilt_laser.bag").read_bytes()[:400_000])
    with pytest.raises(CorruptLog):
        with LogReader(p) as log:
            list(log.messages())


def test_garbage_db3(tmp_path):
    p = tmp_path / "x.db3"
    p.write_bytes(b"SQLite format 3\x00" + b"\x00" * 100)
    with pytest.raises(CorruptLog):
        with LogReader(p) as log:
            list(log.messages())


def test_wrong_schema(ros, tmp_path):
    """A channel whose schema says LaserScan but whose payloads are Strings: a decode error."""
    from mcap.writer import Writer

    text, _ = ros.TS.generate_msgdef("sensor_msgs/msg/LaserScan", ros_version=2)
    p = tmp_path / "wrong.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        sid = w.register_schema(name="sensor_msgs/msg/LaserScan", encoding="ros2msg", data=text.encode())
        cid = w.register_channel(topic="/scan", message_encoding="cdr", schema_id=sid)
        payload = bytes(ros.TS.serialize_cdr(ros.T["std_msgs/msg/String"](data="hello"), "std_msgs/msg/String"))
        w.add_message(channel_id=cid, log_time=1, publish_time=1, data=payload)
        w.finish()
    with pytest.raises(CorruptLog, match="cannot decode a sensor_msgs/msg/LaserScan message on /scan"):
        with LogReader(p) as log:
            list(log.messages())
