"""Benchmark of pipeline ingestion: PointCloud2 ingest, OccupancyGrid decode, peak memory on a ~1 GB log.

    /work/venv/bin/python tools/bench_ingest.py [--clouds 30] [--points 100000] [--log-gb 1.0] [--skip-log]

Prints one table per part, each with a same-process baseline:

1. PointCloud2 ingest = decode (strided field views) + transform (4x4 at the cloud's pose) +
   accumulate (streaming voxel table, 5 cm) + project (ground removal, height band, 2-D points),
   in points per second, against (a) a raw memcpy of the same buffers and (b) the obvious numpy +
   open3d path (per-field ``np.frombuffer`` decode, numpy transform, open3d ``voxel_down_sample``
   of the accumulated cloud after each message).
2. OccupancyGrid 4000 x 4000 -> OccupancyRaster (and on to hexgrid's inflated hex grid), against a
   memcpy of the int8 data.
3. A generated ~1 GB MCAP of PointCloud2 sweeps (in /tmp, deleted afterwards): peak RSS (VmHWM)
   of a subprocess running ``build_map_from_log`` on it (voxel 10 cm), against a subprocess that
   only imports the same modules and one that holds the whole log's cloud points in memory (as
   float32: the bound streaming avoids).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline.mapping import CloudConfig, obstacles_from_cloud  # noqa: E402
from pipeline.messages import decode_occupancygrid, pointcloud2_xyz  # noqa: E402
from pipeline.ros_mcap import RosMcapWriter, typestore  # noqa: E402
from pipeline.voxels import VoxelAccumulator  # noqa: E402

T = typestore().types


def _header(t_ns: int, frame: str):
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id=frame)


def sweep(rng: np.random.Generator, n: int, rings: int = 32) -> np.ndarray:
    """A spinning-lidar sweep in the sensor frame (1.8 m above a flat ground, walls at y = +-8 m):
    ``rings`` elevation rings x azimuth steps, in firing order; rays that hit nothing within 60 m
    are NaN, as drivers publish them."""
    steps = n // rings
    elev = np.radians(np.linspace(-25, 15, rings))
    az = np.linspace(-math.pi, math.pi, steps, endpoint=False)
    e, a = np.meshgrid(elev, az, indexing="ij")
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ground = np.where(d[:, 2] < 0, -1.8 / d[:, 2], np.inf)
        t_wall = np.where(np.abs(d[:, 1]) > 1e-9, 8.0 / np.abs(d[:, 1]), np.inf)
    t = np.minimum(t_ground, t_wall) + rng.normal(0, 0.01, len(d))
    pts = d * t[:, None]
    pts[(t > 60) | (pts[:, 2] > 1.5)] = np.nan  # out of range, or above the 3.3 m high walls
    return pts


def pointcloud2(points: np.ndarray, t_ns: int):
    n = len(points)
    arr = np.zeros(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4")])
    arr["x"], arr["y"], arr["z"] = points.T
    PF = T["sensor_msgs/msg/PointField"]
    fields = [PF(name=c, offset=4 * i, datatype=7, count=1) for i, c in enumerate(("x", "y", "z", "intensity"))]
    return T["sensor_msgs/msg/PointCloud2"](
        header=_header(t_ns, "lidar"), height=1, width=n, fields=fields, is_bigendian=False, point_step=16,
        row_step=16 * n, data=np.frombuffer(arr.tobytes(), dtype=np.uint8), is_dense=True)


def pose(i: int) -> np.ndarray:
    """The sensor pose of sweep i in the map: driving along x at 1 m per sweep, slight yaw."""
    yaw = 0.02 * math.sin(i / 5)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0, float(i)], [s, c, 0, 0.0], [0, 0, 1, 1.8], [0, 0, 0, 1]])


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def bench_pointcloud2(n_clouds: int, n_points: int, repeats: int) -> None:
    import open3d as o3d

    rng = np.random.default_rng(0)
    msgs = [pointcloud2(sweep(rng, n_points), i) for i in range(n_clouds)]
    poses = [pose(i) for i in range(n_clouds)]
    total = n_clouds * n_points
    cfg = CloudConfig(voxel_m=0.05)

    def ours():
        acc = VoxelAccumulator(cfg.voxel_m)
        for m, p in zip(msgs, poses):
            x, y, z = pointcloud2_xyz(m)
            acc.add_xyz(x, y, z, p)
        ours.acc = acc

    def ours_with_project():
        ours()
        ours.xy, _ = obstacles_from_cloud(ours.acc.points(), cfg)

    def memcpy():
        for m in msgs:
            np.copy(m.data)

    def numpy_open3d():
        acc = o3d.geometry.PointCloud()
        for m, p in zip(msgs, poses):
            buf = m.data.tobytes()
            # one strided float32 view per field, as np.frombuffer would give with a stride
            cols = [np.ndarray((m.width,), "<f4", buf, f.offset, (m.point_step,)) for f in m.fields[:3]]
            pts = np.stack(cols, axis=1).astype(np.float64)
            pts = pts[np.isfinite(pts).all(axis=1)] @ p[:3, :3].T + p[:3, 3]
            acc.points.extend(o3d.utility.Vector3dVector(pts))
            acc = acc.voxel_down_sample(cfg.voxel_m)
        numpy_open3d.n = len(acc.points)

    ours()  # compile the numba kernels outside the timing
    rows = []
    for name, fn, reps in (("memcpy of the buffers (baseline)", memcpy, repeats),
                           ("ours: decode+transform+accumulate", ours, repeats),
                           ("ours: ... + ground/band/project", ours_with_project, repeats),
                           ("numpy decode + open3d voxel (baseline)", numpy_open3d, 1)):
        rows.append((name, median_time(fn, reps)))
    base = rows[0][1]
    print(f"\n## PointCloud2 ingest: {n_clouds} clouds x {n_points} points (16 B/point), voxel 5 cm")
    print(f"{'path':42s} {'time s':>8s} {'M points/s':>11s} {'x memcpy time':>14s}")
    for name, t in rows:
        print(f"{name:42s} {t:8.3f} {total / t / 1e6:11.2f} {t / base:14.1f}")
    print(f"voxels: ours {len(ours.acc)}, open3d {numpy_open3d.n}; obstacle points {len(ours.xy)}; "
          f"table {ours.acc.nbytes / 1e6:.1f} MB")


def bench_occupancygrid(size: int, repeats: int) -> None:
    rng = np.random.default_rng(1)
    data = rng.choice(np.array([-1, 0, 100], dtype=np.int8), size * size, p=[0.3, 0.6, 0.1])
    info = T["nav_msgs/msg/MapMetaData"](
        map_load_time=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), resolution=0.05, width=size, height=size,
        origin=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=-100.0, y=-100.0, z=0.0),
                                           orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
    msg = T["nav_msgs/msg/OccupancyGrid"](header=_header(0, "map"), info=info, data=data)
    from hexgrid import Layout, Obstacles, inflate

    layout = Layout(0.5)  # r_c 0.5 m (r_min 1.66 m): 200 m x 200 m -> ~46k cells
    t_ours = median_time(lambda: decode_occupancygrid(msg), repeats)
    t_copy = median_time(lambda: np.copy(data), repeats)
    t_hex = median_time(lambda: inflate(Obstacles.from_raster(decode_occupancygrid(msg)), layout, 1.0), repeats)
    print(f"\n## OccupancyGrid {size}x{size} (0.05 m) -> OccupancyRaster -> inflated hex grid")
    print(f"{'path':42s} {'time s':>8s} {'x memcpy':>9s}")
    print(f"{'memcpy of the int8 data (baseline)':42s} {t_copy:8.4f} {1.0:9.1f}")
    print(f"{'decode_occupancygrid':42s} {t_ours:8.4f} {t_ours / t_copy:9.1f}")
    print(f"{'... + hexgrid inflate (r_c 0.5, radius 1 m)':42s} {t_hex:8.4f} {t_hex / t_copy:9.1f}")


_CHILD = """
import sys, time
sys.path.insert(0, {repo!r})
from pipeline.mapping import build_map_from_log, CloudConfig
mode = {mode!r}
t0 = time.perf_counter()
if mode == "stream":
    md = build_map_from_log({path!r}, config=CloudConfig(voxel_m=0.1))
    info = f"{{len(md.points)}} obstacle points, {{int(md.stats['voxels'])}} voxels"
