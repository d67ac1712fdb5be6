"""The planners compared: OMPL (Dubins; RRT*, BIT*, RRTConnect + path simplifier), pyastar2d
(8-connected grid A*, raw and with a naive Chaikin smoothing), hexpath's ``unconstrained`` search
model and hexpath's full ``plan``.

Every peer gets the same :class:`Problem` (scenario, centre-allowed raster, clearance field) and
returns a :class:`Run` whose ``points`` (N, 2) are dense samples of the path it would hand to a
controller; :mod:`tools.bench.metrics` measures all of them with the same code. Times are wall
clock (``time.perf_counter``) around the planner call only: map preprocessing (the allowed
raster, pyastar2d's weight array, hexpath's hex grid) is done once per scenario and reported
apart. A peer whose package is not installed reports ``available = False`` and a reason.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from hexgrid import CellState, Layout, Obstacles, OccupancyRaster, inflate
from planner import Pose, search
from planner.planning import plan

from .metrics import ClearanceField, PathMetrics, arc_points, path_metrics
from .scenarios import Scenario, open_field

#: hexpath c3 model: r_min / r_c <= 3.329 (design.md section 4); the grid uses the largest cells.
C3_RATIO = 3.329
OMPL_SEED = 20261215


@dataclass
class Problem:
    """One scenario with its shared preprocessing."""

    scenario: Scenario

    @cached_property
    def allowed(self) -> np.ndarray:
        return self.scenario.allowed

    @cached_property
    def clearance(self) -> ClearanceField:
        return ClearanceField(self.scenario.raster)

    def pixel(self, pose: tuple[float, float, float]) -> tuple[int, int]:
        r, c, _ = self.scenario.raster.pixel_of(np.array([pose[:2]]))
        return int(r[0]), int(c[0])

    def metrics(self, run: "Run") -> PathMetrics:
        """The one measurement every peer's path gets (tools.bench.metrics.path_metrics)."""
        sc = self.scenario
        return path_metrics(
            run.points, raster=sc.raster, allowed=self.allowed, clearance=self.clearance,
            r_min_m=sc.r_min_m, footprint_m=sc.footprint_m, start=sc.start, goal=sc.goal,
        )  # fmt: skip


@dataclass
class Run:
    """One planner call. ``status`` is "ok" or a short failure word; ``points`` the path or None."""

    peer: str
    scenario: str
    seed: int
    status: str
    time_s: float
    points: np.ndarray | None = None
    honours_headings: bool = False
    extra: dict = field(default_factory=dict)

    @property
    def found(self) -> bool:
        return self.status == "ok" and self.points is not None and len(self.points) >= 2


class Peer:
    """Base: ``name``, ``available`` / ``reason`` (an optional package is missing)."""

    name = "peer"
    available = True
    reason = ""
    prep_s: dict[str, float] = {}  # per-scenario preprocessing time (s), for peers that report it

    def prepare(self, problem: Problem) -> None:
        """Per-scenario preprocessing outside the timed call (default: none)."""

    def warm_up(self) -> None:
        """One untimed call on a tiny problem before any timing (JIT compilation; default: none)."""

    def run(self, problem: Problem, seed: int) -> Run:
        raise NotImplementedError


# ---------------------------------------------------------------------------------------------
# OMPL


def _import_ompl():
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    return ob, og, ou


_OMPL_SEEDED = False


