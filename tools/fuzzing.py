"""Fuzz targets and input generators for hexpath's parsers and decoders (tests and tools/fuzz_long.py).

Each ``*_target`` takes one generated input and either returns (the input was accepted) or raises
one of the errors in :data:`ALLOWED` for that target; anything else is a robustness bug (the CLI
would print INTERNAL_ERROR). The generators are hypothesis strategies, so the CI tests
(``tests/robustness/test_fuzz_*.py``, small ``max_examples``) and the long run (thousands of
examples per target) explore the same input space.

Targets and the errors they may raise:

- ``hexmap``: :func:`hexgrid.parse_hexmap` on text -> ``HexmapParseError`` only;
- ``map_yaml``: :func:`pipeline.maps.read_map_yaml` on a yaml + PGM pair -> ``PipelineError``
  (``MapFormatError``, ``InputNotFound``);
- ``pointcloud2`` / ``occupancygrid``: :mod:`pipeline.messages` decoders on messages with random
  sizes, steps, fields, endianness and data lengths -> ``MessageFormatError`` only;
- ``mcap``: :class:`pipeline.sources.LogReader` over a small valid MCAP with random byte flips,
  truncations and inserted garbage, every message read and decoded -> ``PipelineError``.

Memory: a declared size must be checked against the actual buffer before anything is allocated,
so :func:`run_one` also fails an input whose Python-heap peak (tracemalloc, which numpy reports
to) exceeds :data:`ALLOC_CAP_BYTES` beyond its own size.
"""

from __future__ import annotations

import io
import tempfile
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
from hypothesis import strategies as st

from hexgrid import HexmapParseError, parse_hexmap

#: What one fuzz input may allocate beyond its own bytes (declared sizes are never trusted).
ALLOC_CAP_BYTES = 64 * 1024 * 1024

VALID_HEXMAP = "type hex-axial\nr_c 1.0\nheight 3\nwidth 4\nmap\n..@.\n.?#.\nT...\n"


# --------------------------------------------------------------------------- mutations


@st.composite
def mutated_bytes(draw: st.DrawFn, seed: bytes, max_edits: int = 8) -> bytes:
    """``seed`` with a few random edits: byte flips, truncation, deletion, insertion, duplication,
    and 32/64-bit fields overwritten with extreme values (huge declared lengths)."""
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, max_edits))):
        op = draw(st.sampled_from(["flip", "set", "truncate", "delete", "insert", "duplicate", "huge"]))
        n = len(data)
        pos = draw(st.integers(0, max(n - 1, 0)))
        if op == "flip" and n:
            data[pos] ^= 1 << draw(st.integers(0, 7))
        elif op == "set" and n:
            data[pos] = draw(st.integers(0, 255))
        elif op == "truncate":
            del data[pos:]
        elif op == "delete" and n:
            del data[pos : pos + draw(st.integers(1, 16))]
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=16))
        elif op == "duplicate" and n:
            data[pos:pos] = data[pos : pos + draw(st.integers(1, 64))]
        elif op == "huge" and n >= 8:
            width = draw(st.sampled_from([4, 8]))
            at = min(pos, n - width)
            value = draw(st.sampled_from([2**31 - 1, 2**32 - 1, 2**63 - 1, 2**64 - 1, 2**40, 0]))
            data[at : at + width] = (value % (1 << (8 * width))).to_bytes(width, "little")
    return bytes(data)


# --------------------------------------------------------------------------- .hexmap

_HEX_WORDS = ["type", "hex-axial", "r_c", "height", "width", "map", "1.0", "0", "-1", "1e308", "nan",
              "inf", "99999999999", "3", "4", "..@.", ".?#.", "T...", "\t", " ", "\n", "\r\n", "\x00", "é"]


