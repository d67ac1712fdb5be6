"""Benchmark of the ribbon smoother and of plan()'s re-search fallback.

Prints a table: per path length, the median CPU time of smooth() (after JIT) over random
admissible paths, its success rate, and a same-process baseline: the greedy single-arc funnel
(the literal "RibbonArc" reading of the paper, ribbon-and-primitives.md 1.3) on the same paths,
with its time and success rate. Then plan() on random maps: success, re-search rate, stage times.

    /work/venv/bin/python tools/bench_smoothing.py [--paths N] [--maps M] [--seed S]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np


def greedy_funnel(layout, cells, r_min):
    """The greedy single-arc funnel: from the current pose, the smallest |k| arc whose funnel
    interval reaches the farthest portal; the arc is followed to that portal. Returns (ok, n_arcs).

    Uses the same exact per-cell interval as RibbonDP (planner.smoothing_kernel), so it differs
    only in the search strategy.
    """
    from planner import smoothing_kernel as k
    from planner.ribbon import build_corridor
    from planner.smoothing import _kernel_chains, _start_chains

    cor = build_corridor(layout, cells - cells[0], 0.01 * layout.r_c)
    d0 = float(layout.direction_angle(int(cor.directions[0])))
    left0, right0 = _start_chains(cor, np.zeros(2), d0)
    lsegs, nl, rsegs, nr = _kernel_chains(cor, left0, right0)
    portals = cor.portals[:, ::-1, :].reshape(-1, 4)
    normals = np.asarray(layout.direction_angle(cor.directions), dtype=float)
    kmax = 1.0 / r_min
    px, py, th, j, n_arcs = 0.0, 0.0, d0, 0, 0
    C = len(portals)
    while j < C:
        lo, hi, best = -kmax, kmax, None
        ux, uy = math.cos(th), math.sin(th)
        # the funnel through cells j..J from the current pose
        for J in range(j, C):
            for q in range(nl[J]):
                hi = min(hi, k._kc_extreme(px, py, ux, uy, *lsegs[J, q], True))
            for q in range(nr[J]):
                lo = max(lo, k._kc_extreme(px, py, ux, uy, *rsegs[J, q], False))
            if lo > hi:
                break
            best = (J, min(max(0.0, lo), hi))
        if best is None:
            return False, n_arcs
        J, kk = best
        m = portals[J]
        mx, my = math.cos(normals[J]), math.sin(normals[J])
        s = k._cross_line(px, py, ux, uy, kk, m[0], m[1], mx, my, 1e6)
        if s < 0:
            return False, n_arcs
        S, Cc = k._arc_sc(kk, s)
        px, py = px + ux * S - uy * Cc, py + uy * S + ux * Cc
        th += kk * s
        j = J + 1
        n_arcs += 1
    return True, n_arcs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=10, help="random paths per length")
    ap.add_argument("--maps", type=int, default=60, help="random maps for plan()")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from hexgrid import CellState, HexGrid, Layout
    from planner.planning import plan
    from planner.random_paths import random_admissible_cells
    from planner.smoothing import smooth

    layout = Layout(1.0)
    r_min = 3.329
    rng = np.random.default_rng(args.seed)
    smooth(layout, random_admissible_cells(rng, 20), r_min)  # JIT (cached on disk after the first run)

    print("## smooth(): random admissible paths, r_min = 3.329 r_c (apothem), CPU time after JIT")
    print(f"{'cells':>6} {'paths':>6} {'ok':>5} {'median ms':>10} {'ms/100 cells':>13} {'passes>1':>9} "
          f"{'greedy ok':>10} {'greedy ms':>10} {'ratio':>7}")  # fmt: skip
    for n in (100, 500):
        paths = [random_admissible_cells(rng, n) for _ in range(args.paths)]
        ts, ok, extra, gts, gok = [], 0, 0, [], 0
        for c in paths:
            t = time.process_time()
            res = smooth(layout, c, r_min)
            ts.append(time.process_time() - t)
            ok += res.ok
            extra += res.passes > 1
            t = time.process_time()
            g_ok, _ = greedy_funnel(layout, c, r_min)
            gts.append(time.process_time() - t)
            gok += g_ok
        med = statistics.median(ts) * 1e3
        gmed = statistics.median(gts) * 1e3
        print(f"{n:>6} {len(paths):>6} {ok:>5} {med:>10.1f} {med * 100 / n:>13.1f} {extra:>9} "
              f"{gok:>10} {gmed:>10.1f} {med / gmed:>7.2f}")  # fmt: skip

    print()
    print("## plan() on random 48x48 maps (20-40 % occupied), r_min = 3.329 r_c")
    tally: dict[str, int] = {}
    research = 0
    stages = {"search": [], "smooth": [], "certify": [], "total": []}
    lengths = []
    for _ in range(args.maps):
        states = (rng.random((48, 48)) < rng.uniform(0.2, 0.4)).astype(np.uint8)
        g = HexGrid(layout, 0, 0, states)
        free = g.cells(CellState.FREE)
        a, b = free[rng.choice(len(free), 2, replace=False)]
        res = plan(g, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), r_min=r_min)
        tally[res.status.value] = tally.get(res.status.value, 0) + 1
        if res.search is not None and res.search.path is not None:
            research += res.research_attempts > 0
        if res.ok:
            lengths.append(len(res.search.path.cells))
            for key in stages:
                stages[key].append(res.timing[key] * 1e3)
    n_smoothed = tally.get("ok", 0) + tally.get("SMOOTHING_FAILED", 0)
    print(f"statuses: {tally}")
    print(f"plans that needed a re-search: {research} of {n_smoothed} with a grid path")
    if lengths:
        print(f"grid path cells: median {statistics.median(lengths):.0f}, max {max(lengths)}")
        print("median wall ms per stage (ok plans): " + ", ".join(f"{k} {statistics.median(v):.2f}" for k, v in stages.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