class OmplPeer(Peer):
    """OMPL geometric planning in a Dubins state space (turning radius r_min, forward only).

    The validity checker reads the centre-allowed raster at the state's pixel; motions are checked
    every <= res / 2 along the Dubins curve (state validity checking resolution = res / 2 divided
    by the space's maximum extent). After ``solve(budget)`` an exact solution is simplified with
    ``SimpleSetup.simplifySolution`` (OMPL's PathSimplifier; at most ``simplify_s``, counted in
    the plan time), then interpolated along its Dubins curves every ~0.025 m. OMPL's global seed is
    fixed once per process; the "seed" of a run is the repeat index (each planner instance draws a
    new seed from OMPL's seed sequence).
    """

    _PLANNERS = ("RRTstar", "BITstar", "RRTConnect")

    def __init__(self, planner: str, budget_s: float, simplify_s: float = 0.2) -> None:
        if planner not in self._PLANNERS:
            raise ValueError(f"unknown OMPL planner {planner!r}; choose one of {self._PLANNERS}")
        self.planner = planner
        self.budget_s = float(budget_s)
        self.simplify_s = float(simplify_s)
        self.name = f"OMPL {planner} {self.budget_s:g}s"
        try:
            self._ob, self._og, self._ou = _import_ompl()
            self._ob.DubinsStateSpace  # noqa: B018 - the bindings must have what we use
            getattr(self._og, planner)
            self._og.PathSimplifier  # noqa: B018
        except (ImportError, AttributeError) as exc:
            self.available = False
            self.reason = f"ompl not usable: {exc}"
            return
        global _OMPL_SEEDED
        if not _OMPL_SEEDED:
            self._ou.RNG.setSeed(OMPL_SEED)
            self._ou.setLogLevel(self._ou.LogLevel.LOG_NONE)
            _OMPL_SEEDED = True

    def run(self, problem: Problem, seed: int) -> Run:
        ob, og = self._ob, self._og
        sc = problem.scenario
        raster = sc.raster
        allowed = problem.allowed
        h, w = raster.shape
        x0, y0 = raster.origin
        res = raster.resolution_m

        space = ob.DubinsStateSpace(sc.r_min_m)
        bounds = ob.RealVectorBounds(2)
        xmin, ymin, xmax, ymax = raster.extent
        bounds.setLow(0, xmin)
        bounds.setLow(1, ymin)
        bounds.setHigh(0, xmax)
        bounds.setHigh(1, ymax)
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)

        checks = [0]

        def valid(state) -> bool:
            checks[0] += 1
            c = math.floor((state.getX() - x0) / res)
            r = math.floor((state.getY() - y0) / res)
            return 0 <= r < h and 0 <= c < w and bool(allowed[r, c])

        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        space.setup()
        si.setStateValidityCheckingResolution(0.5 * res / space.getMaximumExtent())
        start, goal = space.allocState(), space.allocState()
        for st, pose in ((start, sc.start), (goal, sc.goal)):
            st.setX(pose[0])
            st.setY(pose[1])
            st.setYaw((pose[2] + math.pi) % (2.0 * math.pi) - math.pi)  # SO2 bounds are [-pi, pi)
        ss.setStartAndGoalStates(start, goal)
        ss.setPlanner(getattr(og, self.planner)(si))
        t0 = time.perf_counter()
        solved = ss.solve(self.budget_s)
        exact = bool(solved) and ss.haveExactSolutionPath()
        if exact:
            ss.simplifySolution(self.simplify_s)
        elapsed = time.perf_counter() - t0
        extra = {"state_checks": checks[0]}
        if not exact:
            return Run(self.name, sc.name, seed, "no solution", elapsed, honours_headings=True, extra=extra)
        path = ss.getSolutionPath()
        # exact Dubins samples at about 0.025 m: OMPL splits the count over segments with rounding, and
        # every gap must stay under the metrics' 0.05 m or it is subdivided along a chord
        path.interpolate(max(int(math.ceil(path.length() / 0.025)) + 1, 2))
        pts = np.array([(path.getState(i).getX(), path.getState(i).getY()) for i in range(path.getStateCount())])
        return Run(
            self.name,
            sc.name,
            seed,
            "ok",
            elapsed,
            pts,
            honours_headings=True,
            extra={**extra, "ompl_length": float(path.length())},
        )


# ---------------------------------------------------------------------------------------------
# pyastar2d


def chaikin(xy: np.ndarray, iterations: int = 3) -> np.ndarray:
    """Chaikin corner cutting (each segment -> its 1/4 and 3/4 points), end points kept."""
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    for _ in range(iterations):
        if len(p) < 3:
            break
        q = 0.75 * p[:-1] + 0.25 * p[1:]
        r = 0.25 * p[:-1] + 0.75 * p[1:]
        p = np.vstack([p[:1], np.stack([q, r], axis=1).reshape(-1, 2), p[-1:]])
    return p


class PyAstarPeer(Peer):
    """pyastar2d (C++ A*, 8-connected) over the centre-allowed raster (disallowed pixels weigh inf).
    pyastar2d charges the entered pixel's weight per move, diagonals included (a Chebyshev metric),
    so among equal-cost paths it returns zig-zags; that is the library as shipped. No headings, no
    curvature. ``smooth_iterations`` > 0 applies Chaikin corner cutting to the pixel-centre path:
    the "naive smoothing" a user might bolt on; its curvature and collisions are what the row shows."""

    def __init__(self, smooth_iterations: int = 0) -> None:
        self.smooth_iterations = int(smooth_iterations)
        self.name = "pyastar2d" + (f" + Chaikin x{smooth_iterations}" if smooth_iterations else "")
        try:
            import pyastar2d

            self._astar = pyastar2d.astar_path
        except ImportError as exc:
            self.available = False
            self.reason = f"pyastar2d not installed: {exc}"
        self._weights: dict[str, np.ndarray] = {}

    def prepare(self, problem: Problem) -> None:
        w = np.where(problem.allowed, 1.0, np.inf).astype(np.float32)
        self._weights[problem.scenario.name] = w

    def run(self, problem: Problem, seed: int) -> Run:
        sc = problem.scenario
        weights = self._weights[sc.name]
        t0 = time.perf_counter()
        path = self._astar(weights, problem.pixel(sc.start), problem.pixel(sc.goal), allow_diagonal=True)
        if path is not None and self.smooth_iterations:
            pts = chaikin(sc.raster.pixel_centres(path[:, 0], path[:, 1]), self.smooth_iterations)
        elapsed = time.perf_counter() - t0
        if path is None:
            return Run(self.name, sc.name, seed, "no path", elapsed)
        if not self.smooth_iterations:
            pts = sc.raster.pixel_centres(path[:, 0], path[:, 1])
        return Run(self.name, sc.name, seed, "ok", elapsed, pts, extra={"pixels": int(len(path))})


