"""Global feasibility of derived window rules: first-try certification and re-search rate.

    /work/venv/bin/python tools/feasibility_finer.py --instances 500 --rho 3.329 5 7 8

For each rho: random hex maps (size x size cells, 5-25 % occupied, obstacles as 2-cell blobs
so that finer cells see wider gaps), random free start and goal; plan() with model "auto"
(c3 for rho <= 3.329, else the derived rule), r_c = 1, r_min = rho. Counts plans whose first
searched grid path was certified (attempts == 0), plans that needed a re-search, and failures.
Baseline: the unconstrained search (any adjacent step) on the same instances, same process,
whose paths the smoother certifies far less often.

Start: the start cell's centre heading along the first step (default), a random yaw at the
centre (``--yaw``), or a random point of the cell and a random yaw (``--start-pose``); "no
drivable start" counts the failures where the start pose can drive no admissible path's first
cells (planner.planning.NO_DRIVABLE_START), and the first-try rate is also given without them.
``--classify`` instead says why the unfiltered first path fails from a random start pose
(:func:`classify`), on open and random maps.
"""

from __future__ import annotations

import argparse
import collections
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hexgrid import DIRECTIONS, CellState, HexGrid, Layout  # noqa: E402
from planner import Pose, Status, plan  # noqa: E402
from planner.derived_model import auto_model  # noqa: E402
from planner.planning import NO_DRIVABLE_START  # noqa: E402
from planner.search import search  # noqa: E402
from planner.smoothing import smooth  # noqa: E402
from planner.start_prefixes import blocked_prefix_length, start_prefixes, start_variants  # noqa: E402


def random_instance(rng: np.random.Generator, size: int, open_map: bool = False) -> tuple[HexGrid, tuple[int, int], tuple[int, int]]:
    """A random map with blob obstacles and two distinct free cells (start, goal); ``open_map``:
    the same start and goal with every obstacle removed (the same random draws)."""
    states = np.zeros((size, size), np.uint8)
    density = rng.uniform(0.05, 0.25)
    seeds = rng.random((size, size)) < density / 3
    rr, cc = np.nonzero(seeds)
    for d in range(-1, 6):  # the seed cell and a random neighbour: 2-cell blobs
        if d < 0:
            states[rr, cc] = 1
            continue
        pick = rng.random(len(rr)) < 1 / 3
        r2 = np.clip(rr[pick] + DIRECTIONS[d, 1], 0, size - 1)
        c2 = np.clip(cc[pick] + DIRECTIONS[d, 0], 0, size - 1)
        states[r2, c2] = 1
    g = HexGrid(Layout(1.0), 0, 0, states)
    free = g.cells(CellState.FREE)
    a, b = free[rng.choice(len(free), 2, replace=False)]
    if open_map:
        g = g.with_states(np.zeros_like(states))
    return g, (int(a[0]), int(a[1])), (int(b[0]), int(b[1]))


def start_pose(rng: np.random.Generator, grid: HexGrid, cell: tuple[int, int]) -> Pose:
    """A point uniform over the cell's disc of radius 0.8 r_c (inside the inscribed circle, as in
    tools.stress_planner, which draws the radius uniformly instead) and a random yaw."""
    centre = grid.layout.cell_to_world(np.array([cell]))[0]
    ang, rad = rng.uniform(0, 2 * np.pi), grid.layout.r_c * 0.8 * np.sqrt(rng.uniform())
    yaw = float(rng.uniform(-np.pi, np.pi))
    return Pose(float(centre[0] + rad * np.cos(ang)), float(centre[1] + rad * np.sin(ang)), yaw)


def run(rho: float, instances: int, size: int, seed: int, model, yaw: bool = False, point: bool = False,
        open_map: bool = False) -> dict:
    """Plan ``instances`` random instances at ``rho``; ``yaw``: a random start yaw at the start
    cell's centre; ``point``: a random start point in the cell and a random yaw; ``open_map``: the
    same start and goal cells with the obstacles removed."""
    rng = np.random.default_rng(seed)
    out = {"ok": 0, "first": 0, "research": 0, "no_path": 0, "failed": 0, "ms": [], "cells": [], "eps": [],
           "prefix_ms": [], "failures": [], "no_start": 0}  # fmt: skip
    for _ in range(instances):
        g, s, t = random_instance(rng, size, open_map)
        t0 = time.perf_counter()
        start_yaw = float(rng.uniform(-np.pi, np.pi)) if yaw and not point else None
        start = start_pose(rng, g, s) if point else s
        res = plan(g, start, t, r_min=rho, start_yaw=start_yaw, model=model, max_research=8)
        out["ms"].append((time.perf_counter() - t0) * 1e3)
        if "start_prefixes" in res.timing:
            out["prefix_ms"].append(res.timing["start_prefixes"] * 1e3)
        if res.search is not None and res.search.time_s > 0 and res.search.expansions > 0:
            out["eps"].append(res.search.expansions / res.search.time_s)
        if res.status is Status.NO_VALID_PATH:
            out["no_path"] += 1
            continue
        if res.ok:
            out["ok"] += 1
            out["first"] += res.research_attempts == 0
            out["research"] += res.research_attempts > 0
            out["cells"].append(len(res.search.path.cells))
        else:
            out["failed"] += 1
            out["research"] += 1
            out["failures"].append(res.message)
            out["no_start"] += res.message.startswith(NO_DRIVABLE_START)
    return out