def hexmap_texts() -> st.SearchStrategy[str]:
    """Mutations of a valid .hexmap, sequences of its words, and arbitrary text."""
    mutated = mutated_bytes(VALID_HEXMAP.encode()).map(lambda b: b.decode("utf-8", "replace"))
    words = st.lists(st.sampled_from(_HEX_WORDS), max_size=40).map("".join)
    headers = st.builds(
        lambda rc, h, w, body: f"type hex-axial\nr_c {rc}\nheight {h}\nwidth {w}\nmap\n{body}",
        st.sampled_from(["1.0", "0", "-2", "nan", "inf", "1e-320", "abc", ""]),
        st.sampled_from(["3", "0", "-3", "+3", "3.0", "0x3", "99999999999999", "٣"]),
        st.sampled_from(["4", "0", "-4", "4 4", "99999999999999", "²"]),
        st.text(alphabet=".@#T?x \n\r\t", max_size=40),
    )
    return st.one_of(mutated, words, headers, st.text(max_size=200))


def hexmap_target(text: str) -> None:
    parse_hexmap(text)


# --------------------------------------------------------------------------- map_server yaml + PGM

_YAML_LINES = ["image: map.pgm", "image: missing.pgm", "image: ''", "image: /", "resolution: 0.05",
               "resolution: 0", "resolution: -1", "resolution: .nan", "resolution: 1e400",
               "origin: [0.0, 0.0, 0.0]", "origin: [1, 2]", "origin: [a, b, c]", "origin: [1e308, -1e308, 0]",
               "origin: [", "negate: 0", "negate: 2", "occupied_thresh: 0.65", "free_thresh: 0.196",
               "free_thresh: 0.9", "mode: trinary", "mode: scale", "mode: raw", "mode: bogus",
               "# comment", "  indented: 1", "key", "key: {a: 1}", "image: map.pgm", "", ":"]


def _pgm(width: int, height: int, maxval: int, magic: bytes, pixels: bytes) -> bytes:
    return magic + f"\n# c\n{width} {height}\n{maxval}\n".encode() + pixels


def map_yaml_inputs() -> st.SearchStrategy[tuple[str, bytes]]:
    """(yaml text, PGM bytes) pairs: valid maps, random key lines, mutated PGM headers and data."""
    valid_yaml = "image: map.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n" \
                 "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    yaml = st.one_of(
        st.just(valid_yaml),
        mutated_bytes(valid_yaml.encode()).map(lambda b: b.decode("utf-8", "replace")),
        st.lists(st.sampled_from(_YAML_LINES), max_size=12).map("\n".join),
    )
    pgm = st.builds(
        _pgm,
        st.sampled_from([1, 3, 0, -1, 2**31, 2**40]),
        st.sampled_from([1, 2, 0, 2**31, 2**40]),
        st.sampled_from([255, 65535, 0, 65536, 1]),
        st.sampled_from([b"P5", b"P2", b"P6", b"P3", b"P7", b"XX"]),
        st.binary(max_size=24),
    )
    valid_pgm = _pgm(3, 2, 255, b"P5", bytes([0, 254, 205, 0, 254, 205]))
    return st.tuples(yaml, st.one_of(pgm, mutated_bytes(valid_pgm), st.binary(max_size=64)))


def map_yaml_target(item: tuple[str, bytes]) -> None:
    from pipeline.maps import read_map_yaml

    text, pgm = item
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "map.yaml").write_text(text, encoding="utf-8", errors="replace")
        (Path(d) / "map.pgm").write_bytes(pgm)
        read_map_yaml(Path(d) / "map.yaml")


# --------------------------------------------------------------------------- PointCloud2

_U32 = st.one_of(st.integers(0, 64), st.sampled_from([2**31 - 1, 2**31, 2**32 - 1, 2**40]))


