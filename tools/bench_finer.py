"""Scenario benchmark for finer cells: a 5 m-radius car (1 m footprint radius) at rho = r_min / r_c
= 3.329 (the paper's c3 model, the baseline), 5, 7 and 10 (derived window rules, model "auto").

    /work/venv/bin/python tools/bench_finer.py [--instances 6] [--timeout 5]

Scenarios (occupancy rasters, 0.1 m pixels unless the map says otherwise):
(a) parking lot: stalls 3.6 m wide (1.6 m free after the 1 m inflation), 6 m deep, off an aisle;
    the car starts in the aisle heading east, the goal is 4 m inside a stall (one instance per stall);
(b) L-shaped corridor 4 m wide (2 m free after inflation), start heading along the first leg;
(c) random forest of 0.2 m posts at least 4.5 m apart, 40 x 40 m, start heading east;
(d) the real maps hybrid_astar_20220630 and hybrid_astar_parking_lot (../shared/data/maps), random
    free start (heading free) and goal at least 15 m apart.
"reachable" counts the instances the unconstrained search (any adjacent step) connects on the
same grid: an upper bound of what any curvature rule can solve at that cell size.
Hex cells are conservatively free: every sample of the hexagon (centre, corners, edge midpoints)
is at least the footprint radius from the nearest occupied (or unknown) pixel square. Start and
goal are snapped to the nearest free cell within 1 m (the start keeps its yaw); an endpoint with
no free cell that close counts as a failure (FAR_ENDPOINT). This script does
its own inflation with a distance transform because hexgrid.inflate is not on this branch.
Every OK plan is certified (planner.certify, including 1 m clearance to the raw obstacles).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hexgrid import CellState, HexGrid, Layout  # noqa: E402
from planner import Pose, Status, plan, search  # noqa: E402
from planner.derived_model import auto_model  # noqa: E402
from planner.windows import WindowDerivationError  # noqa: E402

R_MIN = 5.0
FOOTPRINT = 1.0
RHOS = (3.329, 5.0, 7.0, 10.0, 11.0, 13.0, 15.0)
MAPS = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "maps"


class RasterMap:
    """An occupancy raster (rows, cols) bool, row 0 at y = origin y, with its distance field."""

    def __init__(self, occupied: np.ndarray, resolution: float, origin=(0.0, 0.0)) -> None:
        self.occ = occupied
        self.res = float(resolution)
        self.origin = np.asarray(origin, dtype=float)
        self.dist = ndimage.distance_transform_edt(~occupied) * self.res  # m to the nearest occupied pixel centre

    @property
    def size(self) -> tuple[float, float]:
        return self.occ.shape[1] * self.res, self.occ.shape[0] * self.res

    def distance(self, xy: np.ndarray) -> np.ndarray:
        """Metres from points (M, 2) to the nearest occupied pixel (0 outside the map); an
        obstacle pixel is a square, so subtract half a pixel diagonal."""
        ij = np.floor((np.asarray(xy) - self.origin) / self.res).astype(np.int64)
        inside = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < self.occ.shape[1]) & (ij[:, 1] < self.occ.shape[0])
        out = np.zeros(len(ij))
        out[inside] = np.maximum(self.dist[ij[inside, 1], ij[inside, 0]] - self.res * math.sqrt(0.5), 0.0)
        return out


def hex_grid(m: RasterMap, r_c: float, rotation: float = 0.0) -> HexGrid:
    """Conservative hex grid: a cell is free when all its samples clear the footprint."""
    layout = Layout(r_c, origin=tuple(m.origin), rotation=rotation)
    w, h = m.size
    box = m.origin + np.array([[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]])
    qr = layout.world_to_cell(box)  # axial is linear in x, y: the corners bound the whole map
    q_min, r_min = qr.min(axis=0) - 2
    q_max, r_max = qr.max(axis=0) + 2
    qs, rs = np.meshgrid(np.arange(q_min, q_max + 1), np.arange(r_min, r_max + 1))
    cells = np.stack([qs.ravel(), rs.ravel()], axis=1)
    centres = layout.cell_to_world(cells)
    corners = layout.corners(cells)  # (N, 6, 2)
    mids = 0.5 * (corners + np.roll(corners, -1, axis=1))
    samples = np.concatenate([centres[:, None, :], corners, mids], axis=1)
    d = m.distance(samples.reshape(-1, 2)).reshape(len(cells), -1).min(axis=1)
    free = d >= FOOTPRINT  # distance() is already conservative by half a pixel diagonal
    states = np.where(free, CellState.FREE, CellState.OCCUPIED).astype(np.uint8).reshape(qs.shape)
    return HexGrid(layout, int(q_min), int(r_min), states)


def _box(occ: np.ndarray, res: float, x0: float, y0: float, x1: float, y1: float) -> None:
    occ[int(round(y0 / res)) : int(round(y1 / res)), int(round(x0 / res)) : int(round(x1 / res))] = True


def _walls(occ: np.ndarray, res: float, t: float = 0.3) -> None:
    h, w = occ.shape[0] * res, occ.shape[1] * res
    for box in ((0, 0, w, t), (0, h - t, w, h), (0, 0, t, h), (w - t, 0, w, h)):
        _box(occ, res, *box)


def parking_lot(n_stalls: int) -> tuple[RasterMap, list]:
    res, stall_w, depth, wall = 0.1, 3.6, 6.0, 0.3
    w = 6.0 + n_stalls * (stall_w + wall) + 6.0
    h = 24.0
    occ = np.zeros((int(h / res), int(w / res)), bool)
    _walls(occ, res)
    y_mouth = h - wall - depth
    x = 6.0
    goals = []
    _box(occ, res, 0, y_mouth, x, h)  # solid blocks either side of the stall row
    for _ in range(n_stalls):
        _box(occ, res, x, y_mouth, x + wall, h)  # divider
        goals.append(Pose(x + wall + stall_w / 2, y_mouth + 4.0))
        x += wall + stall_w
    _box(occ, res, x, y_mouth, w, h)
    start = Pose(3.5, 4.0, 0.0)
    return RasterMap(occ, res), [(start, g) for g in goals]


def l_corridor() -> tuple[RasterMap, list]:
    res, width = 0.1, 4.0
    occ = np.ones((int(36 / res), int(40 / res)), bool)
    occ[int(2 / res) : int((2 + width) / res), int(0.3 / res) : int(34 / res)] = False
    occ[int(2 / res) : int(35.7 / res), int((34 - width) / res) : int(34 / res)] = False
    return RasterMap(occ, res), [(Pose(3.0, 2 + width / 2, 0.0), Pose(34 - width / 2, 33.0))]


def forest(rng: np.random.Generator, instances: int) -> list[tuple[RasterMap, list]]:
    out = []
    for _ in range(instances):
        res, size = 0.1, 40.0
        occ = np.zeros((int(size / res), int(size / res)), bool)
        _walls(occ, res)
        posts: list[np.ndarray] = []
        for _ in range(4000):
            p = rng.uniform(5.0, size - 5.0, 2)
            if all(np.hypot(*(p - q)) >= 4.5 for q in posts):
                posts.append(p)
        yy, xx = np.mgrid[0 : occ.shape[0], 0 : occ.shape[1]]
        for p in posts:
            occ |= np.hypot((xx + 0.5) * res - p[0], (yy + 0.5) * res - p[1]) <= 0.2
        out.append((RasterMap(occ, res), [(Pose(2.5, size / 2, 0.0), Pose(size - 2.5, float(rng.uniform(5, size - 5))))]))
    return out


def real_map(name: str, rng: np.random.Generator, instances: int) -> tuple[RasterMap, list] | None:
    yaml_path = MAPS / f"{name}.yaml"
    if not yaml_path.is_file():
        return None
    meta = {}
    for line in yaml_path.read_text().splitlines():
        if ":" in line and not line.lstrip().startswith("#"):
            k, v = line.split(":", 1)
            meta[k.strip()] = v.split("#")[0].strip()
    img = cv2.imread(str(MAPS / meta["image"]), cv2.IMREAD_GRAYSCALE)
    p = (255.0 - img) / 255.0 if meta.get("negate", "0") == "0" else img / 255.0
    free = p < float(meta["free_thresh"])  # unknown counts as occupied
    occ = ~free[::-1]  # image row 0 is the top (largest y)
    res = float(meta["resolution"])
    origin = [float(v) for v in meta["origin"].strip("[]").split(",")[:2]]
    m = RasterMap(occ, res, origin)
    # start/goal: random pixels with room for the footprint plus a cell, 15 m apart
    ok = np.argwhere(m.dist >= FOOTPRINT + 1.6)
    pairs = []
    for _ in range(1000):
        if len(pairs) == instances or len(ok) == 0:
            break
        a, b = ok[rng.choice(len(ok), 2)]
        pa = m.origin + (a[::-1] + 0.5) * res
        pb = m.origin + (b[::-1] + 0.5) * res
        if np.hypot(*(pa - pb)) >= 15.0:
            pairs.append((Pose(float(pa[0]), float(pa[1])), Pose(float(pb[0]), float(pb[1]))))
    return m, pairs


def snap(grid: HexGrid, pose: Pose) -> tuple[int, int] | None:
    """The free cell nearest to the pose whose centre is within 1 m, or None."""
    free = grid.cells(CellState.FREE)
    if len(free) == 0:
        return None
    d = np.hypot(*(grid.layout.cell_to_world(free) - [pose.x, pose.y]).T)
    k = int(np.argmin(d))
    return (int(free[k, 0]), int(free[k, 1])) if d[k] <= 1.0 else None


def run_scenario(maps: list[tuple[RasterMap, list]], rho: float, timeout: float, rotation: float) -> dict:
    r_c = R_MIN / rho
    out = {"n": 0, "ok": 0, "reachable": 0, "ms": [], "len": [], "kappa": [], "fail": {}}
    model = auto_model(rho)
    for m, pairs in maps:
        grid = hex_grid(m, r_c, rotation)
        for start, goal in pairs:
            out["n"] += 1
            s, g = snap(grid, start), snap(grid, goal)
            if s is None or g is None:
                out["fail"]["FAR_ENDPOINT"] = out["fail"].get("FAR_ENDPOINT", 0) + 1
                continue
            out["reachable"] += search(grid, s, g, model="unconstrained", timeout_s=timeout).status is Status.OK
            t0 = time.perf_counter()
            res = plan(
                grid, s, g, r_min=R_MIN, start_yaw=start.yaw, model=model, timeout_s=timeout, obstacles=m,
                footprint_radius=FOOTPRINT,
            )  # fmt: skip
            dt = (time.perf_counter() - t0) * 1e3
            if not res.ok:
                key = res.status.name
                out["fail"][key] = out["fail"].get(key, 0) + 1
            if res.ok:
                assert res.certificate.ok
                out["ok"] += 1
                out["ms"].append(dt)
                out["len"].append(float(res.smooth.s[-1]))
                out["kappa"].append(float(np.abs(res.smooth.arcs[:, 3]).max()) * R_MIN)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=int, default=6, help="stalls / forests / pairs per real map")
    ap.add_argument("--timeout", type=float, default=5.0, help="search budget per plan (s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rho", type=float, nargs="+", default=list(RHOS), help="ratios r_min / r_c to run")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    # (scenario maps, grid rotation): the parking grid is turned so that a hex axis runs along the
    # stalls (a vertical run of pointy-top cells is a zig-zag 1.5 cells wide, which a 1.6 m stall
    # only holds at r_c <= 0.53 m)
    scenarios = {
        "(a) parking, 1.6 m free stalls": ([parking_lot(args.instances)], math.pi / 2),
        "(b) L corridor 4 m": ([l_corridor()], 0.0),
        "(c) forest of posts": (forest(rng, args.instances), 0.0),
    }
    for name in ("hybrid_astar_20220630", "hybrid_astar_parking_lot"):
        got = real_map(name, rng, args.instances)
        if got is not None:
            scenarios[f"(d) {name}"] = ([got], 0.0)
    print(f"car r_min = {R_MIN} m, footprint radius {FOOTPRINT} m; baseline = rho 3.329 (paper's c3, r_c = 1.50 m)")
    print("| scenario | rho | r_c m | model | solved | reachable | median plan ms | median length m | max abs(kappa) r_min | solved / baseline | failures |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, (maps, rotation) in scenarios.items():
        base = None
        for rho in args.rho:
            try:
                model = auto_model(rho).name
            except WindowDerivationError as exc:
                print(f"| {name} | {rho:g} | {R_MIN / rho:.3f} | impossible: {exc} | | | | | | | |")
                continue
            r = run_scenario(maps, rho, args.timeout, rotation)
            base = r["ok"] if base is None else base
            med = lambda v: f"{statistics.median(v):.1f}" if v else "-"  # noqa: E731
            ratio = f"{r['ok'] / base:.2f}" if base else ("-" if r["ok"] == 0 else "inf")
            print(
                f"| {name} | {rho:g} | {R_MIN / rho:.3f} | {model} | {r['ok']}/{r['n']} | {r['reachable']} | {med(r['ms'])} | "
                f"{med(r['len'])} | {max(r['kappa']) if r['kappa'] else float('nan'):.3f} | {ratio} | "
                + ", ".join(f"{k} {v}" for k, v in sorted(r["fail"].items()))
                + " |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
