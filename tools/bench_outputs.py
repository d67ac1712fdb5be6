"""Benchmark: writing the output MCAP (copy-through of every input message + one plan) against a
plain ``shutil.copyfile`` of the same input, measured in the same process.

Generates a ROS 2 MCAP of the requested size (1 MB PointCloud2 messages at 10 Hz plus /tf at
100 Hz, uncompressed chunks, random payload so compression cannot cheat), then times, per size:
``shutil.copyfile``, ``file_sha256`` (part of every output: the input hash in the metadata; its
own row, the MCAPOutput rows are given the hash) and ``MCAPOutput`` with uncompressed and zstd
chunks. Prints wall and CPU time (the machine may be shared), MiB/s (input bytes / wall second) and
the ratio to the plain copy; deletes every file it wrote.

    python tools/bench_outputs.py --sizes-mb 100 --repeats 3
    python tools/bench_outputs.py --sizes-mb 1024 --repeats 1
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from pipeline.mcap_output import MCAPOutput, file_sha256  # noqa: E402
from pipeline.ros_mcap import RosMcapWriter, typestore  # noqa: E402
from hexgrid import HexGrid, Layout  # noqa: E402
from planner.planning import plan as plan_path  # noqa: E402
from planner.results import PlanResult  # noqa: E402

CLOUD_BYTES = 1 << 20
R_MIN = 1.5
CONFIG = {"vehicle": {"r_min": R_MIN, "footprint_radius": 0.3}, "grid": {"r_c": 0.45}}


def make_plan() -> PlanResult:
    """A real certified plan across an open 40 x 40 hex grid (the output's own part is small; the
    benchmark is the copy-through of the input)."""
    grid = HexGrid(Layout(0.45), 0, 0, np.zeros((40, 40), dtype=np.uint8))
    result = plan_path(grid, (2, 5), (30, 30), r_min=R_MIN)
    assert result.ok, result.message
    return result
T0 = 1_700_000_000_000_000_000


def generate_log(path: Path, size_mb: int, seed: int = 0) -> int:
    """Write a ROS 2 MCAP of about ``size_mb`` MiB; returns the number of messages."""
    ts = typestore()
    T = ts.types
    rng = np.random.default_rng(seed)
    pool = [rng.integers(0, 256, CLOUD_BYTES, dtype=np.uint8) for _ in range(8)]
    fields = [T["sensor_msgs/msg/PointField"](name=n, offset=4 * i, datatype=7, count=1)
              for i, n in enumerate("xyz")]
    n_clouds = max(1, size_mb * (1 << 20) // CLOUD_BYTES)
    count = 0
    with open(path, "wb") as f:
        w = RosMcapWriter(f, compression=CompressionType.NONE)
        w.add_topic("/points", "sensor_msgs/msg/PointCloud2")
        w.add_topic("/tf", "tf2_msgs/msg/TFMessage")
        for i in range(n_clouds):
            t = T0 + i * 100_000_000
            stamp = T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
            header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="lidar")
            data = pool[i % len(pool)]
            cloud = T["sensor_msgs/msg/PointCloud2"](
                header=header, height=1, width=len(data) // 12, fields=fields, is_bigendian=False,
                point_step=12, row_step=len(data), data=data, is_dense=True)
            w.write("/points", cloud, t)
            count += 1
            for k in range(10):
                tk = t + k * 10_000_000
                tf = T["geometry_msgs/msg/TransformStamped"](
                    header=T["std_msgs/msg/Header"](
                        stamp=T["builtin_interfaces/msg/Time"](sec=tk // 10**9, nanosec=tk % 10**9),
                        frame_id="odom"),
                    child_frame_id="base_link",
                    transform=T["geometry_msgs/msg/Transform"](
                        translation=T["geometry_msgs/msg/Vector3"](x=0.01 * i, y=0.0, z=0.0),
                        rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
                w.write("/tf", T["tf2_msgs/msg/TFMessage"](transforms=[tf]), tk)
                count += 1
        w.finish()
    return count


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def bench(size_mb: int, repeats: int, workdir: Path) -> list[tuple[str, float, float]]:
    inp = workdir / f"in_{size_mb}.mcap"
    out = workdir / f"out_{size_mb}.mcap"
    n = generate_log(inp, size_mb)
    nbytes = inp.stat().st_size
    plan = make_plan()

    def copy() -> None:
        shutil.copyfile(inp, out)

    def copy_fsync() -> None:  # what MCAPOutput also does: make the bytes durable
        shutil.copyfile(inp, out)
        with open(out, "rb+") as f:
            os.fsync(f.fileno())

    sha = file_sha256(inp)

    def write(compression: CompressionType):
        def run() -> None:
            # the input hash is given, so this times the copy-through alone (hash: its own row)
            with MCAPOutput(out, inp, force=True, config=CONFIG, compression=compression,
                            input_sha256=sha) as o:
                o.add_plan(plan, T0 + 10**9)
        return run

    cases = [("shutil.copyfile (baseline)", copy), ("shutil.copyfile + fsync", copy_fsync),
             ("file_sha256 (input hash)", lambda: file_sha256(inp)),
             ("MCAPOutput, chunks uncompressed", write(CompressionType.NONE)),
             ("MCAPOutput, chunks zstd", write(CompressionType.ZSTD))]
    times: dict[str, list[float]] = {name: [] for name, _ in cases}
    cpu: dict[str, list[float]] = {name: [] for name, _ in cases}
    try:
        for _ in range(repeats):  # interleaved, so machine-load drift hits every case alike
            for name, fn in cases:
                c0 = time.process_time()
                times[name].append(_timed(fn))
                cpu[name].append(time.process_time() - c0)
                out.unlink(missing_ok=True)
    finally:
        inp.unlink(missing_ok=True)
        out.unlink(missing_ok=True)
    base = statistics.median(times[cases[0][0]])
    print(f"\ninput: {nbytes / 2**20:.0f} MiB, {n} messages, {repeats} run(s), median")
    print(f"| {'case':34} | {'wall s':>7} | {'CPU s':>7} | {'MiB/s (wall)':>12} | {'x copy (wall)':>13} |")
    print(f"|{'-' * 36}|{'-' * 9}|{'-' * 9}|{'-' * 14}|{'-' * 15}|")
    rows = []
    for name, _ in cases:
        t = statistics.median(times[name])
        c = statistics.median(cpu[name])
        rows.append((name, t, c, nbytes / 2**20 / t))
        print(f"| {name:34} | {t:7.2f} | {c:7.2f} | {nbytes / 2**20 / t:12.0f} | {t / base:13.1f} |")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes-mb", type=int, nargs="+", default=[100])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dir", type=Path, default=None, help="work directory (default: a temp dir)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(dir=args.dir, prefix="hexpath-bench-") as d:
        for size in args.sizes_mb:
            bench(size, args.repeats, Path(d))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
