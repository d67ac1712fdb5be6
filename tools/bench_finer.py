"""Scenario benchmark for finer cells: a 5 m-radius car (1 m footprint radius) at rho = r_min / r_c
= 3.329 (the paper's c3 model, the baseline), 5, 7, 10, 11, 12 and 13 (derived window rules, model
"auto"), with an independent forward-drivability reference (OMPL) and a per-instance diagnosis.

    /work/venv/bin/python tools/bench_finer.py [--instances 6] [--timeout 5] [--rho ...] [--detail 13]

Scenarios (occupancy rasters, 0.1 m pixels unless the map says otherwise):
(a) parking lot: stalls 3.6 m wide between 0.3 m dividers (1.6 m free after the 1 m inflation),
    6 m deep, off an aisle; the car starts in the aisle heading east, the goal is 4 m inside a
    stall (one instance per stall);
(b) L-shaped corridor 4 m wide (2 m free after inflation), start heading along the first leg;
(c) random forest of 0.2 m posts at least 4.5 m apart, 40 x 40 m, start heading east;
(d) the real maps hybrid_astar_20220630 and hybrid_astar_parking_lot (../shared/data/maps), random
    free start (heading free) and goal at least 15 m apart.
Goal headings are free. "drivable" counts the instances for which OMPL's BIT* in a forward-only
Dubins space (turning radius 5 m, the centre restricted to pixels at least the footprint radius
from every obstacle pixel square; start yaw as given or any of 12, goal yaw any of 12) finds a
path within ``--ompl-budget`` seconds: the reference for "a 5 m-radius car can physically drive
it". "reachable" counts the instances the unconstrained search (any adjacent step) connects on
the same hex grid: an upper bound of what any curvature rule can solve at that cell size.
Hex cells are conservatively free: every sample of the hexagon (centre, corners, edge midpoints)
is at least the footprint radius from the nearest occupied (or unknown) pixel square. Start and
goal are snapped to the nearest free cell within 1 m (the start keeps its yaw); an endpoint with
no free cell that close counts as a failure (FAR_ENDPOINT). Every OK plan is certified
(planner.certify, including 1 m clearance to the raw obstacles).

``--detail RHO`` then diagnoses every instance that RHO does not solve: solved at one of the finer
``--finer`` ratios ("(iii) cells too coarse"), else not drivable per OMPL ("(i) not drivable
forward"), else solved with the start heading left free ("(ii) start pose"), else, when OMPL
finds no forward path that stays inside the free cells at RHO (at the scenario's lattice rotation
and turned by 15 and 30 deg), "(iv) the free cells hold no forward path": no planner confined to
the cells, as the smoother is, can solve it at that cell size; else "unresolved".
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hexgrid import CellState, HexGrid, Layout  # noqa: E402
from planner import Pose, Status, plan, search  # noqa: E402
from planner.derived_model import auto_model  # noqa: E402
from planner.windows import WindowDerivationError  # noqa: E402
from tools.bench.scenarios import MapRaster  # noqa: E402

R_MIN = 5.0
FOOTPRINT = 1.0
RHOS = (3.329, 5.0, 7.0, 10.0, 11.0, 12.0, 13.0)
MAPS = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "maps"


class RasterMap:
    """An occupancy raster (rows, cols) bool, row 0 at y = origin y, with its distance field."""

    def __init__(self, occupied: np.ndarray, resolution: float, origin=(0.0, 0.0)) -> None:
        self.occ = occupied
        self.res = float(resolution)
        self.origin = np.asarray(origin, dtype=float)
        # m to the nearest occupied pixel centre; outside the raster counts as occupied (a real map's
        # border is unknown space), as in tools.bench's MapRaster
        self.dist = ndimage.distance_transform_edt(~np.pad(occupied, 1, constant_values=True))[1:-1, 1:-1] * self.res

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


def l_corridor(width: float = 4.0) -> tuple[RasterMap, list]:
    """An L of two corridors ``width`` (m) wide meeting at a 90 deg corner; start heading along
    the first leg, goal near the end of the second."""
    res = 0.1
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


def free_cells_region(grid: HexGrid) -> Callable[[float, float], bool]:
    """The union of the grid's free cells as a point test (x, y in m): the region every
    cell-confined path (the smoother's) must stay in."""
    free = grid.states == CellState.FREE
    rows, cols = free.shape

    def inside(x: float, y: float) -> bool:
        q, r = grid.layout.world_to_cell(np.array([[x, y]]))[0]
        i, j = int(r) - grid.r0, int(q) - grid.q0
        return 0 <= i < rows and 0 <= j < cols and bool(free[i, j])

    return inside


def ompl_drivable(
    m: RasterMap, start: Pose, goal: Pose, budget_s: float, region: Callable[[float, float], bool] | None = None
) -> bool:
    """True when OMPL's BIT* finds a forward Dubins path (radius R_MIN) from ``start`` to ``goal``
    whose centre stays on pixels (at most 0.1 m) at least FOOTPRINT from every obstacle pixel
    square, the outside of the map counting as obstacle, or inside ``region`` when given (e.g.
    :func:`free_cells_region`) (start yaw as given, else any of 12; goal yaw any of 12), stopping
    at the first solution. False after ``budget_s`` without one: evidence, not proof, of an
    instance no forward car can drive (in that region)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    # on pixels of at most 0.1 m, so that the reference is not more conservative than the hex cells
    factor = max(1, math.ceil(m.res / 0.1 - 1e-9))
    raster = MapRaster(m.occ, m.res, tuple(m.origin)).upsampled(factor)
    allowed, res = raster.allowed(FOOTPRINT), raster.resolution_m
    h, w = allowed.shape

    def on_allowed_pixel(x: float, y: float) -> bool:
        c = math.floor((x - m.origin[0]) / res)
        r = math.floor((y - m.origin[1]) / res)
        return 0 <= r < h and 0 <= c < w and bool(allowed[r, c])

    inside = on_allowed_pixel if region is None else region
    space = ob.DubinsStateSpace(R_MIN)
    bounds = ob.RealVectorBounds(2)
    for axis, (lo, size) in enumerate(zip(m.origin, m.size)):
        bounds.setLow(axis, float(lo))
        bounds.setHigh(axis, float(lo + size))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)

    ss.setStateValidityChecker(lambda state: bool(inside(state.getX(), state.getY())))
    si = ss.getSpaceInformation()
    space.setup()
    si.setStateValidityCheckingResolution(0.5 * res / space.getMaximumExtent())
    yaws = [k * math.pi / 6 - math.pi for k in range(12)]
    for yaw in [start.yaw] if start.yaw is not None else yaws:
        st = space.allocState()
        st.setX(start.x)
        st.setY(start.y)
        st.setYaw((yaw + math.pi) % (2 * math.pi) - math.pi)
        ss.addStartState(st)
    goals = ob.GoalStates(si)
    for yaw in yaws:
        g = space.allocState()
        g.setX(goal.x)
        g.setY(goal.y)
        g.setYaw(yaw)
        goals.addState(g)
    ss.setGoal(goals)
    objective = ob.PathLengthOptimizationObjective(si)
    objective.setCostThreshold(ob.Cost(math.inf))  # any solution satisfies: stop at the first
    ss.setOptimizationObjective(objective)
    ss.setPlanner(og.BITstar(si))
    return bool(ss.solve(budget_s)) and ss.haveExactSolutionPath()


def plan_instance(grid: HexGrid, m: RasterMap, start: Pose, goal: Pose, model, timeout: float) -> tuple[str, dict]:
    """Plan one instance on ``grid``: (status name or FAR_ENDPOINT, measures of an OK plan)."""
    s, g = snap(grid, start), snap(grid, goal)
    if s is None or g is None:
        return "FAR_ENDPOINT", {}
    reachable = search(grid, s, g, model="unconstrained", timeout_s=timeout).status is Status.OK
    t0 = time.perf_counter()
    res = plan(
        grid, s, g, r_min=R_MIN, start_yaw=start.yaw, model=model, timeout_s=timeout, obstacles=m,
        footprint_radius=FOOTPRINT,
    )  # fmt: skip
    out = {"reachable": reachable, "ms": (time.perf_counter() - t0) * 1e3}
    if res.search is not None and res.search.time_s > 0 and res.search.expansions > 0:
        out["eps"] = res.search.expansions / res.search.time_s
    if res.ok:
        assert res.certificate.ok
        out["len"] = float(res.smooth.s[-1])
        out["kappa"] = float(np.abs(res.smooth.arcs[:, 3]).max()) * R_MIN
    return res.status.name, out


def run_scenario(
    maps: list[tuple[RasterMap, list]], rho: float, timeout: float, rotation: float
) -> list[tuple[str, dict]]:
    """(status, measures) of every instance of a scenario at rho (plan_instance)."""
    model = auto_model(rho)
    out = []
    for m, pairs in maps:
        grid = hex_grid(m, R_MIN / rho, rotation)
        out += [plan_instance(grid, m, start, goal, model, timeout) for start, goal in pairs]
    return out


def diagnose(
    maps: list[tuple[RasterMap, list]],
    rotation: float,
    rho: float,
    runs: list[tuple[str, dict]],
    drivable: list[bool],
    finer: list[float],
    timeout: float,
    ompl_budget: float,
) -> list[tuple[int, str, list[str]]]:
    """(instance number, category, evidence) of every instance not solved at rho (module doc):
    every check runs, so that a hex plan found where OMPL found none shows up too."""
    rows = []
    k = 0
    for m, pairs in maps:
        for start, goal in pairs:
            (status, _), drv = runs[k], drivable[k]
            k += 1
            if status == "OK":
                continue
            evidence = [f"{status} at rho {rho:g}", f"OMPL: {'path' if drv else 'no path'}"]
            free_yaw = False
            if start.yaw is not None:
                grid = hex_grid(m, R_MIN / rho, rotation)
                st, _ = plan_instance(grid, m, Pose(start.x, start.y), goal, auto_model(rho), timeout)
                evidence.append(f"start heading free: {st}")
                free_yaw = st == "OK"
            solved_at = None
            for r in finer:
                try:
                    model = auto_model(r)
                except WindowDerivationError:
                    evidence.append(f"rho {r:g}: no rule")
                    continue
                st, _ = plan_instance(hex_grid(m, R_MIN / r, rotation), m, start, goal, model, timeout)
                evidence.append(f"rho {r:g}: {st}")
                if st == "OK":
                    solved_at = r
                    break
            # can any forward path stay inside the free cells at rho, at the scenario's lattice
            # rotation or turned by 15 or 30 deg (the hexagon repeats every 60)?
            held = []
            if drv:
                for turn in (0.0, 15.0, 30.0):
                    grid = hex_grid(m, R_MIN / rho, rotation + math.radians(turn))
                    if ompl_drivable(m, start, goal, ompl_budget, free_cells_region(grid)):
                        held.append(turn)
                turns = ", ".join(f"+{t:g}" for t in held) or "none"
                evidence.append(
                    f"OMPL inside the free cells at rho {rho:g}, lattice turned +0/+15/+30 deg: path at {turns}"
                )
            if solved_at is not None:
                cat = f"(iii) cells too coarse: solved at rho {solved_at:g}"
            elif not drv:
                cat = "(i) not drivable forward (OMPL finds no path)"
            elif free_yaw:
                cat = "(ii) start pose: solved with the start heading free"
            elif not held:
                cat = f"(iv) the free cells at rho {rho:g} hold no forward path (conservative cells)"
            else:
                cat = "unresolved: drivable per OMPL, inside the free cells too, no ratio tried solves it"
            rows.append((k, cat, evidence))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=int, default=6, help="stalls / forests / pairs per real map")
    ap.add_argument("--timeout", type=float, default=5.0, help="search budget per plan (s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rho", type=float, nargs="+", default=list(RHOS), help="ratios r_min / r_c to run")
    ap.add_argument("--ompl-budget", type=float, default=20.0, help="OMPL BIT* budget per instance (s)")
    ap.add_argument(
        "--detail", type=float, default=None, help="diagnose the instances not solved at this rho (default: largest --rho)"
    )
    ap.add_argument("--finer", type=float, nargs="+", default=[20.0], help="ratios tried by --detail")
    args = ap.parse_args(argv)
    if args.detail is None:
        args.detail = max(args.rho)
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
    drivable = {
        name: [ompl_drivable(m, start, goal, args.ompl_budget) for m, pairs in maps for start, goal in pairs]
        for name, (maps, _) in scenarios.items()
    }
    print(
        "| scenario | rho | r_c m | model | solved | drivable | solved / drivable | reachable | median plan ms | "
        "median expansions/s | "
        "median length m | max abs(kappa) r_min | solved / baseline | failures (drivable instances) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    details = []
    for name, (maps, rotation) in scenarios.items():
        base = None
        drv = drivable[name]
        for rho in args.rho:
            try:
                model = auto_model(rho).name
            except WindowDerivationError as exc:
                print(f"| {name} | {rho:g} | {R_MIN / rho:.3f} | impossible: {exc} | | | | | | | | | | |")
                continue
            runs = run_scenario(maps, rho, args.timeout, rotation)
            ok = [m for st, m in runs if st == "OK"]
            base = len(ok) if base is None else base
            fail: dict[str, int] = {}
            for (st, _), d in zip(runs, drv):
                if st != "OK" and d:
                    fail[st] = fail.get(st, 0) + 1
            med = lambda key: f"{statistics.median(m[key] for m in ok):.1f}" if ok else "-"  # noqa: E731
            ratio = f"{len(ok) / base:.2f}" if base else ("-" if not ok else "inf")
            solved_drv = sum(st == "OK" and d for (st, _), d in zip(runs, drv))
            kappa = max((m["kappa"] for m in ok), default=float("nan"))
            eps = [m["eps"] for _, m in runs if "eps" in m]
            eps_txt = f"{statistics.median(eps):.3g}" if eps else "-"
            print(
                f"| {name} | {rho:g} | {R_MIN / rho:.3f} | {model} | {len(ok)}/{len(runs)} | {sum(drv)} | "
                f"{solved_drv}/{sum(drv)} | {sum(m.get('reachable', False) for _, m in runs)} | {med('ms')} | "
                f"{eps_txt} | "
                f"{med('len')} | {kappa:.3f} | {ratio} | "
                + ", ".join(f"{k} {v}" for k, v in sorted(fail.items()))
                + " |",
                flush=True,
            )
            if rho == args.detail:
                details += [(name, *row) for row in diagnose(maps, rotation, rho, runs, drv, args.finer, args.timeout, args.ompl_budget)]
    print(f"\nInstances not solved at rho = {args.detail:g}:\n")
    print("| scenario | instance | category | evidence |")
    print("| --- | --- | --- | --- |")
    for name, k, cat, evidence in details:
        print(f"| {name} | {k} | {cat} | {'; '.join(evidence)} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
