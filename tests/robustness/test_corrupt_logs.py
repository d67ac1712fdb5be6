"""Corrupt and hostile logs through the command line: each is one clear error line and exit status 2
(or, where the damage leaves a usable log, a normal answer) — never a traceback or INTERNAL_ERROR.

The base log (tools.fuzzing.small_mcap with a 60 x 60 free OccupancyGrid, TF map -> base_link and a
goal) plans OK; every case damages one thing.
"""

from __future__ import annotations

import io
import struct
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pipeline.mapping", reason="ingestion (pipeline.sources / mapping) not merged yet")

from mcap.reader import make_reader  # noqa: E402

from pipeline.errors import CorruptLog  # noqa: E402
from pipeline.mcap_check import MAX_CHUNK_BYTES, check_mcap, scan_mcap  # noqa: E402
from pipeline.ros_mcap import RosMcapWriter, typestore  # noqa: E402
from pipeline.sources import LogReader  # noqa: E402
from tools.cli import main  # noqa: E402
from tools.fuzzing import _ros_messages, read_and_decode_log, small_mcap  # noqa: E402

T = typestore().types


def cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    status = main(list(args), stdout=out, stderr=err)
    return status, out.getvalue(), err.getvalue()


def plan_log(path: Path, tmp_path: Path, *extra: str) -> tuple[int, str, str]:
    return cli("plan", str(path), "-o", str(tmp_path / "out"), "--force", "--no-rerun", *extra)


def assert_clean_error(status: int, err: str, *words: str, expected_status: int = 2) -> None:
    assert status == expected_status, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("hexpath: error: "), err
    assert "INTERNAL_ERROR" not in err and "Traceback" not in err, err
    for w in words:
        assert w in err, err


def write_log(path: Path, entries: list[tuple[str, str, object, int]]) -> Path:
    """entries: (topic, msgtype, message object or raw CDR bytes, log_time_ns)."""
    with open(path, "wb") as f:
        w = RosMcapWriter(f)
        for topic, msgtype, _, _ in entries:
            w.add_topic(topic, msgtype)
        for topic, _, msg, t in entries:
            (w.write_cdr if isinstance(msg, bytes) else w.write)(topic, msg, t)
        w.finish()
    return path


@pytest.fixture(scope="module")
def base_bytes() -> bytes:
    return small_mcap(map_cells=60, chunk_size=2000)


@pytest.fixture(scope="module")
def chunk_bounds(base_bytes: bytes) -> list[int]:
    reader = make_reader(io.BytesIO(base_bytes))
    idx = reader.get_summary().chunk_indexes
    assert len(idx) >= 3  # small chunks: several boundaries to cut at
    return sorted({b for c in idx for b in (c.chunk_start_offset, c.chunk_start_offset + c.chunk_length)})


@pytest.fixture()
def base_log(tmp_path: Path, base_bytes: bytes) -> Path:
    p = tmp_path / "base.mcap"
    p.write_bytes(base_bytes)
    return p


def test_the_undamaged_log_plans(base_log: Path, tmp_path: Path) -> None:
    status, out, err = plan_log(base_log, tmp_path)
    assert status == 0, err
    assert out.startswith("ok;")


def test_truncated_at_every_chunk_boundary_is_a_corrupt_log(base_bytes: bytes, chunk_bounds: list[int], tmp_path: Path) -> None:
    for cut in chunk_bounds:
        p = tmp_path / f"cut{cut}.mcap"
        p.write_bytes(base_bytes[:cut])
        status, _, err = plan_log(p, tmp_path)
        assert_clean_error(status, err, "INVALID_INPUT", "cannot read log")
        layout = scan_mcap(p)
        assert layout.error and not layout.footer and layout.complete_end <= cut


