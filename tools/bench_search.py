"""Benchmark of planner.search on MovingAI maps and ROS map_server maps (not a test).

    /work/venv/bin/python tools/bench_search.py [--data ../shared/data] [--per-map 12] [--ros-pairs 8] [--repeat 3]

For each map the raster is turned into a hex grid conservatively (a hex cell is free iff every
raster pixel its hexagon overlaps is passable and inside the map; exact square/hexagon overlap
test): MovingAI at r_c = 1 map cell, ROS maps at r_c = r_min / 3.329 with r_min = 1 m after
inflating obstacles and unknown space by the 0.25 m footprint. Every query is run with the c3
model (defaults: curvature_penalty, w_n 1, w_kappa 5, obstacle_aware), with the `unconstrained`
model, and with pyastar2d (8-connected A* on the same raster, same pixels as the hex endpoints),
all in this process, in turn, ``--repeat`` times per query (times are per-query medians).
Sample: per MovingAI map, ``--per-map`` scenarios evenly spaced over those of length >= 256
(fewer if the map has fewer); per ROS map, ``--ros-pairs`` random free pairs (seed 0) at least 40
cells apart (15 on small maps) in the largest free component. Scenarios whose start or goal cell
is blocked after rasterisation are skipped and counted.

Needs pyastar2d (benchmark-only: ``/work/venv/bin/pip install pyastar2d``) and opencv.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hexgrid import CellState, HexGrid, Layout  # noqa: E402
from planner import Status, search  # noqa: E402
from planner.search_kernel import bfs_steps  # noqa: E402

SQRT3 = math.sqrt(3.0)


# --- inputs ----------------------------------------------------------------------------------------


def read_movingai(path: Path) -> np.ndarray:
    """Passable mask (rows, cols) of a MovingAI .map ('.', 'G', 'S' passable)."""
    lines = path.read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.strip() == "map")
    height = int(next(line.split()[1] for line in lines[:i] if line.startswith("height")))
    rows = [line.rstrip("\r") for line in lines[i + 1 : i + 1 + height]]
    return np.array([[c in ".GS" for c in row] for row in rows], dtype=bool)


def read_scen(path: Path) -> list[tuple[int, int, int, int, float]]:
    """(start_x, start_y, goal_x, goal_y, optimal_length) per scenario line."""
    out = []
    for line in path.read_text().splitlines()[1:]:
        f = line.split()
        if len(f) >= 9:
            out.append((int(f[4]), int(f[5]), int(f[6]), int(f[7]), float(f[8])))
    return out


def read_ros_map(yaml_path: Path) -> tuple[np.ndarray, float]:
    """map_server semantics: free mask (rows top-down as in the image) and resolution (m)."""
    meta = {}
    for line in yaml_path.read_text().splitlines():
        if ":" in line and not line.lstrip().startswith("#"):
            k, v = line.split(":", 1)
            meta[k.strip()] = v.split("#")[0].strip()
    img = cv2.imread(str(yaml_path.parent / meta["image"]), cv2.IMREAD_GRAYSCALE)
    p = img.astype(np.float64) / 255.0 if int(meta.get("negate", "0")) else (255.0 - img) / 255.0
    free = p < float(meta["free_thresh"])
    return free, float(meta["resolution"])


# --- conservative hex rasterisation (local to the benchmark) ---------------------------------------


@njit(cache=True)
def _hex_blocked(passable, r_c, q0, r0, height, width):
    """True per hex cell (row = r - r0, col = q - q0) unless every overlapped pixel is passable.
    Pixel (row, col) is the square [col, col+1] x [row, row+1]; hex centre x = 2 r_c (q + r/2),
    y = sqrt(3) r_c r, pointy-top (edge normals at 0, 60, 120 deg, apothem r_c)."""
    rows, cols = passable.shape
    circ = 2.0 * r_c / np.sqrt(3.0)
    nx = np.array([1.0, 0.5, -0.5])
    ny = np.array([0.0, np.sqrt(3.0) / 2, np.sqrt(3.0) / 2])
    out = np.zeros((height, width), dtype=np.bool_)
    eps = 1e-9
    for i in range(height):
        r = r0 + i
        cy = np.sqrt(3.0) * r_c * r
        for j in range(width):
            q = q0 + j
            cx = 2.0 * r_c * (q + 0.5 * r)
            blocked = False
            for py in range(int(np.floor(cy - circ)), int(np.floor(cy + circ)) + 1):
                if blocked:
                    break
                for px in range(int(np.floor(cx - r_c)), int(np.floor(cx + r_c)) + 1):
                    dx = px + 0.5 - cx
                    dy = py + 0.5 - cy
                    # separating axes: the square's (x, y) and the hexagon's three edge normals
                    if abs(dx) >= r_c + 0.5 - eps or abs(dy) >= circ + 0.5 - eps:
                        continue
                    sep = False
                    for k in range(3):
                        c = dx * nx[k] + dy * ny[k]
                        if abs(c) >= r_c + 0.5 * (abs(nx[k]) + abs(ny[k])) - eps:
                            sep = True
                            break
                    if sep:
                        continue
                    if py < 0 or px < 0 or py >= rows or px >= cols or not passable[py, px]:
                        blocked = True
                        break
            out[i, j] = blocked
    return out


def hex_grid_of(passable: np.ndarray, r_c_px: float) -> HexGrid:
    """Hex grid (layout in pixel units, origin at pixel corner (0, 0)) covering the raster."""
    rows, cols = passable.shape
    r_max = int(math.ceil(rows / (SQRT3 * r_c_px)))
    q0 = -int(math.ceil(r_max / 2))
    width = int(math.ceil(cols / (2 * r_c_px))) + 1 - q0
    height = r_max + 1
    blocked = _hex_blocked(passable, r_c_px, q0, 0, height, width)
    states = np.where(blocked, CellState.OCCUPIED, CellState.FREE).astype(np.uint8)
    return HexGrid(Layout(r_c_px), q0, 0, states)


def pixel_to_cell(grid: HexGrid, x: float, y: float) -> tuple[int, int]:
    return tuple(int(v) for v in grid.layout.world_to_cell(np.array([[x, y]]))[0])


def cell_to_pixel(grid: HexGrid, cell) -> tuple[int, int]:
    x, y = grid.layout.cell_to_world(np.array([cell]))[0]
    return int(math.floor(y)), int(math.floor(x))


# --- runs ------------------------------------------------------------------------------------------


def timed(fn, *args, **kwargs):
    """(result, wall seconds, this thread's CPU seconds): the machine is shared, so CPU time is
    the steadier measure; both are reported."""
    c0, w0 = time.thread_time(), time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - w0, time.thread_time() - c0


def run_query(grid, weights, start, goal, start_px, goal_px, repeat=1):
    """c3 search, unconstrained search and pyastar2d (8-connected) for one query, the three run
    in turn ``repeat`` times; every time is the median over the repeats."""
    import pyastar2d

    times = {k: [] for k in ("c3_wall", "c3_cpu", "un_wall", "un_cpu", "py_wall", "py_cpu")}
    for _ in range(repeat):
        c3, c3_wall, c3_cpu = timed(search, grid, start, goal)
        un, un_wall, un_cpu = timed(search, grid, start, goal, model="unconstrained")
        path, py_wall, py_cpu = timed(pyastar2d.astar_path, weights, start_px, goal_px, allow_diagonal=True)
        for k, v in zip(times, (c3_wall, c3_cpu, un_wall, un_cpu, py_wall, py_cpu)):
            times[k].append(v)
    return {"c3": c3, "un": un, "py_ok": path is not None, **{k: float(np.median(v)) for k, v in times.items()}}


def pct(a, p):
    return float(np.percentile(a, p)) if len(a) else math.nan


def summarise(label, rows, skipped):
    col = {k: np.array([r[k] for r in rows], dtype=float) for k in rows[0] if k.endswith(("_wall", "_cpu"))} if rows else {}
    exp = np.array([r["c3"].expansions for r in rows], dtype=float)
    # expanded lifted states per cell of the returned path (ok queries only)
    per_cell = np.array([r["c3"].expansions / len(r["c3"].path.cells) for r in rows if r["c3"].path is not None])
    statuses = {}
    for r in rows:
        statuses[r["c3"].status.value] = statuses.get(r["c3"].status.value, 0) + 1

    def ratio(a, b):
        return pct(col[a] / np.maximum(col[b], 1e-9), 50) if rows else math.nan

    return {
        "label": label,
        "n": len(rows),
        "skipped": skipped,
        "ok": statuses.get("ok", 0),
        "statuses": statuses,
        "c3_med_ms": 1e3 * pct(col.get("c3_wall", []), 50),
        "c3_p95_ms": 1e3 * pct(col.get("c3_wall", []), 95),
        "c3_cpu_med_ms": 1e3 * pct(col.get("c3_cpu", []), 50),
        "c3_cpu_p95_ms": 1e3 * pct(col.get("c3_cpu", []), 95),
        "un_cpu_med_ms": 1e3 * pct(col.get("un_cpu", []), 50),
        "py_cpu_med_ms": 1e3 * pct(col.get("py_cpu", []), 50),
        "exp_med": pct(exp, 50),
        "exp_per_cell": pct(per_cell, 50),
        "rate": float(exp.sum() / max(col["c3_cpu"].sum(), 1e-9)) if rows else math.nan,
        "ratio_un": ratio("c3_cpu", "un_cpu"),
        "ratio_py": ratio("c3_cpu", "py_cpu"),
        "ratio_py_wall": ratio("c3_wall", "py_wall"),
    }


def print_table(summaries):
    head = (
        f"{'map (hex rows x cols)':<34} {'n':>3} {'skip':>4} {'ok':>3} {'wall med':>8} {'wall p95':>8} "
        f"{'cpu med':>7} {'cpu p95':>7} {'unc cpu':>7} {'pyA* cpu':>8} {'exp med':>7} {'exp/cell':>8} {'Mexp/s':>6} "
        f"{'c3/unc':>6} {'c3/pyA*':>7} {'(wall)':>6}"
    )
    print(head)
    print("-" * len(head))
    for s in summaries:
        print(
            f"{s['label']:<34} {s['n']:>3} {s['skipped']:>4} {s['ok']:>3} {s['c3_med_ms']:>8.1f} {s['c3_p95_ms']:>8.1f} "
            f"{s['c3_cpu_med_ms']:>7.1f} {s['c3_cpu_p95_ms']:>7.1f} {s['un_cpu_med_ms']:>7.2f} {s['py_cpu_med_ms']:>8.2f} "
            f"{s['exp_med']:>7.0f} {s['exp_per_cell']:>8.1f} {s['rate'] / 1e6:>6.2f} {s['ratio_un']:>6.1f} {s['ratio_py']:>7.2f} {s['ratio_py_wall']:>6.2f}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1] / ".." / "shared" / "data")
    ap.add_argument("--per-map", type=int, default=12)
    ap.add_argument("--repeat", type=int, default=3, help="runs per query; times are per-query medians")
    ap.add_argument("--ros-pairs", type=int, default=8)
    ap.add_argument("--maps", nargs="*", default=None, help="only these map stems")
    ap.add_argument("--movingai-rc", type=float, default=1.0, help="hex apothem in MovingAI map cells")
    ap.add_argument("--no-ros", action="store_true", help="skip the ROS maps")
    args = ap.parse_args(argv)

    # warm the numba caches so no compilation is timed
    warm = HexGrid(Layout(1.0), 0, 0, np.zeros((6, 6), np.uint8))
    search(warm, (0, 0), (5, 5))
    search(warm, (0, 0), (5, 5), model="unconstrained")

    summaries, all_rows, ma_skipped = [], [], 0
    for map_path in sorted((args.data / "movingai").glob("*.map")):
        if args.maps and map_path.stem not in args.maps:
            continue
        passable = read_movingai(map_path)
        t = time.perf_counter()
        grid = hex_grid_of(passable, args.movingai_rc)
        t_raster = time.perf_counter() - t
        weights = np.where(passable, 1.0, np.inf).astype(np.float32)
        scen = [s for s in read_scen(Path(str(map_path) + ".scen")) if s[4] >= 256]
        if len(scen) > args.per_map:
            scen = [scen[int(k)] for k in np.linspace(0, len(scen) - 1, args.per_map)]
        rows, skipped = [], 0
        for sx, sy, gx, gy, _ in scen:
            start = pixel_to_cell(grid, sx + 0.5, sy + 0.5)
            goal = pixel_to_cell(grid, gx + 0.5, gy + 0.5)
            if not (grid.is_free(np.array([start]))[0] and grid.is_free(np.array([goal]))[0]):
                skipped += 1
                continue
            rows.append(run_query(grid, weights, start, goal, (sy, sx), (gy, gx), args.repeat))
        label = f"{map_path.stem} ({grid.height}x{grid.width})"
        summaries.append(summarise(label, rows, skipped))
        all_rows += rows
        ma_skipped += skipped
        print(f"# {map_path.stem}: rasterised in {t_raster:.2f} s, {int((grid.states == 0).sum())} free cells", file=sys.stderr)

    ros_rows = []
    rng = np.random.default_rng(0)
    r_min, footprint = 1.0, 0.25
    for yaml_path in [] if args.no_ros else sorted((args.data / "maps").glob("*.yaml")):
        if args.maps and yaml_path.stem not in args.maps:
            continue
        free, res = read_ros_map(yaml_path)
        # inflate: a pixel stays free only if no blocked pixel centre lies within the footprint
        dist = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5) * res
        passable = dist > footprint
        r_c_px = (r_min / 3.329) / res
        grid = hex_grid_of(passable, r_c_px)
        weights = np.where(passable, 1.0, np.inf).astype(np.float32)
        fs = grid.padded_states() == CellState.FREE
        cells = grid.cells(CellState.FREE)
        if len(cells) < 2:
            continue
        # largest free component by repeated BFS from unvisited free cells
        comp_best = None
        seen = np.zeros(fs.shape[0], bool)
        for flat in np.flatnonzero(fs)[:: max(1, len(cells) // 50)]:
            if seen[flat]:
                continue
            d = bfs_steps(fs, grid.neighbour_offsets(), int(flat))
            seen |= d >= 0
            if comp_best is None or (d >= 0).sum() > (comp_best >= 0).sum():
                comp_best = d
        comp = grid.cell_of_flat(np.flatnonzero(comp_best >= 0))
        rows, tries = [], 0
        while len(rows) < args.ros_pairs and tries < 2000:
            tries += 1
            a, b = comp[rng.integers(len(comp), size=2)]
            # at least 40 cells apart (15 on maps too small for that)
            if int(np.abs(a - b).sum() + abs((a - b).sum())) // 2 < (40 if tries <= 1000 else 15):
                continue
            a, b = tuple(int(v) for v in a), tuple(int(v) for v in b)
            rows.append(run_query(grid, weights, a, b, cell_to_pixel(grid, a), cell_to_pixel(grid, b), args.repeat))
        label = f"{yaml_path.stem} ({grid.height}x{grid.width})"
        summaries.append(summarise(label, rows, 0))
        ros_rows += rows
    movingai = summarise("ALL MovingAI (len>=256)", all_rows, ma_skipped)
    ros = summarise("ALL ROS maps", ros_rows, 0)
    print(f"MovingAI hex apothem r_c = {args.movingai_rc:g} map cells; ROS maps r_min {r_min} m, footprint {footprint} m")
    print_table(summaries + [movingai, ros])
    print(
        "\nc3 statuses MovingAI:", movingai["statuses"], " ROS:", ros["statuses"],
        "\nTimes in ms per query for the whole search() call (validation, heuristic BFS, kernel, path);"
        " wall = perf_counter, cpu = this thread's CPU time (the 2-core machine is shared)."
        " exp/cell = median of expanded lifted states / cells of the returned path (ok queries)."
        " Mexp/s = all expanded lifted states / all c3 CPU time. c3/unc, c3/pyA* = median per-query"
        " CPU-time ratio; (wall) = the same on wall time.",
    )  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