CLASSES = ("no path", "first path ok", "ok via start corner", "(a) chose an undrivable start",
           "(b) no drivable start", "(c) fails later")  # fmt: skip


def classify(rho: float, instances: int, size: int, seed: int, model, open_map: bool) -> collections.Counter:
    """Why the first searched grid path fails from a random start point and yaw (no filter).

    For each instance (random map, or an open map when ``open_map``): search with the start
    heading only; smooth the first path from the exact pose. A failure that blocks a prefix
    longer than the model's history is (c); otherwise the brute force over the admissible start
    prefixes (planner.start_prefixes, plain cells only) decides: some drivable prefix exists (a),
    none (b). "ok via start corner": the plain path fails but a start-corner variant smooths.
    """
    rng = np.random.default_rng(seed)
    out: collections.Counter = collections.Counter()
    for _ in range(instances):
        g, s, t = random_instance(rng, size, open_map)
        pose = start_pose(rng, g, s)
        d0 = int(g.layout.nearest_direction(pose.yaw))
        sres = search(g, s, t, start_direction=d0, model=model)
        if sres.status is not Status.OK:
            out["no path"] += 1
            continue
        cells = sres.path.cells
        p = (pose.x, pose.y, pose.yaw)
        bad, _ = blocked_prefix_length(g, cells, rho, p, start_corner=False)
        if bad is None and smooth(g.layout, cells, rho, start_pose=p).ok:
            out["first path ok"] += 1
        elif any(smooth(g.layout, v, rho, start_pose=p).ok for v in start_variants(g, cells)[1:]):
            out["ok via start corner"] += 1
        elif bad is None or bad > model.history_cells:
            out["(c) fails later"] += 1
        else:
            pre = start_prefixes(g, s, p, model, model.start_state_with_heading(d0), rho, start_corner=False)
            out["(a) chose an undrivable start" if pre.drivable else "(b) no drivable start"] += 1
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=int, default=500)
    ap.add_argument("--rho", type=float, nargs="+", default=[3.329, 5.0, 7.0, 8.0])
    ap.add_argument("--size", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--baseline", action="store_true", help="also run the unconstrained search")
    ap.add_argument("--yaw", action="store_true",
                    help="random start yaw at the cell centre (else heading along the first step)")
    ap.add_argument("--start-pose", action="store_true", help="random start point in the start cell and random yaw")
    ap.add_argument("--failures", action="store_true", help="print the failure messages")
    ap.add_argument("--open", action="store_true", help="the same instances with every obstacle removed")
    ap.add_argument("--classify", action="store_true",
                    help="classify why the unfiltered first path fails from a random start pose (random and open maps)")
    args = ap.parse_args(argv)
    if args.classify:
        print(f"instances per rho and map kind: {args.instances}, maps {args.size}x{args.size}, seed {args.seed}, "
              "start: random point and yaw; first searched path, no start-prefix filter")
        print("| rho | map | " + " | ".join(CLASSES) + " |")
        print("| --- | --- | " + " | ".join("---" for _ in CLASSES) + " |")
        for rho in args.rho:
            for open_map in (True, False):
                c = classify(rho, args.instances, args.size, args.seed, auto_model(rho), open_map)
                row = " | ".join(str(c[k]) for k in CLASSES)
                print(f"| {rho:g} | {'open' if open_map else 'random'} | {row} |", flush=True)
        return 0
    start = ("random point and yaw" if args.start_pose else "centre, random yaw" if args.yaw
             else "centre, free (along the first step)")
    kind = "open maps" if args.open else "maps"
    print(f"instances per rho: {args.instances}, {kind} {args.size}x{args.size}, seed {args.seed}, start {start}")
    print("| rho | model | states | with a path | certified first try | re-searched | failed | no drivable start | "
          "first try, drivable start | median plan ms | median cells | median expansions/s | median start-prefix ms |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for rho in args.rho:
        models = [auto_model(rho)] + (["unconstrained"] if args.baseline else [])
        for m in models:
            r = run(rho, args.instances, args.size, args.seed, m, args.yaw, args.start_pose, args.open)
            with_path = r["ok"] + r["failed"]
            name = m if isinstance(m, str) else m.name
            states = "-" if isinstance(m, str) else m.n_states
            pct = 100.0 * r["first"] / max(with_path, 1)
            print(
                f"| {rho:g} | {name} | {states} | {with_path} | {r['first']} ({pct:.1f} %) | {r['research']} | "
                f"{r['failed']} | {r['no_start']} | {100.0 * r['first'] / max(with_path - r['no_start'], 1):.1f} % | "
                f"{statistics.median(r['ms']):.1f} | "
                f"{statistics.median(r['cells']) if r['cells'] else 0:.0f} | "
                f"{statistics.median(r['eps']) if r['eps'] else 0:.3g} | "
                f"{statistics.median(r['prefix_ms']) if r['prefix_ms'] else 0:.1f} |",
                flush=True,
            )
            if args.failures:
                for msg in r["failures"]:
                    print(f"  - {msg}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
