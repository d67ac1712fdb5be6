"""Benchmark of ``hexpath batch``: throughput (inputs/s) in-process, on 1 and 2 pool workers, on Ray.

    /work/venv/bin/python -m tools.bench_batch                    # 40 inputs, 3 repeats, all modes
    /work/venv/bin/python -m tools.bench_batch --inputs 80 --repeat 5 --task plan

It generates N deterministic .hexmap inputs (random obstacles, a clear start and goal), then runs
the same batch (``force=True``, fresh OUTDIR) in each mode and prints the median wall time,
throughput, the ratio to the same-process serial baseline (``run_task`` called in a loop here,
no pool) and the scaling of 2 workers over 1. Pool and Ray start-up are part of the time, as
they are for a user.

``--task plan`` runs the real ``hexpath plan`` (``pipeline.runner.run_plan``) per input;
``--task standin`` a CPU-bound stand-in of the same shape (parse the map, a pure-Python Dijkstra
over the free cells repeated ``--work`` times, write a plan JSON), for when the planner stages
are not all in place; ``auto`` (default) probes ``plan`` on one input and falls back to the
stand-in, saying so. The machine's load (``os.getloadavg``) is printed before and after.
"""

from __future__ import annotations

import argparse
import heapq
import importlib
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from hexgrid.hexmap import parse_hexmap
from pipeline import batch as B


