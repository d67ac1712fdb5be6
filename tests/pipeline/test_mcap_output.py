"""Output MCAP round trips: input copied unchanged, plan topics decode and match, metadata, safety."""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from hexgrid import CellState
from pipeline.errors import CorruptLog, InputNotFound, OutputExists, OutputIsInput, UnsupportedInput
from pipeline.mcap_output import (
    GRID_PATH_TOPIC,
    HEX_GRID_TOPIC,
    METADATA_NAME,
    PATH_TOPIC,
    SEARCH_TOPIC,
    MCAPOutput,
    file_sha256,
)
from pipeline.ros_mcap import RosMcapWriter, typestore
from planner.results import TRACE_COLOURS, TraceState
from tests.pipeline.handmade import CELLS, CONFIG, LAYOUT, make_failed_plan, make_plan

NEW_TOPICS = {PATH_TOPIC, GRID_PATH_TOPIC, HEX_GRID_TOPIC, SEARCH_TOPIC}
T0 = 1_700_000_000_000_000_000
SEC = 1_000_000_000


def _write_synthetic(path: Path, n: int = 30) -> None:
    """A small ROS 2 MCAP: poses, strings, a latched map-like topic, a metadata record, a JSON
    channel without schema and an attachment (everything the copy must carry over)."""
    ts = typestore()
    Time = ts.types["builtin_interfaces/msg/Time"]
    Header = ts.types["std_msgs/msg/Header"]
    String = ts.types["std_msgs/msg/String"]
    with open(path, "wb") as f:
        w = RosMcapWriter(f)
        w.add_topic("/pose", "geometry_msgs/msg/PoseStamped")
        w.add_topic("/status", "std_msgs/msg/String")
        w.add_topic("/latched", "std_msgs/msg/String", latched=True)
        w.add_topic("/never", "std_msgs/msg/String")  # a channel without messages
        raw_json = w.raw.register_channel(topic="/json", message_encoding="json", schema_id=0)
        Pose = ts.types["geometry_msgs/msg/Pose"]
        Point = ts.types["geometry_msgs/msg/Point"]
        Quat = ts.types["geometry_msgs/msg/Quaternion"]
        PoseStamped = ts.types["geometry_msgs/msg/PoseStamped"]
        w.write("/latched", String(data="hello"), T0)
        for i in range(n):
            t = T0 + i * SEC // 10
            hdr = Header(stamp=Time(sec=t // SEC, nanosec=t % SEC), frame_id="map")
            w.write("/pose", PoseStamped(header=hdr, pose=Pose(position=Point(x=i * 0.1, y=0.0, z=0.0),
                                                              orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0))),
                    t, publish_time_ns=t + 7)
            if i % 3 == 0:
                w.write("/status", String(data=f"tick {i}"), t)
                w.raw.add_message(channel_id=raw_json, log_time=t, publish_time=t, sequence=i,
                                  data=json.dumps({"i": i}).encode())
        w.add_metadata("recorder", {"who": "test"})
        w.raw.add_attachment(create_time=T0, log_time=T0, name="calib.txt", media_type="text/plain",
                             data=b"k1=0.1")
        w.finish()


def _raw(path: Path, exclude_new: bool = True):
    """Messages (topic, log, publish, sequence, bytes) in file order, channels, schemas, metadata."""
    with open(path, "rb") as f:
        r = make_reader(f)
        msgs = [
            (c.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
            for s, c, m in r.iter_messages(log_time_order=False)
            if not (exclude_new and c.topic in NEW_TOPICS)
        ]
        summary = r.get_summary()
        channels = {c.topic: (c.message_encoding, dict(c.metadata),
                              None if c.schema_id == 0 else summary.schemas[c.schema_id].name,
                              None if c.schema_id == 0 else bytes(summary.schemas[c.schema_id].data))
                    for c in summary.channels.values()}
        metadata = {m.name: dict(m.metadata) for m in r.iter_metadata()}
        attachments = [(a.name, bytes(a.data)) for a in r.iter_attachments()]
    return msgs, channels, metadata, attachments


def _decoded(path: Path, topic: str):
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        conns = [c for c in r.connections if c.topic == topic]
        return [(t, r.deserialize(d, c.msgtype)) for c, t, d in r.messages(connections=conns)]


@pytest.fixture
def synthetic(tmp_path) -> Path:
    p = tmp_path / "in" / "log.mcap"
    p.parent.mkdir()
    _write_synthetic(p)
    return p


def _write_output(inp: Path, out: Path, times=(T0 + SEC,), plans=None, **kw) -> Path:
    plans = plans or [make_plan()] * len(times)
    with MCAPOutput(out, inp, config=CONFIG, **kw) as o:
        for plan, t in zip(plans, times):
            o.add_plan(plan, t)
    return out


def test_input_copied_unchanged(synthetic, tmp_path):
    out = _write_output(synthetic, tmp_path / "out.mcap")
    msgs_in, ch_in, md_in, att_in = _raw(synthetic)
    msgs_out, ch_out, md_out, att_out = _raw(out)
    assert sorted(msgs_out) == sorted(msgs_in) and len(msgs_in) == 1 + 30 + 10 + 10
    for topic, spec in ch_in.items():
        assert ch_out[topic] == spec  # encoding, channel metadata (QoS), schema name and text
    assert "/never" in ch_out
    assert md_out["recorder"] == md_in["recorder"]
    assert att_out == att_in


def test_new_topics_decode_and_match_the_plan(synthetic, tmp_path):
    plan = make_plan()
    t = T0 + SEC
    out = _write_output(synthetic, tmp_path / "out.mcap", times=[t], plans=[plan])
    ((tp, path),) = _decoded(out, PATH_TOPIC)
    assert tp == t and path.header.frame_id == "map"
    assert path.header.stamp.sec * SEC + path.header.stamp.nanosec == t
    sp = plan.smooth
    assert len(path.poses) == len(sp.s)
    xy = np.array([[p.pose.position.x, p.pose.position.y] for p in path.poses])
    np.testing.assert_allclose(xy, np.column_stack([sp.x, sp.y]))
    yaw = np.array([2 * math.atan2(p.pose.orientation.z, p.pose.orientation.w) for p in path.poses])
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw - sp.yaw))), 0, atol=1e-12)

    ((_, grid_path),) = _decoded(out, GRID_PATH_TOPIC)
    centres = np.array([[p.pose.position.x, p.pose.position.y] for p in grid_path.poses])
    np.testing.assert_allclose(centres, LAYOUT.cell_to_world(CELLS))

    ((_, hexes),) = _decoded(out, HEX_GRID_TOPIC)
    Marker = typestore().types["visualization_msgs/msg/Marker"]
    assert hexes.markers[0].action == Marker.DELETEALL
    by_ns = {m.ns: m for m in hexes.markers[1:]}
    states = plan.grid.states
    expected = {"hex/free": (states == CellState.FREE).sum(), "hex/occupied": (states == CellState.OCCUPIED).sum(),
                "hex/unknown": (states == CellState.UNKNOWN).sum()}  # OUTSIDE cells are not drawn
    assert {ns: len(m.points) // 12 for ns, m in by_ns.items()} == expected
    assert all(m.type == Marker.TRIANGLE_LIST for m in by_ns.values())
    free = by_ns["hex/free"].color
    assert (round(free.r * 255), round(free.g * 255), round(free.b * 255)) == tuple(TRACE_COLOURS[TraceState.FREE])

    ((_, search),) = _decoded(out, SEARCH_TOPIC)
    s_ns = {m.ns: m for m in search.markers[1:]}
    cs = plan.search.trace.cell_states
    assert len(s_ns["search/closed"].points) // 12 == (cs == TraceState.CLOSED).sum()
    assert len(s_ns["search/dead"].points) // 12 == 1
    gp = s_ns["grid_path"]
    assert gp.type == Marker.LINE_STRIP and len(gp.points) == len(CELLS)
    start = s_ns["start"]
    assert start.type == Marker.ARROW
    assert (start.pose.position.x, start.pose.position.y) == (plan.start.pose.x, plan.start.pose.y)
    assert round(start.color.r * 255) == TRACE_COLOURS[TraceState.START][0]
    assert s_ns["goal"].type == Marker.ARROW
    assert len(s_ns["search/parents"].points) == 2 * len(plan.search.trace.arrows)


def test_metadata_record_and_latched_qos(synthetic, tmp_path):
    plan = make_plan()
    out = _write_output(synthetic, tmp_path / "out.mcap", plans=[plan])
    _, channels, metadata, _ = _raw(out, exclude_new=False)
    md = metadata[METADATA_NAME]
    assert json.loads(md["config"]) == CONFIG
    assert md["input_sha256"] == hashlib.sha256(synthetic.read_bytes()).hexdigest()
    assert json.loads(md["certificate"]) == json.loads(json.dumps(plan.certificate.as_dict()))
    versions = json.loads(md["versions"])
    assert {"python", "numpy", "mcap", "rosbags", "rerun-sdk"} <= set(versions)
    for topic in NEW_TOPICS:
        qos = channels[topic][1]["offered_qos_profiles"]
        assert "durability: 1" in qos  # transient local: ros2 bag play republishes it latched
    assert channels[PATH_TOPIC][2] == "nav_msgs/msg/Path"
    assert "MSG: geometry_msgs/PoseStamped" in channels[PATH_TOPIC][3].decode()


def test_replay_many_plans_in_log_time_order(synthetic, tmp_path):
    times = [T0 + k * SEC // 3 for k in range(1, 9)]
    plans = [make_plan() if k % 2 else make_failed_plan() for k in range(len(times))]
    out = _write_output(synthetic, tmp_path / "out.mcap", times=times, plans=plans)
    msgs, *_ = _raw(out, exclude_new=False)
    log_times = [m[1] for m in msgs]
    assert log_times == sorted(log_times)  # merged into the input stream, not appended
    paths = _decoded(out, PATH_TOPIC)
    assert [t for t, _ in paths] == times
    assert [len(p.poses) for _, p in paths] == [0 if k % 2 == 0 else len(plans[1].smooth.s)
                                               for k in range(len(times))]
    md = _raw(out)[2][METADATA_NAME]
    assert [p["status"] for p in json.loads(md["plans"])] == [p.status.value for p in plans]
    assert sorted(m for m in msgs if m[0] not in NEW_TOPICS) == sorted(_raw(synthetic)[0])


def test_input_untouched_and_never_the_output(synthetic, tmp_path):
    os.chmod(synthetic, 0o444)
    before = (synthetic.read_bytes(), synthetic.stat().st_mtime_ns)
    _write_output(synthetic, tmp_path / "out.mcap")
    assert (synthetic.read_bytes(), synthetic.stat().st_mtime_ns) == before
    with pytest.raises(OutputIsInput):
        MCAPOutput(synthetic, synthetic, force=True)
    assert (synthetic.read_bytes(), synthetic.stat().st_mtime_ns) == before


def test_existing_output_needs_force(synthetic, tmp_path):
    out = tmp_path / "out.mcap"
    out.write_bytes(b"old")
    with pytest.raises(OutputExists):
        MCAPOutput(out, synthetic)
    assert out.read_bytes() == b"old"
    _write_output(synthetic, out, force=True)
    assert _raw(out)[0] and out.read_bytes()[:8] == b"\x89MCAP0\r\n"


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_failure_mid_write_leaves_nothing(synthetic, tmp_path, exc):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    with pytest.raises(exc):
        with MCAPOutput(out_dir / "out.mcap", synthetic) as o:
            o.add_plan(make_plan(), T0 + SEC)
            raise exc()
    assert list(out_dir.iterdir()) == []


def test_bad_plan_mid_write_leaves_nothing(synthetic, tmp_path):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    with pytest.raises(Exception):
        with MCAPOutput(out_dir / "out.mcap", synthetic) as o:
            o.add_plan(make_plan(), 2**63)  # a stamp that does not fit builtin_interfaces/Time
    assert list(out_dir.iterdir()) == []


def test_unsupported_missing_and_corrupt_input(tmp_path):
    junk = tmp_path / "notes.txt"
    junk.write_text("not a log")
    with pytest.raises(UnsupportedInput) as err:
        MCAPOutput(tmp_path / "out.mcap", junk)
    assert err.value.path == junk and "notes.txt" in str(err.value)
    with pytest.raises(InputNotFound) as missing:
        MCAPOutput(tmp_path / "out.mcap", tmp_path / "missing.mcap")
    assert missing.value.path == tmp_path / "missing.mcap"
    corrupt = tmp_path / "corrupt.bag"
    corrupt.write_bytes(b"#ROSBAG V2.0\n" + b"\0" * 50)
    with pytest.raises(CorruptLog) as bad:
        MCAPOutput(tmp_path / "out.mcap", corrupt)
    assert bad.value.exit_code == 2 and "\n" not in str(bad.value)
    good = tmp_path / "good.mcap"
    _write_synthetic(good)
    truncated = tmp_path / "truncated.mcap"  # a recorder that died: no summary, cut mid-chunk
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size * 2 // 3])
    with pytest.raises(CorruptLog):
        with MCAPOutput(tmp_path / "out.mcap", truncated) as o:
            o.add_plan(make_plan(), T0 + SEC)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["corrupt.bag", "good.mcap", "notes.txt", "truncated.mcap"]


def test_without_input_writes_only_plan_topics(tmp_path):
    out = tmp_path / "plan.mcap"
    with MCAPOutput(out, None, config=CONFIG) as o:
        o.add_plan(make_plan(), T0)
    msgs, *_ = _raw(out, exclude_new=False)
    assert sorted(m[0] for m in msgs) == sorted(NEW_TOPICS)


# --- real logs ----------------------------------------------------------------------------------


def _rosbags_raw(path: Path):
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        return sorted((c.topic, t, bytes(d)) for c, t, d in r.messages()
                      if c.topic not in NEW_TOPICS)


def test_real_mcap_copied_byte_for_byte(shared_data, tmp_path):
    inp = shared_data / "logs" / "reductstore_nissan_demo.mcap"
    if not inp.exists():
        pytest.skip("reductstore_nissan_demo.mcap absent")
    before = inp.stat().st_mtime_ns
    out = _write_output(inp, tmp_path / "out.mcap", times=[1769165016000000000])
    a, ch_a, md_a, _ = _raw(inp)
    b, ch_b, md_b, _ = _raw(out)
    assert sorted(a) == sorted(b) and len(a) == 3513
    assert all(ch_b[t] == spec for t, spec in ch_a.items())
    assert all(md_b[k] == v for k, v in md_a.items())
    assert _rosbags_raw(out) == _rosbags_raw(inp)
    assert inp.stat().st_mtime_ns == before


def test_real_db3_copied_as_cdr(shared_data, tmp_path):
    inp = shared_data / "logs" / "macfirst_floor_take_2_0.db3"
    if not inp.exists():
        pytest.skip("macfirst_floor_take_2_0.db3 absent")
    out = _write_output(inp, tmp_path / "out.mcap", times=[1663967380000000000])
    copied = _rosbags_raw(out)
    assert copied == _rosbags_raw(inp) and len(copied) == 2425
    ((_, scan),) = _decoded(out, "/scan")[:1]
    assert len(scan.ranges) == 720 and scan.header.frame_id == "rplidar_link"


def test_real_ros1_bag_converted(shared_data, tmp_path):
    inp = shared_data / "logs" / "plotjuggler_tilt_laser.bag"
    if not inp.exists():
        pytest.skip("plotjuggler_tilt_laser.bag absent")
    out = _write_output(inp, tmp_path / "out.mcap", times=[0])
    with AnyReader([inp]) as r:
        counts_in = {c.topic: c.msgcount for c in r.connections}
        first_imu = next(r.deserialize(d, c.msgtype) for c, _, d in r.messages()
                         if c.topic == "/imu_data")
    with AnyReader([out], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        counts_out = {c.topic: c.msgcount for c in r.connections if c.topic not in NEW_TOPICS}
        types = {c.topic: c.msgtype for c in r.connections}
        decoded = {}
        for c in r.connections:  # the first message of every topic
            _, _, d = next(r.messages(connections=[c]))
            decoded[c.topic] = r.deserialize(d, c.msgtype)
    assert counts_out == counts_in
    assert types["/tf"] == "tf2_msgs/msg/TFMessage"  # the ROS 1 tf/tfMessage rename
    imu = _decoded(out, "/imu_data")[0][1]
    assert imu.header.frame_id == first_imu.header.frame_id
    assert imu.header.stamp.sec == first_imu.header.stamp.sec
    np.testing.assert_array_equal(imu.orientation_covariance, first_imu.orientation_covariance)
    assert set(decoded) >= set(counts_in)  # every topic decodes, custom xsens types included


# --- rerun's checker ----------------------------------------------------------------------------


def _rerun_binary() -> str | None:
    cand = Path(sys.executable).with_name("rerun")
    return str(cand) if cand.exists() else shutil.which("rerun")


def test_rerun_mcap_check_passes(synthetic, tmp_path):
    exe = _rerun_binary()
    if exe is None:
        pytest.skip("no rerun binary")
    env = {**os.environ, "RERUN_ANALYTICS": "false"}
    probe = subprocess.run([exe, "mcap", "check", "--help"], capture_output=True, text=True, env=env,
                           timeout=60)
    if probe.returncode != 0:
        pytest.skip("this rerun has no `mcap check`")
    times = [T0 + k * SEC // 2 for k in range(1, 5)]
    out = _write_output(synthetic, tmp_path / "out.mcap", times=times)
    res = subprocess.run([exe, "mcap", "check", str(out)], capture_output=True, text=True, env=env,
                         timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    rows = {cols[3]: cols[0] for cols in (line.split() for line in res.stdout.splitlines())
            if len(cols) >= 5 and cols[1].isdigit()}  # Status ID Chunks Topic Issues
    assert {t: rows.get(t) for t in NEW_TOPICS | {"/pose", "/status"}} == dict.fromkeys(
        NEW_TOPICS | {"/pose", "/status"}, "ok")


def test_marker_splice_equals_plain_serialisation():
    """The fast MarkerArray encoder gives exactly rosbags' bytes (independent oracle)."""
    import dataclasses

    from pipeline import mcap_output as mo

    ts = typestore()
    point = ts.types["geometry_msgs/msg/Point"]
    rng = np.random.default_rng(1)
    specs = [mo._delete_all(T0)]
    for n, ns in ((5, "a"), (0, "b"), (1, "c"), (37, "dd")):  # varied lengths shift alignment
        specs.append(mo._marker(T0, ns, "TRIANGLE_LIST", (1, 2, 3), points=rng.normal(size=(n, 3))))
    full = [dataclasses.replace(m, points=[point(*p) for p in pts.tolist()]) for m, pts in specs]
    expected = bytes(ts.serialize_cdr(ts.types["visualization_msgs/msg/MarkerArray"](markers=full),
                                      "visualization_msgs/msg/MarkerArray"))
    assert mo._markers_cdr(specs) == expected


def test_output_compression_follows_the_mcap_input(synthetic, tmp_path):
    def compressions(path):
        with open(path, "rb") as f:
            return {c.compression for c in make_reader(f).get_summary().chunk_indexes}

    assert compressions(synthetic) == {"zstd"}
    assert compressions(_write_output(synthetic, tmp_path / "a.mcap")) == {"zstd"}
    plain = tmp_path / "plain.mcap"
    _write_output(synthetic, plain, compression=CompressionType.NONE)
    assert compressions(plain) == {""}
    assert compressions(_write_output(plain, tmp_path / "b.mcap")) == {""}


def test_reprocessing_an_output_replaces_its_plan_topics(synthetic, tmp_path):
    first = _write_output(synthetic, tmp_path / "first.mcap", times=[T0 + SEC, T0 + 2 * SEC])
    second = _write_output(first, tmp_path / "second.mcap", times=[T0 + 3 * SEC])
    msgs, channels, metadata, _ = _raw(second, exclude_new=False)
    assert sorted(m for m in msgs if m[0] not in NEW_TOPICS) == sorted(_raw(synthetic)[0])
    assert sum(m[0] == PATH_TOPIC for m in msgs) == 1
    with open(second, "rb") as f:
        topics = [c.topic for c in make_reader(f).get_summary().channels.values()]
    assert sorted(topics) == sorted(set(topics))  # one channel per topic
    assert len(json.loads(metadata[METADATA_NAME]["plans"])) == 1


def test_failed_plan_publishes_no_path_but_shows_its_search(synthetic, tmp_path):
    import dataclasses

    from planner.results import Status

    bad = dataclasses.replace(make_plan(), status=Status.SMOOTHING_FAILED, message="corridor too tight")
    out = _write_output(synthetic, tmp_path / "out.mcap", plans=[bad])
    assert [len(p.poses) for _, p in _decoded(out, PATH_TOPIC)] == [0]
    assert [len(p.poses) for _, p in _decoded(out, GRID_PATH_TOPIC)] == [0]
    ((_, search),) = _decoded(out, SEARCH_TOPIC)
    assert "grid_path" in {m.ns for m in search.markers}
    md = _raw(out)[2][METADATA_NAME]
    assert json.loads(md["plans"])[0]["status"] == "SMOOTHING_FAILED"


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 9), min_size=1, max_size=5), st.text(max_size=5))
def test_marker_splice_property(lengths, ns):
    import dataclasses

    from pipeline import mcap_output as mo

    ts = typestore()
    point = ts.types["geometry_msgs/msg/Point"]
    specs = [mo._marker(T0 + n, ns * k, "LINE_LIST", (k, 0, 0), points=np.arange(3 * n, dtype=float).reshape(n, 3))
             for k, n in enumerate(lengths)]
    full = [dataclasses.replace(m, points=[point(*p) for p in pts.tolist()]) for m, pts in specs]
    expected = bytes(ts.serialize_cdr(ts.types["visualization_msgs/msg/MarkerArray"](markers=full),
                                      "visualization_msgs/msg/MarkerArray"))
    assert mo._markers_cdr(specs) == expected


def test_rosbag2_folder_keeps_qos_and_bytes(tmp_path):
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2 import Writer as Bag2Writer

    ts = typestore()
    forever = QosTime(sec=2147483647, nsec=4294967295)
    latched = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                  forever, forever, QosLiveliness.AUTOMATIC, forever, False)
    bag = tmp_path / "bag"
    with Bag2Writer(bag, version=8) as w:
        c_map = w.add_connection("/map_info", "std_msgs/msg/String", typestore=ts, offered_qos_profiles=[latched])
        c_n = w.add_connection("/count", "std_msgs/msg/Int32", typestore=ts)
        w.write(c_map, T0, bytes(ts.serialize_cdr(ts.types["std_msgs/msg/String"](data="m"), "std_msgs/msg/String")))
        for i in range(5):
            w.write(c_n, T0 + i, bytes(ts.serialize_cdr(ts.types["std_msgs/msg/Int32"](data=i), "std_msgs/msg/Int32")))
    out = _write_output(bag, tmp_path / "out.mcap", times=[T0 + 2])
    assert _rosbags_raw(out) == _rosbags_raw(bag)
    _, channels, metadata, _ = _raw(out)
    assert "durability: 1" in channels["/map_info"][1]["offered_qos_profiles"]
    assert "offered_qos_profiles" not in channels["/count"][1]
    assert metadata[METADATA_NAME]["input_sha256"] == file_sha256(bag)
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(bag.iterdir()))).hexdigest()
    assert file_sha256(bag) == digest  # a folder hashes its files in name order