@st.composite
def pointcloud2_messages(draw: st.DrawFn) -> Any:
    """Duck-typed PointCloud2 objects with random layouts: sizes and steps (often inconsistent,
    sometimes huge), fields with random names, offsets and datatypes, both byte orders, random
    data lengths."""
    names = st.sampled_from(["x", "y", "z", "intensity", "x", ""])
    fields = draw(st.lists(
        st.builds(SimpleNamespace, name=names,
                  offset=st.one_of(st.integers(0, 40), st.sampled_from([2**31, 2**32 - 1])),
                  datatype=st.one_of(st.integers(0, 9), st.just(255)), count=st.integers(0, 2)),
        max_size=6,
    ))
    if draw(st.booleans()):  # often a plausible xyz layout, so decoding gets past the field checks
        size = draw(st.sampled_from([4, 8]))
        fields = [SimpleNamespace(name=n, offset=i * size, datatype=7 if size == 4 else 8, count=1)
                  for i, n in enumerate("xyz")] + fields
    height, width, point_step = draw(_U32), draw(_U32), draw(_U32)
    if draw(st.booleans()):
        row_step = width * point_step + draw(st.integers(0, 8))
    else:
        row_step = draw(_U32)
    if draw(st.booleans()) and height * row_step <= 4096:
        nbytes = height * row_step + draw(st.sampled_from([0, 0, 0, -1, 1]))
    else:
        nbytes = draw(st.integers(0, 512))
    data = np.frombuffer(draw(st.binary(min_size=max(nbytes, 0), max_size=max(nbytes, 0))), dtype=np.uint8)
    return SimpleNamespace(height=height, width=width, fields=fields, is_bigendian=draw(st.booleans()),
                           point_step=point_step, row_step=row_step, data=data, is_dense=draw(st.booleans()))


def pointcloud2_target(msg: Any) -> None:
    from pipeline.messages import decode_pointcloud2

    pts = decode_pointcloud2(msg)
    assert pts.ndim == 2 and pts.shape[1] == 3 and pts.dtype == np.float64
    assert np.isfinite(pts).all()
    assert len(pts) <= max(msg.height * msg.width, 0)


# --------------------------------------------------------------------------- OccupancyGrid

_FLOATS = st.one_of(st.floats(-1e6, 1e6), st.sampled_from([0.0, -0.0, float("nan"), float("inf"), -float("inf"), 1e308, 5e-324]))


@st.composite
def occupancygrid_messages(draw: st.DrawFn) -> Any:
    """Duck-typed OccupancyGrid objects: random width/height (often not matching the data),
    resolutions and origins including NaN/inf/zero, int8 data of random length."""
    width, height = draw(_U32), draw(_U32)
    if draw(st.booleans()) and width * height <= 4096:
        n = width * height + draw(st.sampled_from([0, 0, 0, -1, 1]))
    else:
        n = draw(st.integers(0, 256))
    data = np.frombuffer(draw(st.binary(min_size=max(n, 0), max_size=max(n, 0))), dtype=np.int8)
    pos = SimpleNamespace(x=draw(_FLOATS), y=draw(_FLOATS), z=draw(_FLOATS))
    quat = SimpleNamespace(x=draw(_FLOATS), y=draw(_FLOATS), z=draw(_FLOATS), w=draw(_FLOATS))
    info = SimpleNamespace(width=width, height=height, resolution=draw(st.one_of(st.just(0.05), _FLOATS)),
                           origin=SimpleNamespace(position=pos, orientation=quat))
    return SimpleNamespace(info=info, data=data)


def occupancygrid_target(msg: Any) -> None:
    from pipeline.messages import decode_occupancygrid

    raster = decode_occupancygrid(msg)
    assert raster.states.shape == (msg.info.height, msg.info.width)


# --------------------------------------------------------------------------- MCAP logs


