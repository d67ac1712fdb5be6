"""Benchmark: rasterise + inflate a 4000 x 4000 occupancy raster (0.05 m) into r_c = 0.15 m hexes.

    python -m tools.bench_hexgrid [--runs 5] [--size 4000]   (from the repository root)

Prints a table of median times over the runs (after one warm-up run that JIT-compiles or loads
the numba cache) and the ratio against a same-process baseline: OpenCV's exact Euclidean distance
transform of the same raster (the classic first step of square-grid inflation). Also times the
exact clearance query ``Obstacles.distance`` at free cell centres, cold (KD-tree build included)
and warm.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import cv2
import numpy as np

from hexgrid import CellState, Layout, Obstacles, OccupancyRaster, inflate, rasterize


def synthetic_raster(size: int, resolution_m: float, seed: int = 0) -> OccupancyRaster:
    """A building-like map: rooms with 0.15 m walls and doors, furniture clutter, unknown margins."""
    rng = np.random.default_rng(seed)
    img = np.zeros((size, size), np.uint8)
    px = 1.0 / resolution_m
    wall = max(1, round(0.15 * px))
    # rooms: irregular grid lines every 4-9 m, each wall segment with a 1 m door gap
    for axis in (0, 1):
        pos = 0.0
        while True:
            pos += rng.uniform(4.0, 9.0) * px
            if pos >= size:
                break
            p = int(pos)
            start = 0
            for end in np.sort(rng.integers(0, size, 6)).tolist() + [size]:
                door = int(rng.integers(start, max(start + 1, end - int(px))))
                seg = [(start, door), (door + int(px), end)]
                for a, b in seg:
                    if b > a:
                        pt1, pt2 = ((a, p), (b, p + wall - 1)) if axis == 0 else ((p, a), (p + wall - 1, b))
                        cv2.rectangle(img, pt1, pt2, 1, -1)
                start = end
    # clutter: tables, shelves and pillars
    for _ in range(int(size * size * 7e-5)):
        x, y = rng.integers(0, size, 2)
        if rng.random() < 0.5:
            w, h = rng.integers(int(0.2 * px), int(1.2 * px), 2)
            cv2.rectangle(img, (int(x), int(y)), (int(x + w), int(y + h)), 1, -1)
        else:
            cv2.circle(img, (int(x), int(y)), int(rng.integers(int(0.1 * px), int(0.4 * px))), 1, -1)
    # unknown: the area beyond an ellipse of seen space, plus unseen pockets
    yy, xx = np.ogrid[:size, :size]
    c = size / 2
    outside = ((xx - c) / (0.55 * size)) ** 2 + ((yy - c) / (0.5 * size)) ** 2 > 1.0
    img[outside] = CellState.UNKNOWN
    for _ in range(40):
        x, y = rng.integers(0, size, 2)
        cv2.circle(img, (int(x), int(y)), int(rng.integers(int(0.5 * px), int(3 * px))), int(CellState.UNKNOWN), -1)
    return OccupancyRaster(img, resolution_m, (-size * resolution_m / 2, -size * resolution_m / 2, 0.0))


def _median_time(fn, runs: int) -> tuple[float, float, object]:
    """Median wall time and median process CPU time (all threads) over ``runs`` calls, and the result."""
    out = fn()  # warm-up: numba compilation or cache load
    wall, cpu = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu), out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--size", type=int, default=4000, help="raster side in squares")
    ap.add_argument("--resolution", type=float, default=0.05, help="raster square side (m)")
    ap.add_argument("--r-c", type=float, default=0.15, help="hex apothem (m)")
    ap.add_argument("--radius", type=float, default=0.5, help="inflation radius (m)")
    ap.add_argument("--queries", type=int, default=100_000, help="clearance queries (free cell centres)")
    args = ap.parse_args(argv)

    raster = synthetic_raster(args.size, args.resolution)
    obs = Obstacles.from_raster(raster, unknown="occupied")
    layout = Layout(args.r_c)
    s = raster.states
    occ, unk = np.mean(s == CellState.OCCUPIED), np.mean(s == CellState.UNKNOWN)

    free_u8 = (s == CellState.FREE).astype(np.uint8)
    rows = [("baseline: cv2.distanceTransform (L2 precise)",
             _median_time(lambda: cv2.distanceTransform(free_u8, cv2.DIST_L2, cv2.DIST_MASK_PRECISE), args.runs)),
            ("hexgrid.rasterize", _median_time(lambda: rasterize(obs, layout), args.runs)),
            ("hexgrid.inflate (rasterise + inflate)", _median_time(lambda: inflate(obs, layout, args.radius), args.runs))]
    grid0, grid = rows[1][1][2], rows[2][1][2]
    # clearance queries as the smoother's certificate makes them: points in free space
    free_cells = grid.cells(CellState.FREE)
    pick = np.random.default_rng(1).choice(len(free_cells), size=min(args.queries, len(free_cells)), replace=False)
    queries = layout.cell_to_world(free_cells[pick])
    rows.append((f"Obstacles.distance, {len(queries)} queries, cold",
                 _median_time(lambda: Obstacles.from_raster(raster).distance(queries), args.runs)))
    rows.append((f"Obstacles.distance, {len(queries)} queries, warm", _median_time(lambda: obs.distance(queries), args.runs)))

    load = os.getloadavg()[0]
    print(f"raster {args.size}x{args.size} @ {args.resolution} m: {occ:.1%} occupied, {unk:.1%} unknown; "
          f"hex r_c {args.r_c} m, radius {args.radius} m; grid {grid.width}x{grid.height} = {grid.states.size} cells "
          f"({np.mean(grid0.states == 0):.1%} free rasterised, {np.mean(grid.states == 0):.1%} free inflated)")
    print(f"median of {args.runs} runs after a warm-up; 1-min load average {load:.2f} on {os.cpu_count()} cores "
          "(cpu = process CPU time summed over threads)")
    print()
    base_wall, base_cpu = rows[0][1][:2]
    print(f"| {'step':<44} | {'wall s':>7} | {'cpu s':>7} | {'wall / baseline':>15} | {'cpu / baseline':>14} |")
    print(f"| {'-' * 44} | {'-' * 6}: | {'-' * 6}: | {'-' * 14}: | {'-' * 13}: |")
    for name, (wall, cpu, _) in rows:
        print(f"| {name:<44} | {wall:7.3f} | {cpu:7.3f} | {wall / base_wall:15.2f} | {cpu / base_cpu:14.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