# ---------------------------------------------------------------------------------------------
# hexpath


def hex_layout(sc: Scenario):
    """The hex layout of a scenario: r_c = r_min / 3.329 (the c3 model's largest cells), cell (0, 0)
    centred on the start position, rotation 0."""
    return Layout(sc.r_min_m / C3_RATIO, origin=(sc.start[0], sc.start[1]))


class _HexpathBase(Peer):
    # shared by both hexpath peers: the grid and obstacles of a scenario are built once
    _grids: dict[str, object] = {}
    _obstacles: dict[str, object] = {}
    prep_s: dict[str, float] = {}

    def prepare(self, problem: Problem) -> None:
        """Inflate the scenario's obstacle raster into a hex grid once and build the raw-obstacle
        distance structure the certificate reads (timed as prep, not plan)."""
        sc = problem.scenario
        if sc.name in self._grids:
            return
        states = np.where(sc.raster.obstacle, CellState.OCCUPIED, CellState.FREE).astype(np.uint8)
        raster = OccupancyRaster(states, sc.raster.resolution_m, (*sc.raster.origin, 0.0))
        t0 = time.perf_counter()
        obstacles = Obstacles.from_raster(raster)
        grid = inflate(obstacles, hex_layout(sc), sc.footprint_m)
        obstacles.distance(np.array([sc.start[:2]]))  # builds its lookup structures once
        self.prep_s[sc.name] = time.perf_counter() - t0
        self._grids[sc.name] = grid
        self._obstacles[sc.name] = obstacles

    def _cells(self, problem: Problem):
        sc = problem.scenario
        grid = self._grids[sc.name]
        ends = grid.layout.world_to_cell(np.array([sc.start[:2], sc.goal[:2]]))
        return grid, tuple(int(v) for v in ends[0]), tuple(int(v) for v in ends[1])

    def warm_up(self) -> None:
        """Plan once on the empty open field so numba's compilation (or cache load) is not timed."""
        sc = Scenario(
            name="_warm_up",
            kind="synthetic",
            description="",
            raster=open_field(),
            r_min_m=2.0,
            footprint_m=0.3,
            start=(4.0, 8.0, 0.0),
            goal=(12.0, 10.0, math.pi / 2),
        )
        problem = Problem(sc)
        self.prepare(problem)
        self.run(problem, 0)
        del self._grids[sc.name], self._obstacles[sc.name], self.prep_s[sc.name]


class HexpathUnconstrainedPeer(_HexpathBase):
    """hexpath's A* with model="unconstrained": any chain of adjacent free hex cells, no curvature
    cost, no headings; the path is the polyline of cell centres (the baseline of the search)."""

    name = "hexpath unconstrained"

    def run(self, problem: Problem, seed: int) -> Run:
        sc = problem.scenario
        grid, start, goal = self._cells(problem)
        t0 = time.perf_counter()
        res = search(grid, start, goal, model="unconstrained", timeout_s=30.0)
        elapsed = time.perf_counter() - t0
        if res.path is None:
            return Run(self.name, sc.name, seed, res.status.value, elapsed)
        pts = grid.layout.cell_to_world(res.path.cells)
        return Run(
            self.name, sc.name, seed, "ok", elapsed, pts, extra={"expansions": res.expansions, "cells": len(pts)}
        )


class HexpathPlanPeer(_HexpathBase):
    """hexpath's full ``plan``: c3 curvature-constrained A* with start and goal headings, ribbon
    smoother, certificate (clearance to the same raw obstacles, same footprint). The path is the
    smoother's arcs sampled exactly every <= 0.05 m."""

    name = "hexpath plan"

    def run(self, problem: Problem, seed: int) -> Run:
        sc = problem.scenario
        grid = self._grids[sc.name]
        obstacles = self._obstacles[sc.name]
        t0 = time.perf_counter()
        result = plan(
            grid,
            Pose(sc.start[0], sc.start[1], sc.start[2]),
            Pose(sc.goal[0], sc.goal[1], sc.goal[2]),
            r_min=sc.r_min_m,
            obstacles=obstacles,
            footprint_radius=sc.footprint_m,
            timeout_s=30.0,
        )
        elapsed = time.perf_counter() - t0
        extra = {
            "certificate": result.certificate.as_dict() if result.certificate is not None else None,
            "research_attempts": result.research_attempts,
            "timing": dict(result.timing),
            "message": result.message,
        }
        if not result.ok or result.smooth is None:
            return Run(self.name, sc.name, seed, result.status.value, elapsed, honours_headings=True, extra=extra)
        pts = arc_points(result.smooth.arcs)
        return Run(self.name, sc.name, seed, "ok", elapsed, pts, honours_headings=True, extra=extra)


def default_peers(budgets_s: tuple[float, ...] = (1.0, 5.0)) -> list[Peer]:
    """The suite's peers in report order."""
    peers: list[Peer] = [HexpathPlanPeer(), HexpathUnconstrainedPeer(), PyAstarPeer(0), PyAstarPeer(3)]
    for budget in budgets_s:
        peers += [OmplPeer(p, budget) for p in ("RRTConnect", "RRTstar", "BITstar")]
    return peers
