"""Planner invariants under load: random maps, layouts, poses and turning radii.

    python -m tools.stress_planner [--instances 1000] [--seed 0]

Every :func:`planner.plan` result must be either a failure code with a one-line message and no
certified path, or OK with a path whose certificate is ok and which passes independent checks
(:func:`check_result`): every grid-path cell free and consecutive cells neighbours, the first and
last cells the start and goal, the sampled curvature within 1/r_min, the samples continuous (step
<= 2 x spacing), and the input grid unmodified. Prints the outcome counts and the
SMOOTHING_FAILED rate among instances where the first search found a grid path (and how many of
those are starts that can drive no admissible path, NO_DRIVABLE_START); exits 1 on any
violated invariant. ``tests/robustness/test_planner_invariants.py`` runs the same generator on a
few hundred small instances.
"""

from __future__ import annotations

import argparse
import collections
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from hexgrid import CellState, HexGrid, Layout, hex_distance
from planner import Pose, Status, plan
from planner.planning import NO_DRIVABLE_START

#: r_min / r_c range of the c3 model (design.md section 4): the instances stay within it.
RATIO_RANGE = (1.0, 3.329)


@dataclass(frozen=True)
class Instance:
    grid: HexGrid
    start: Pose
    goal: Pose
    r_min: float


def random_instance(rng: np.random.Generator, max_side: int = 24) -> Instance:
    """A random rotated hex grid (random density of occupied cells and a few walls), start and goal
    poses anywhere inside random free cells (random yaw or none), r_min within RATIO_RANGE."""
    r_c = float(rng.uniform(0.3, 2.0))
    layout = Layout(r_c, origin=tuple(rng.uniform(-50, 50, 2)), rotation=float(rng.uniform(-math.pi, math.pi)))
    h, w = (int(v) for v in rng.integers(6, max_side + 1, 2))
    states = np.where(rng.random((h, w)) < rng.uniform(0.0, 0.25), CellState.OCCUPIED, CellState.FREE).astype(np.uint8)
    for _ in range(int(rng.integers(0, 3))):  # walls with a gap
        row = int(rng.integers(0, h))
        states[row, :] = CellState.OCCUPIED
        gap = int(rng.integers(0, w))
        states[row, gap : gap + int(rng.integers(2, 5))] = CellState.FREE
    if rng.random() < 0.1:
        states[rng.random((h, w)) < 0.05] = CellState.UNKNOWN
    grid = HexGrid(layout, int(rng.integers(-5, 6)), int(rng.integers(-5, 6)), states)
    free = grid.cells(CellState.FREE)
    if len(free) < 2:
        free = grid.cells(CellState.OCCUPIED)  # a failure instance: start and goal occupied

    def pose(cell: np.ndarray) -> Pose:
        centre = layout.cell_to_world(cell[None, :])[0]
        ang, rad = rng.uniform(0, 2 * math.pi), rng.uniform(0, 0.8 * r_c)  # inside the inscribed circle
        yaw = None if rng.random() < 0.3 else float(rng.uniform(-math.pi, math.pi))
        return Pose(float(centre[0] + rad * math.cos(ang)), float(centre[1] + rad * math.sin(ang)), yaw)

    i, j = rng.choice(len(free), 2, replace=False)
    return Instance(grid, pose(free[i]), pose(free[j]), float(rng.uniform(*RATIO_RANGE) * r_c))