def test_truncated_at_random_offsets_is_a_corrupt_log(base_bytes: bytes, tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    for cut in sorted(rng.integers(1, len(base_bytes) - 1, 12)):
        p = tmp_path / f"cut{cut}.mcap"
        p.write_bytes(base_bytes[:cut])
        status, _, err = plan_log(p, tmp_path)
        assert_clean_error(status, err, "cannot read log")


def test_flipped_bytes_give_a_plan_or_a_clean_error(base_bytes: bytes, tmp_path: Path) -> None:
    rng = np.random.default_rng(11)
    for k in range(16):
        data = bytearray(base_bytes)
        pos = int(rng.integers(0, len(data)))
        data[pos] ^= 1 << int(rng.integers(0, 8))
        p = tmp_path / f"flip{k}.mcap"
        p.write_bytes(bytes(data))
        status, _, err = plan_log(p, tmp_path)
        if status != 0:
            assert_clean_error(status, err, expected_status=status)
            assert status in (1, 2)


def test_wrong_magic(base_bytes: bytes, tmp_path: Path) -> None:
    p = tmp_path / "magic.mcap"
    p.write_bytes(b"\x89MCAX0\r\n" + base_bytes[8:])
    assert_clean_error(*plan_log(p, tmp_path)[::2], "cannot read log", "bad magic")


def test_not_an_mcap_at_all(tmp_path: Path) -> None:
    p = tmp_path / "text.mcap"
    p.write_text("hello, I am not a log\n")
    assert_clean_error(*plan_log(p, tmp_path)[::2], "cannot read log")


def test_empty_file(tmp_path: Path) -> None:
    p = tmp_path / "empty.mcap"
    p.write_bytes(b"")
    assert_clean_error(*plan_log(p, tmp_path)[::2], "empty")


def test_huge_declared_record_length_is_refused_before_reading(base_bytes: bytes, chunk_bounds: list[int], tmp_path: Path) -> None:
    data = bytearray(base_bytes)
    first_chunk = chunk_bounds[0]
    assert data[first_chunk] == 0x06
    data[first_chunk + 1 : first_chunk + 9] = struct.pack("<Q", 2**40)  # 1 TiB chunk record
    p = tmp_path / "huge.mcap"
    p.write_bytes(bytes(data))
    with pytest.raises(CorruptLog, match="declares 1099511627776 bytes"):
        check_mcap(p)
    assert_clean_error(*plan_log(p, tmp_path)[::2], "declares 1099511627776 bytes")


def test_huge_declared_uncompressed_chunk_size(base_bytes: bytes, chunk_bounds: list[int], tmp_path: Path) -> None:
    data = bytearray(base_bytes)
    at = chunk_bounds[0] + 9 + 16  # opcode, length, start time, end time -> uncompressed_size
    data[at : at + 8] = struct.pack("<Q", MAX_CHUNK_BYTES + 1)
    p = tmp_path / "bomb.mcap"
    p.write_bytes(bytes(data))
    assert_clean_error(*plan_log(p, tmp_path)[::2], "uncompressed bytes")


def test_valid_container_with_undecodable_messages(tmp_path: Path) -> None:
    tf, _, grid, goal = _ros_messages(60)
    p = write_log(tmp_path / "garbage.mcap", [
        (*tf[:2], tf[2], 1), (grid[0], grid[1], b"\x00\x01\x00\x00garbage", 2), (*goal[:2], goal[2], 3)])
    assert_clean_error(*plan_log(p, tmp_path)[::2], "cannot decode a nav_msgs/msg/OccupancyGrid message on /map")


def test_occupancygrid_data_length_mismatch(tmp_path: Path) -> None:
    tf, _, grid, goal = _ros_messages(60)
    g = grid[2]
    bad = T["nav_msgs/msg/OccupancyGrid"](header=g.header, info=g.info, data=np.zeros(100, np.int8))
    p = write_log(tmp_path / "grid.mcap", [(*tf[:2], tf[2], 1), (grid[0], grid[1], bad, 2), (*goal[:2], goal[2], 3)])
    assert_clean_error(*plan_log(p, tmp_path)[::2], "bad nav_msgs/msg/OccupancyGrid message",
                       "data has 100 cells, expected 60x60 = 3600")


@pytest.mark.parametrize("point_step, row_step, words", [(12, 20, "row_step 20 < width 3 x point_step 12"),
                                                          (12, 40, "data has 36 bytes, expected height 1 x row_step 40"),
                                                          (8, 36, "exceeds point_step 8")])
def test_pointcloud2_with_inconsistent_steps(tmp_path: Path, point_step: int, row_step: int, words: str) -> None:
    tf, cloud, _, goal = _ros_messages(60)
    c = cloud[2]
    bad = T["sensor_msgs/msg/PointCloud2"](header=c.header, height=1, width=3, fields=c.fields, is_bigendian=False,
                                           point_step=point_step, row_step=row_step, data=c.data, is_dense=True)
    p = write_log(tmp_path / "cloud.mcap", [(*tf[:2], tf[2], 1), (cloud[0], cloud[1], bad, 2), (*goal[:2], goal[2], 3)])
    assert_clean_error(*plan_log(p, tmp_path, "--start", "0,0", "--goal", "3,3")[::2],
                       "bad sensor_msgs/msg/PointCloud2 message", words)


def _transform(parent: str, child: str, x: float = 5.0) -> object:
    return T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id=parent),
        child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=x, y=5.0, z=0.0),
                                                  rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))


