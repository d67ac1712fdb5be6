"""``python -m tools.bench [--quick] [--out docs/benchmarks.md]``: run every peer on every scenario
and rewrite the "## Peer comparison" section of the report (plots beside it under img/)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from .peers import Problem, Run, default_peers
from .report import (
    Row,
    findings_of,
    plot_paths,
    plot_time_length,
    render_section,
    summarise,
    summary_table,
    write_section,
)
from .scenarios import SCENARIO_FILE, load_scenarios

REPO = Path(__file__).resolve().parents[2]


def default_data_dir() -> Path | None:
    """``$HEXPATH_SHARED_DATA`` or ``<repo>/../shared/data`` (as tests/conftest.py), else None."""
    env = os.environ.get("HEXPATH_SHARED_DATA")
    for c in ([Path(env)] if env else []) + [REPO.parent / "shared" / "data"]:
        if c.is_dir():
            return c
    return None


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m tools.bench", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="smoke run: the quick scenarios, 1 repeat, 0.25 s budgets")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "benchmarks.md", help="markdown file to update")
    ap.add_argument("--seeds", type=int, default=None, help="repeats per peer and scenario, OMPL seeds (default 3, quick 1)")
    ap.add_argument("--budgets", default=None, help="OMPL time budgets in s, comma separated (default 1,5; quick 0.25)")
    ap.add_argument("--data", type=Path, default=None, help="shared data folder (default ../shared/data)")
    ap.add_argument("--scenarios", type=Path, default=SCENARIO_FILE, help="scenario file (TOML)")
    ap.add_argument("--only", default=None, help="comma-separated scenario names to run")
    return ap.parse_args(argv)


def _note(run: Run) -> str:
    """The table's note: hexpath's certificate and stage times, OMPL's check rate, or the failure."""
    cert = run.extra.get("certificate")
    timing = run.extra.get("timing", {})
    stages = ", ".join(f"{k} {v * 1000:.0f} ms" for k, v in timing.items() if k != "total")
    if cert is not None:
        if cert["ok"]:
            text = (
                f"certificate ok (κ {cert['max_abs_kappa']:.3f}, clearance {cert['min_clearance']:.2f} m, "
                f"corridor margin {cert['min_margin_to_corridor']:.3f} m)"
            )
        else:
            text = "certificate FAILED: " + "; ".join(cert["reasons"])
        return text + (f"; {stages}" if stages else "") + (f"; {run.extra['research_attempts']} re-search" if run.extra.get("research_attempts") else "")
    if run.status != "ok":
        return run.status + (f": {run.extra['message']}" if run.extra.get("message") else "")
    if "state_checks" in run.extra:
        return f"{run.extra['state_checks'] / 1e3:.0f} k state checks (Python callback)"
    return ""


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    seeds = args.seeds if args.seeds is not None else (1 if args.quick else 3)
    budgets = tuple(float(b) for b in (args.budgets or ("0.25" if args.quick else "1,5")).split(","))
    data_dir = args.data if args.data is not None else default_data_dir()
    scenarios, skipped = load_scenarios(args.scenarios, data_dir, quick=args.quick)
    if args.only:
        keep = set(args.only.split(","))
        scenarios = [s for s in scenarios if s.name in keep]
    peers = default_peers(budgets)
    unavailable = {p.name: p.reason for p in peers if not p.available}
    active = [p for p in peers if p.available]
    rows: list[Row] = []
    prep: dict[str, float] = {}
    best_paths = {}
    stage_times: list[dict[str, float]] = []
    t_start = time.perf_counter()
    for peer in active:
        peer.warm_up()
    for sc in scenarios:
        problem = Problem(sc)
        for peer in active:
            try:
                peer.prepare(problem)
            except Exception as exc:  # noqa: BLE001 - a peer that cannot start is a row, not a crash
                rows.append(summarise([Run(peer.name, sc.name, 0, "error", 0.0)], [None], note=f"prepare failed: {exc}"))
                continue
            prep.update(peer.prep_s)
            runs, mets = [], []
            for seed in range(seeds):
                try:
                    run = peer.run(problem, seed)
                except Exception as exc:  # noqa: BLE001
                    run = Run(peer.name, sc.name, seed, f"error: {exc}", 0.0)
                m = None
                if run.found:
                    m = problem.metrics(run)
                    if m.collision_free and (sc.name, peer.name) not in best_paths:
                        best_paths[(sc.name, peer.name)] = run.points
                runs.append(run)
                mets.append(m)
                if run.found and "total" in run.extra.get("timing", {}):
                    stage_times.append(run.extra["timing"])
            row = summarise(runs, mets, note=_note(runs[0]))
            rows.append(row)
            print(
                f"{sc.name:26s} {peer.name:26s} {row.successes}/{row.runs} {row.time_median_s * 1000:9.1f} ms"
                f" len {row.length_m if row.length_m is not None else float('nan'):8.2f}"
                f" kmax {row.max_abs_kappa if row.max_abs_kappa is not None else float('nan'):8.3f}",
                file=sys.stderr,
            )
    elapsed = time.perf_counter() - t_start
    findings = findings_of(rows, scenarios)
    if stage_times:
        shares = {k: float(np.median([t[k] / t["total"] for t in stage_times])) for k in stage_times[0] if k != "total"}
        findings.append(
            "hexpath plan's time by stage (median share over its successful runs): "
            + ", ".join(f"{k} {v:.0%}" for k, v in shares.items())
        )
    findings.append(f"Whole run: {elapsed:.0f} s wall clock.")
    peer_names = [p.name for p in peers]  # every peer keeps its colour whether it ran or not
    img_dir = args.out.parent / "img"
    images = []
    if scenarios:
        plot_paths(img_dir / "bench_paths.png", scenarios, best_paths, peer_names)
        plot_time_length(img_dir / "bench_time_length.png", rows, peer_names)
        images = ["img/bench_paths.png", "img/bench_time_length.png"]
    given = sys.argv[1:] if argv is None else argv
    command = " ".join(["python -m tools.bench", *map(str, given)])
    section = render_section(
        command=command,
        scenarios=scenarios,
        skipped=skipped,
        rows=rows,
        unavailable=unavailable,
        prep=prep,
        seeds=seeds,
        images=images,
        findings=findings,
    )
    write_section(args.out, section)
    print(summary_table(rows, scenarios))
    print(f"wrote {args.out} ({elapsed:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