def _ros_messages(map_cells: int = 0):
    """A few messages of every kind hexpath reads, as rosbags objects. ``map_cells`` > 0: a free
    square OccupancyGrid of that many 0.5 m cells per side, the vehicle (TF map -> base_link) at
    20 % and the goal at 80 % of its diagonal, heading along +x; 0: a tiny 4x3 mixed grid."""
    from pipeline.ros_mcap import typestore

    ts = typestore()
    T = ts.types
    Time = T["builtin_interfaces/msg/Time"]
    Header = T["std_msgs/msg/Header"]
    hdr = lambda frame, sec: Header(stamp=Time(sec=sec, nanosec=0), frame_id=frame)  # noqa: E731
    Vec3, Quat = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    Point, Pose = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Pose"]
    PF = T["sensor_msgs/msg/PointField"]
    pts = np.array([[1, 2, 0.5], [3, -1, 0.2], [-2, 4, 1.0]], dtype=np.float32)
    cloud = T["sensor_msgs/msg/PointCloud2"](
        header=hdr("base_link", 1), height=1, width=3,
        fields=[PF(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")],
        is_bigendian=False, point_step=12, row_step=36, data=pts.view(np.uint8).reshape(-1), is_dense=True)
    side = 0.5 * map_cells
    w, h = (map_cells, map_cells) if map_cells else (4, 3)
    cells = np.zeros(w * h, dtype=np.int8) if map_cells else np.array([0, 0, 100, -1] * 3, dtype=np.int8)
    info = T["nav_msgs/msg/MapMetaData"](
        map_load_time=Time(sec=1, nanosec=0), resolution=0.5, width=w, height=h,
        origin=Pose(position=Point(x=-1.0, y=-1.0, z=0.0), orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0)))
    grid = T["nav_msgs/msg/OccupancyGrid"](
        header=hdr("map", 1), info=info, data=cells)
    tf = T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
        header=hdr("map", 1), child_frame_id="base_link",
        transform=T["geometry_msgs/msg/Transform"](translation=Vec3(x=0.2 * side - 1 if map_cells else 1.0,
                                                                   y=0.2 * side - 1 if map_cells else 0.5, z=0.0),
                                                  rotation=Quat(x=0.0, y=0.0, z=0.0, w=1.0)))])
    goal = T["geometry_msgs/msg/PoseStamped"](
        header=hdr("map", 2), pose=Pose(position=Point(x=0.8 * side - 1 if map_cells else 0.5,
                                                   y=0.8 * side - 1 if map_cells else 0.5, z=0.0), orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0)))
    return [("/tf", "tf2_msgs/msg/TFMessage", tf), ("/points", "sensor_msgs/msg/PointCloud2", cloud),
            ("/map", "nav_msgs/msg/OccupancyGrid", grid), ("/goal_pose", "geometry_msgs/msg/PoseStamped", goal)]


def small_mcap(*, compression: str = "zstd", repeats: int = 2, chunk_size: int | None = None,
               map_cells: int = 0) -> bytes:
    """A small valid ROS 2 MCAP (TF, PointCloud2, OccupancyGrid, PoseStamped; ``repeats`` copies of
    each at increasing log times) written with :class:`pipeline.ros_mcap.RosMcapWriter`;
    ``map_cells`` as in :func:`_ros_messages` (e.g. 60 for a log the CLI plans on)."""
    from mcap.writer import CompressionType

    from pipeline.ros_mcap import RosMcapWriter

    buf = io.BytesIO()
    codec = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
    writer = RosMcapWriter(buf, compression=codec, chunk_size=1024 * 1024 if chunk_size is None else chunk_size)
    msgs = _ros_messages(map_cells)
    for topic, msgtype, _ in msgs:
        writer.add_topic(topic, msgtype)
    t = 1_000_000_000
    for _ in range(repeats):
        for topic, _, msg in msgs:
            writer.write(topic, msg, t)
            t += 100_000_000
    writer.finish()
    return buf.getvalue()


_SEED_MCAPS: dict[str, bytes] = {}


def _seed(kind: str) -> bytes:
    if kind not in _SEED_MCAPS:
        _SEED_MCAPS[kind] = small_mcap(compression=kind, chunk_size=400)
    return _SEED_MCAPS[kind]


