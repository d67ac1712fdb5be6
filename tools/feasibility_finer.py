"""Global feasibility of derived window rules: first-try certification and re-search rate.

    /work/venv/bin/python tools/feasibility_finer.py --instances 500 --rho 3.329 5 7 8

For each rho: random hex maps (size x size cells, 5-25 % occupied, obstacles as 2-cell blobs
so that finer cells see wider gaps), random free start and goal; plan() with model "auto"
(c3 for rho <= 3.329, else the derived rule), r_c = 1, r_min = rho. Counts plans whose first
searched grid path was certified (attempts == 0), plans that needed a re-search, and failures.
Baseline: the unconstrained search (any adjacent step) on the same instances, same process,
whose paths the smoother certifies far less often.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hexgrid import DIRECTIONS, CellState, HexGrid, Layout  # noqa: E402
from planner import Status, plan  # noqa: E402
from planner.derived_model import auto_model  # noqa: E402


def random_instance(rng: np.random.Generator, size: int) -> tuple[HexGrid, tuple[int, int], tuple[int, int]]:
    """A random map with blob obstacles and two distinct free cells (start, goal)."""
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
    return g, (int(a[0]), int(a[1])), (int(b[0]), int(b[1]))


def run(rho: float, instances: int, size: int, seed: int, model, yaw: bool = False) -> dict:
    rng = np.random.default_rng(seed)
    out = {"ok": 0, "first": 0, "research": 0, "no_path": 0, "failed": 0, "ms": [], "cells": [], "eps": []}
    for _ in range(instances):
        g, s, t = random_instance(rng, size)
        t0 = time.perf_counter()
        start_yaw = float(rng.uniform(-np.pi, np.pi)) if yaw else None
        res = plan(g, s, t, r_min=rho, start_yaw=start_yaw, model=model, max_research=8)
        out["ms"].append((time.perf_counter() - t0) * 1e3)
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
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=int, default=500)
    ap.add_argument("--rho", type=float, nargs="+", default=[3.329, 5.0, 7.0, 8.0])
    ap.add_argument("--size", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--baseline", action="store_true", help="also run the unconstrained search")
    ap.add_argument("--yaw", action="store_true", help="random start yaw (else heading along the first step)")
    args = ap.parse_args(argv)
    print(
        f"instances per rho: {args.instances}, maps {args.size}x{args.size}, seed {args.seed}, "
        f"start yaw {'random' if args.yaw else 'free (along the first step)'}"
    )
    print("| rho | model | states | with a path | certified first try | re-searched | failed | median plan ms | median cells | median expansions/s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for rho in args.rho:
        models = [auto_model(rho)] + (["unconstrained"] if args.baseline else [])
        for m in models:
            r = run(rho, args.instances, args.size, args.seed, m, args.yaw)
            with_path = r["ok"] + r["failed"]
            name = m if isinstance(m, str) else m.name
            states = "-" if isinstance(m, str) else m.n_states
            pct = 100.0 * r["first"] / max(with_path, 1)
            print(
                f"| {rho:g} | {name} | {states} | {with_path} | {r['first']} ({pct:.1f} %) | {r['research']} | "
                f"{r['failed']} | {statistics.median(r['ms']):.1f} | "
                f"{statistics.median(r['cells']) if r['cells'] else 0:.0f} | "
                f"{statistics.median(r['eps']) if r['eps'] else 0:.3g} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