def _tf_log(tmp_path: Path, name: str, transforms: list[object]) -> Path:
    tf, _, grid, goal = _ros_messages(60)
    msg = T["tf2_msgs/msg/TFMessage"](transforms=transforms)
    return write_log(tmp_path / name, [(tf[0], tf[1], msg, 1), (*grid[:2], grid[2], 2), (*goal[:2], goal[2], 3)])


def test_tf_cycle_is_a_clear_no_pose_error(tmp_path: Path) -> None:
    p = _tf_log(tmp_path, "cycle.mcap", [_transform("map", "base_link"), _transform("base_link", "map")])
    assert_clean_error(*plan_log(p, tmp_path)[::2], "NO_POSE", "cycle")


def test_frame_with_two_parents_is_a_clear_no_pose_error(tmp_path: Path) -> None:
    p = _tf_log(tmp_path, "parents.mcap", [_transform("map", "base_link"), _transform("odom", "base_link"),
                                            _transform("map", "odom")])
    assert_clean_error(*plan_log(p, tmp_path)[::2], "NO_POSE", "parents")


def test_disconnected_frames_are_a_clear_no_pose_error(tmp_path: Path) -> None:
    p = _tf_log(tmp_path, "disconnected.mcap", [_transform("odom", "base_link")])
    assert_clean_error(*plan_log(p, tmp_path)[::2], "NO_POSE", "give --start")


def test_non_monotonic_log_times_read_in_time_order(tmp_path: Path) -> None:
    tf, _, grid, goal = _ros_messages(60)
    p = write_log(tmp_path / "backwards.mcap", [(*goal[:2], goal[2], 3_000_000_000), (*grid[:2], grid[2], 2_000_000_000),
                                                (*tf[:2], tf[2], 1_000_000_000)])
    with LogReader(p) as log:
        times = [m.log_time_ns for m in log.messages()]
    assert times == sorted(times)
    status, out, err = plan_log(p, tmp_path)
    assert status == 0 and out.startswith("ok;"), err


def test_fuzz_seed_reads_and_decodes(tmp_path: Path) -> None:
    p = tmp_path / "seed.mcap"
    p.write_bytes(small_mcap(chunk_size=400))
    assert read_and_decode_log(p) == 8


def test_recover_plans_on_the_readable_prefix_and_says_what_was_skipped(base_bytes: bytes, chunk_bounds: list[int],
                                                                        tmp_path: Path) -> None:
    p = tmp_path / "cut.mcap"
    p.write_bytes(base_bytes[: chunk_bounds[-1] + 5])  # every chunk, then a few bytes of the next record
    before = p.read_bytes()
    status, _, err = plan_log(p, tmp_path)
    assert_clean_error(status, err, "(hexpath plan --recover reads them)")
    status, out, err = plan_log(p, tmp_path, "--recover")
    assert status == 0 and out.startswith("ok;"), err
    (line,) = err.splitlines()
    assert line.startswith("hexpath: warning: recovered ") and f"skipped {len(before) - chunk_bounds[-1]} bytes" in line
    assert p.read_bytes() == before
    doc = (tmp_path / "out" / "cut.plan.json").read_text()
    assert '"recovered"' in doc


def test_recover_with_no_complete_chunk_is_a_clean_error(base_bytes: bytes, chunk_bounds: list[int], tmp_path: Path) -> None:
    p = tmp_path / "head.mcap"
    p.write_bytes(base_bytes[: chunk_bounds[0] + 3])
    assert_clean_error(*plan_log(p, tmp_path, "--recover")[::2], "no complete chunk to recover")


def test_recover_on_a_whole_log_reads_it_as_usual(base_log: Path, tmp_path: Path) -> None:
    status, out, err = plan_log(base_log, tmp_path, "--recover")
    assert status == 0 and err == "" and out.startswith("ok;")


def test_batch_recover_passes_the_option_to_each_plan(base_bytes: bytes, chunk_bounds: list[int], tmp_path: Path) -> None:
    p = tmp_path / "in" / "cut.mcap"
    p.parent.mkdir()
    p.write_bytes(base_bytes[: chunk_bounds[-1] + 5])
    status, _, err = cli("batch", str(p), "-o", str(tmp_path / "out"), "--no-rerun", "--recover")
    assert status == 0, err
    (doc,) = (tmp_path / "out").rglob("cut.plan.json")
    assert '"recovered"' in doc.read_text()