def make_inputs(folder: Path, n: int, size: int, seed: int = 7) -> list[Path]:
    """N hexmaps of size x size cells, ~18 % obstacles, start (0, mid) and goal (size-1, mid) free."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n):
        occ = rng.random((size, size)) < 0.18
        occ[:, :2] = occ[:, -2:] = False
        rows = ["".join("@" if o else "." for o in row) for row in occ]
        text = f"type hex-axial\nr_c 1.0\nheight {size}\nwidth {size}\nmap\n" + "\n".join(rows) + "\n"
        p = folder / f"bench_{i:03d}.hexmap"
        p.write_text(text)
        paths.append(p.resolve())
    return paths


def standin_plan(input_path: Path, outdir: Path, options: Mapping[str, Any]) -> B.PlanReport:
    """Stand-in for run_plan: parse, Dijkstra over free cells ``work`` times, write a plan JSON."""
    t0 = time.perf_counter()
    grid = parse_hexmap(input_path.read_text())
    h, w = grid.states.shape
    free = grid.states == 0
    dirs = ((1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1))
    start, goal = (0, h // 2), (w - 1, h // 2)
    dist: dict[tuple[int, int], float] = {}
    for _ in range(int(options["work"])):
        dist = {start: 0.0}
        heap = [(0.0, start)]
        while heap:
            d, (q, r) = heapq.heappop(heap)
            if d > dist[(q, r)]:
                continue
            for dq, dr in dirs:
                nq, nr = q + dq, r + dr
                if 0 <= nq < w and 0 <= nr < h and free[nr, nq]:
                    nd = d + 1.0
                    if nd < dist.get((nq, nr), float("inf")):
                        dist[(nq, nr)] = nd
                        heapq.heappush(heap, (nd, (nq, nr)))
    length = dist.get(goal)
    status = "ok" if length is not None else "NO_VALID_PATH"
    (outdir / f"{input_path.stem}.plan.json").write_text(json.dumps(
        {"schema": "hexpath.plan/1", "status": status, "cells_reached": len(dist)}))
    return B.PlanReport(status, 0 if length is not None else 1, plan_time_s=time.perf_counter() - t0,
                        path_length_m=None if length is None else 2.0 * length)


def _jobs(paths: list[Path], task: str, work: int) -> tuple[list[B.BatchJob], Any]:
    if task == "standin":
        # the module under its importable name (not __main__), so workers can unpickle it
        fn = importlib.import_module("tools.bench_batch").standin_plan
        return [B.BatchJob(p, {"work": work}) for p in paths], fn
    from pipeline.config import load_config
    from planner.results import Endpoint

    config = load_config(None, ["output.rerun=false"])
    size = parse_hexmap(paths[0].read_text()).states.shape[0]
    ends = {"start": Endpoint((0, size // 2)), "goal": Endpoint((size - 1, size // 2))}
    return [B.BatchJob(p, {"config": config, **ends}) for p in paths], B.plan_with_pipeline


def _probe_plan(path: Path) -> str | None:
    """None if the real plan runs on ``path``, else why not."""
    jobs, fn = _jobs([path], "plan", 0)
    with tempfile.TemporaryDirectory() as d:
        try:
            fn(path, Path(d), jobs[0].options)
        except Exception as e:  # noqa: BLE001 - any failure means: use the stand-in
            return f"{type(e).__name__}: {e}"
    return None


def _serial(jobs: list[B.BatchJob], fn: Any, outdir: Path) -> float:
    """The same-process baseline: run_task in a loop, no pool, no pickling."""
    t0 = time.perf_counter()
    for j in jobs:
        task = B._Task(j, outdir, B._job_key(j), B._fingerprint(j), fn)
        s = B.run_task(task)
        if s.status == B.STATUS_ERROR:
            raise RuntimeError(f"{j.input}: {s.error}")
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--inputs", type=int, default=40)
    ap.add_argument("--size", type=int, help="hexmap width = height in cells (default: 120 for "
                    "the real plan, ~0.1-0.5 s each; 60 for the stand-in, ~0.5 s each)")
    ap.add_argument("--work", type=int, default=6, help="stand-in: Dijkstra repetitions per input")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--task", choices=("auto", "plan", "standin"), default="auto")
    ap.add_argument("--modes", default="serial,pool1,pool2,ray2", help="comma-separated subset")
    args = ap.parse_args(argv)

    root = Path(tempfile.mkdtemp(prefix="hexpath-bench-batch-"))
    try:
        task = args.task
        if task == "auto":
            probe = make_inputs(root / "probe", 1, 20)
            why = _probe_plan(probe[0])
            task = "plan" if why is None else "standin"
            if why:
                print(f"# real plan unavailable ({why[:120]}); using the stand-in task")
        args.size = args.size or (120 if task == "plan" else 60)
        paths = make_inputs(root / "in", args.inputs, args.size)
        jobs, fn = _jobs(paths, task, args.work)
        modes = args.modes.split(",")
        ray = None
        if "ray2" in modes:
            try:
                import ray
            except ImportError:
                print("# ray not installed: skipping the ray2 mode")
                modes.remove("ray2")
        load0 = os.getloadavg()
        print(f"# {args.inputs} inputs ({args.size}x{args.size} hexmaps), task={task}, "
              f"repeat={args.repeat}, cpus={os.cpu_count()}, load before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
        times: dict[str, list[float]] = {m: [] for m in modes}
        if ray is not None:
            t0 = time.perf_counter()
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                     runtime_env={"env_vars": {"PYTHONPATH": os.fspath(Path(__file__).resolve().parents[1])}})
            print(f"# ray.init (not counted): {time.perf_counter() - t0:.1f} s")
        for rep in range(args.repeat):
            for m in modes:
                out = root / f"out-{m}-{rep}"
                if m == "serial":
                    dt = _serial(jobs, fn, out)
                else:
                    t0 = time.perf_counter()
                    res = B.run_batch(jobs, out, plan_fn=fn, force=True,
                                      workers=int(m[-1]) if m.startswith("pool") else None,
                                      ray_address="auto" if m.startswith("ray") else None)
                    dt = time.perf_counter() - t0
                    bad = [s for s in res.summaries if s.status in (B.STATUS_ERROR, B.STATUS_CRASHED)]
                    if bad:
                        raise RuntimeError(f"{m}: {bad[0].input}: {bad[0].error}")
                times[m].append(dt)
                shutil.rmtree(out, ignore_errors=True)
        if ray is not None:
            ray.shutdown()
        load1 = os.getloadavg()
        med = {m: statistics.median(v) for m, v in times.items()}
        base = med.get("serial")
        print(f"{'mode':<8} {'median_s':>9} {'inputs/s':>9} {'vs_serial':>10}  runs_s")
        for m in modes:
            thr = args.inputs / med[m]
            ratio = f"{base / med[m]:.2f}x" if base else "-"
            print(f"{m:<8} {med[m]:9.2f} {thr:9.2f} {ratio:>10}  {' '.join(f'{t:.2f}' for t in times[m])}")
        if "pool1" in med and "pool2" in med:
            print(f"scaling pool2 / pool1: {med['pool1'] / med['pool2']:.2f}x (target >= 1.7x)")
        if base:
            print(f"per-input work in process: {base / args.inputs * 1e3:.0f} ms")
        if "pool2" in modes:  # the fixed cost in pool2's time: spawn 2 workers, 2 trivial inputs
            tiny = [B.BatchJob(p, {"work": 0}) for p in paths[:2]]
            t0 = time.perf_counter()
            B.run_batch(tiny, root / "out-startup", plan_fn=importlib.import_module("tools.bench_batch").standin_plan,
                        workers=2, force=True)
            print(f"pool2 start-up + shutdown (2 trivial inputs): {time.perf_counter() - t0:.2f} s")
        print(f"# load after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