def check_result(inst: Instance, result: Any, states_before: bytes) -> list[str]:
    """The invariants a plan result must satisfy (empty list: all hold)."""
    bad = []
    if inst.grid.states.tobytes() != states_before:
        bad.append("the input grid was modified")
    if not isinstance(result.status, Status):
        return bad + [f"status {result.status!r} is not a Status"]
    if not result.message or "\n" in result.message:
        bad.append(f"message is not one line: {result.message!r}")
    if result.status is not Status.OK:
        if result.ok:
            bad.append("a failure reports ok")
        return bad
    cert, sm, cells = result.certificate, result.smooth, result.search.path.cells
    if cert is None or not cert.ok:
        return bad + ["OK without an ok certificate"]
    grid = inst.grid
    if not np.all(grid.state(cells) == CellState.FREE):
        bad.append("a grid-path cell is not free")
    if len(cells) > 1 and not np.all(hex_distance(cells[:-1], cells[1:]) == 1):
        bad.append("consecutive grid-path cells are not neighbours")
    lay = grid.layout
    for which, pose, cell in (("start", inst.start, cells[0]), ("goal", inst.goal, cells[-1])):
        want = lay.world_to_cell(np.array([[pose.x, pose.y]]))[0]
        if tuple(want) != tuple(cell):
            bad.append(f"the {which} cell is {tuple(cell)}, the {which} pose is in {tuple(want)}")
    if np.max(np.abs(sm.kappa)) > 1.0 / inst.r_min * (1 + 1e-6):
        bad.append(f"sampled |kappa| {np.max(np.abs(sm.kappa)):.6g} > 1/r_min {1 / inst.r_min:.6g}")
    if not (abs(cert.max_abs_kappa) <= cert.kappa_limit * (1 + 1e-9)):
        bad.append("certificate curvature above its limit")
    if cert.min_margin_to_corridor < -1e-9:
        bad.append(f"path leaves its cells by {-cert.min_margin_to_corridor:.3g} m")
    steps = np.hypot(np.diff(sm.x), np.diff(sm.y))
    spacing = lay.r_c / 4.0
    if steps.size and steps.max() > 2 * spacing + 1e-9:
        bad.append(f"samples jump {steps.max():.3g} m (> 2 x spacing)")
    if math.hypot(sm.x[0] - inst.start.x, sm.y[0] - inst.start.y) > 1e-6:
        bad.append("the smooth path does not start at the start position")
    return bad


def run(instances: int, seed: int, max_side: int = 24) -> dict[str, Any]:
    """Plan ``instances`` random instances; outcome counts, violations, smoothing-failure rate."""
    rng = np.random.default_rng(seed)
    counts: collections.Counter[str] = collections.Counter()
    violations: list[str] = []
    searched_ok = smoothing_failed = no_start = researched = 0
    t0 = time.perf_counter()
    for k in range(instances):
        inst = random_instance(rng, max_side)
        before = inst.grid.states.tobytes()
        result = plan(inst.grid, inst.start, inst.goal, r_min=inst.r_min, timeout_s=5.0)
        counts[result.status.value] += 1
        for v in check_result(inst, result, before):
            violations.append(f"instance {k}: {v}")
        if result.status is Status.OK or result.status is Status.SMOOTHING_FAILED:
            searched_ok += 1
            smoothing_failed += result.status is Status.SMOOTHING_FAILED
            no_start += result.message.startswith(NO_DRIVABLE_START)
            researched += result.research_attempts > 0
    return {"counts": dict(counts), "violations": violations, "searched_ok": searched_ok,
            "smoothing_failed": smoothing_failed, "no_drivable_start": no_start, "researched": researched,
            "seconds": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-side", type=int, default=24, help="largest grid side (cells)")
    args = ap.parse_args(argv)
    r = run(args.instances, args.seed, args.max_side)
    n = r["searched_ok"]
    rate = r["smoothing_failed"] / n if n else 0.0
    print(f"instances: {args.instances} (seed {args.seed}, grids up to {args.max_side}x{args.max_side}) "
          f"in {r['seconds']:.0f} s")
    print("| status | count |\n| --- | ---: |")
    for k, v in sorted(r["counts"].items(), key=lambda kv: -kv[1]):
        print(f"| {k} | {v} |")
    nd = r["no_drivable_start"]
    other = r["smoothing_failed"] - nd
    print(f"\nsearch found a grid path: {n}; "
          f"SMOOTHING_FAILED among them: {r['smoothing_failed']} ({100 * rate:.2f} %), "
          f"of which the start pose can drive no admissible path's first cells ({NO_DRIVABLE_START}): {nd}; "
          f"other SMOOTHING_FAILED: {other} ({100 * other / max(n - nd, 1):.2f} % of the rest); "
          f"solved only after re-search: {r['researched']}")
    print(f"invariant violations: {len(r['violations'])}")
    for v in r["violations"][:20]:
        print(f"- {v}")
    return 1 if r["violations"] else 0


if __name__ == "__main__":
    sys.exit(main())