elif mode == "hold":  # the bound we avoid: every cloud's points in memory at once
    from pipeline.sources import read_messages
    from pipeline.messages import decode_pointcloud2
    clouds = [decode_pointcloud2(m.msg).astype('float32') for m in read_messages({path!r}, ['/points'])]
    info = f"{{sum(len(c) for c in clouds)}} points held"
else:
    info = "imports only"
# VmHWM (peak RSS of this process image): unlike ru_maxrss it is not inherited across fork+exec
hwm_kb = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:"))
print(hwm_kb, time.perf_counter() - t0, info)
"""


def bench_memory(log_gb: float, n_points: int) -> None:
    rng = np.random.default_rng(2)
    per_msg = 16 * n_points
    n_msgs = max(1, int(log_gb * 1e9 / per_msg))
    from mcap.writer import CompressionType

    with tempfile.TemporaryDirectory(prefix="hexpath-bench-", dir="/tmp") as d:
        path = Path(d) / "big.mcap"
        t0 = time.perf_counter()
        base_sweeps = [sweep(rng, n_points) for _ in range(4)]
        with open(path, "wb") as f:
            w = RosMcapWriter(f, compression=CompressionType.NONE)
            w.add_topic("/points", "sensor_msgs/msg/PointCloud2")
            w.add_topic("/tf", "tf2_msgs/msg/TFMessage")
            TS_ = T["geometry_msgs/msg/TransformStamped"]
            for i in range(n_msgs):
                t_ns = i * 100_000_000
                p = pose(i % 200)  # drive 200 m back and forth: the map stays bounded
                q = (0.0, 0.0, math.sin(math.atan2(p[1, 0], p[0, 0]) / 2), math.cos(math.atan2(p[1, 0], p[0, 0]) / 2))
                tr = TS_(header=_header(t_ns, "map"), child_frame_id="lidar",
                         transform=T["geometry_msgs/msg/Transform"](
                             translation=T["geometry_msgs/msg/Vector3"](x=p[0, 3], y=p[1, 3], z=p[2, 3]),
                             rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])))
                w.write("/tf", T["tf2_msgs/msg/TFMessage"](transforms=[tr]), t_ns)
                w.write("/points", pointcloud2(base_sweeps[i % 4], t_ns), t_ns)
            w.finish()
        size = path.stat().st_size
        print(f"\n## Peak memory: {size / 1e9:.2f} GB MCAP, {n_msgs} PointCloud2 x {n_points} points "
              f"(generated in {time.perf_counter() - t0:.0f} s)")
        print(f"{'subprocess':42s} {'peak RSS MB':>12s} {'time s':>8s}  result")
        for mode in ("imports", "stream", "hold"):
            out = subprocess.run([sys.executable, "-c", _CHILD.format(repo=str(REPO), mode=mode, path=str(path))],
                                 capture_output=True, text=True, check=True).stdout.split(maxsplit=2)
            print(f"{mode:42s} {int(out[0]) / 1024:12.0f} {float(out[1]):8.1f}  {out[2].strip()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clouds", type=int, default=30)
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--grid", type=int, default=4000)
    ap.add_argument("--log-gb", type=float, default=1.0)
    ap.add_argument("--skip-log", action="store_true")
    ap.add_argument("--only-log", action="store_true")
    a = ap.parse_args()
    if not a.only_log:
        bench_pointcloud2(a.clouds, a.points, a.repeats)
        bench_occupancygrid(a.grid, a.repeats)
    if not a.skip_log:
        bench_memory(a.log_gb, a.points)


if __name__ == "__main__":
    main()