@st.composite
def mcap_inputs(draw: st.DrawFn) -> bytes:
    """Mutations of small valid MCAPs (zstd, lz4 and uncompressed chunks)."""
    return draw(mutated_bytes(_seed(draw(st.sampled_from(["zstd", "lz4", "none"]))), max_edits=4))


def read_and_decode_log(path: Path) -> int:
    """Read every message of a log and decode the kinds hexpath uses; returns the message count.
    Raises only PipelineError subclasses (the contract the CLI relies on)."""
    from pipeline.messages import decode_occupancygrid, decode_pointcloud2, decode_pose_stamped
    from pipeline.sources import LogReader
    from pipeline.tf import TransformBuffer

    decoders: dict[str, Callable[[Any], Any]] = {
        "sensor_msgs/msg/PointCloud2": decode_pointcloud2,
        "nav_msgs/msg/OccupancyGrid": decode_occupancygrid,
        "geometry_msgs/msg/PoseStamped": decode_pose_stamped,
    }
    count = 0
    with LogReader(path) as log:
        log.topics()
        buf = TransformBuffer()
        for m in log.messages():
            count += 1
            if m.msgtype == "tf2_msgs/msg/TFMessage":
                buf.add_message(m.msg, static=False)
            elif m.msgtype in decoders:
                decoders[m.msgtype](m.msg)
    return count


def mcap_target(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "log.mcap"
        path.write_bytes(data)
        read_and_decode_log(path)


# --------------------------------------------------------------------------- running


def _allowed(name: str) -> tuple[type[BaseException], ...]:
    """The errors target ``name`` may raise (imported lazily: pipeline's decoders may be absent)."""
    if name == "hexmap":
        return (HexmapParseError,)
    from pipeline import errors

    specific = {"pointcloud2": errors.MessageFormatError, "occupancygrid": errors.MessageFormatError}
    return (specific.get(name, errors.PipelineError),)


#: target name -> (strategy factory, target function)
TARGETS: dict[str, tuple[Callable[[], st.SearchStrategy[Any]], Callable[[Any], None]]] = {
    "hexmap": (hexmap_texts, hexmap_target),
    "map_yaml": (map_yaml_inputs, map_yaml_target),
    "pointcloud2": (pointcloud2_messages, pointcloud2_target),
    "occupancygrid": (occupancygrid_messages, occupancygrid_target),
    "mcap": (mcap_inputs, mcap_target),
}


class UnexpectedError(AssertionError):
    """A fuzz input raised an error outside the target's contract (or allocated too much)."""


def _input_size(item: Any) -> int:
    if isinstance(item, (bytes, str)):
        return len(item)
    if isinstance(item, tuple):
        return sum(_input_size(x) for x in item)
    data = getattr(item, "data", None)
    return 0 if data is None else len(data)


def run_one(name: str, item: Any, *, measure_memory: bool = True) -> str | None:
    """Run target ``name`` on ``item``: the name of the allowed error it raised, or None when the
    input was accepted. Raises UnexpectedError for any other exception or an allocation above
    :data:`ALLOC_CAP_BYTES`."""
    allowed = _allowed(name)
    target = TARGETS[name][1]
    started = measure_memory and not tracemalloc.is_tracing()
    if started:
        tracemalloc.start()
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    try:
        target(item)
        outcome = None
    except allowed as exc:
        text = str(exc)
        if not text or "\n" in text:
            raise UnexpectedError(f"{name}: {type(exc).__name__} message is not one line: {text!r}") from exc
        outcome = type(exc).__name__
    except Exception as exc:
        raise UnexpectedError(f"{name}: {type(exc).__name__}: {exc}") from exc
    finally:
        peak = tracemalloc.get_traced_memory()[1] - base if measure_memory else 0
        if started:
            tracemalloc.stop()
    if peak > ALLOC_CAP_BYTES + 4 * _input_size(item):
        raise UnexpectedError(f"{name}: allocated {peak / 2**20:.1f} MiB for a {_input_size(item)}-byte input")
    return outcome
