"""``hexpath batch``: plan many inputs on all cores or on a Ray cluster (the CLI side of pipeline.batch).

``tools.cli`` calls :func:`add_batch_parser` to register the sub-command; the handler parses,
builds one ``BatchJob`` per input and makes one ``run_batch`` call, then prints the summary.

Exit status (the rule): 0 every input has a path; 1 some input had no path (a planner failure
code) and none was unusable; 2 the arguments are unusable (no inputs, bad option, bad overrides
file, Ray not installed or unreachable) or some input was unusable (unreadable, no map, its task
raised or its worker died); 130 interrupted by Ctrl-C. Per input the worst code wins: 2 > 1 > 0.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, TextIO

EPILOG = """\
inputs: files (.mcap, ROS 1 .bag, map_server .yaml, .hexmap), rosbag2 directories, directories
(searched recursively) and glob patterns (quote them: 'logs/**/*.mcap').

overrides file (CSV with a header, or .jsonl): columns input,start,goal,start_cell,goal_cell in
the syntax of the plan options; input paths are relative to the overrides file; empty = unchanged.

resume: an input whose outputs in OUTDIR are complete for the same input file and options is
skipped (use --force to redo it). Summary: OUTDIR/summary.jsonl and OUTDIR/summary.csv.

exit status: 0 all ok; 1 some input had no path; 2 unusable arguments or some input unusable
(including a task that raised or a worker that died); 130 interrupted.
"""


def add_batch_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``batch`` on the ``hexpath`` sub-parsers; the handler is ``args.handler(args)``."""
    p = subparsers.add_parser(
        "batch", help="plan many inputs on all cores or on a Ray cluster",
        description="Plan every input (as `hexpath plan` would) in parallel, with resume.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+", metavar="PATH", help="inputs, directories or glob patterns")
    run = p.add_mutually_exclusive_group()
    run.add_argument("--workers", type=int, metavar="N",
                     help="local worker processes (default: all cores)")
    run.add_argument("--ray", metavar="ADDRESS",
                     help="run on Ray: 'auto', HOST:PORT or ray://HOST:10001 (pip install 'hexpath[ray]')")
    p.add_argument("--ray-num-cpus", type=float, default=1.0, metavar="N",
                   help="CPUs reserved per Ray task (default 1)")
    p.add_argument("--ray-max-retries", type=int, default=2, metavar="N",
                   help="retries of a Ray task whose worker died (default 2)")
    p.add_argument("--overrides", metavar="FILE", help="per-input start/goal (CSV or JSONL)")
    p.add_argument("--force", action="store_true", help="redo inputs whose outputs are complete")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    _add_plan_options(p)
    p.set_defaults(handler=run_batch_command)
    return p


# --- the `hexpath plan` options, applied to every input -------------------------------------

def _add_plan_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("plan options (as for `hexpath plan`, applied to every input)")
    g.add_argument("--start", metavar="X,Y[,YAW]")
    g.add_argument("--goal", metavar="X,Y[,YAW]")
    g.add_argument("--start-cell", metavar="Q,R[,DIR]")
    g.add_argument("--goal-cell", metavar="Q,R[,DIR]")
    g.add_argument("--config", metavar="FILE.toml")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides_set")
    g.add_argument("-o", "--outdir", default="hexpath-out", help="output directory (default ./hexpath-out)")
    g.add_argument("--json", action="store_true", help="print the summary as JSON lines, not a table")
    g.add_argument("--no-rerun", action="store_true", help="do not write .rrd files")


def _float(text: str, what: str) -> float:
    t = text.strip()
    deg = t.endswith("deg")
    try:
        v = float(t[:-3] if deg else t)
    except ValueError:
        raise ValueError(f"{what}: not a number: {text!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{what}: not finite: {text!r}")
    return math.radians(v) if deg else v


def _pose(text: str, what: str):
    from planner.results import Pose

    parts = text.split(",")
    if len(parts) not in (2, 3):
        raise ValueError(f"{what}: expected X,Y[,YAW], got {text!r}")
    yaw = _float(parts[2], what) if len(parts) == 3 else None
    return Pose(_float(parts[0], what), _float(parts[1], what), yaw)


def _cell(text: str, what: str):
    from planner.results import Endpoint

    parts = text.split(",")
    try:
        nums = [int(x) for x in parts]
    except ValueError:
        nums = []
    if len(nums) not in (2, 3) or (len(nums) == 3 and not 0 <= nums[2] <= 5):
        raise ValueError(f"{what}: expected Q,R[,DIR] with integers and DIR in 0..5, got {text!r}")
    return Endpoint((nums[0], nums[1]), nums[2] if len(nums) == 3 else None)


def _endpoints(start: str | None, goal: str | None, start_cell: str | None,
               goal_cell: str | None, where: str) -> dict[str, Any]:
    """run_plan's start / goal from option strings; raises ValueError naming ``where``."""
    if start and start_cell:
        raise ValueError(f"{where}give either --start or --start-cell, not both")
    if goal and goal_cell:
        raise ValueError(f"{where}give either --goal or --goal-cell, not both")
    out: dict[str, Any] = {}
    if start:
        out["start"] = _pose(start, f"{where}start")
    elif start_cell:
        out["start"] = _cell(start_cell, f"{where}start_cell")
    if goal:
        out["goal"] = _pose(goal, f"{where}goal")
    elif goal_cell:
        out["goal"] = _cell(goal_cell, f"{where}goal_cell")
    return out


def _plan_options(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of run_plan shared by every input (config resolved once, here)."""
    from pipeline.config import load_config

    config = load_config(args.config, args.overrides_set)
    if args.no_rerun:
        from dataclasses import replace
        config = replace(config, output=replace(config.output, rerun=False))
    return {"config": config}


# --- the command ------------------------------------------------------------------------------

def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _display_path(p: str) -> str:
    try:
        rel = os.path.relpath(p)
    except ValueError:
        return p
    return p if rel.startswith("..") else rel


def format_table(summaries) -> str:
    """The final summary table (one row per input; the notes column holds errors)."""
    header = ("input", "status", "exit", "plan_s", "length_m", "max|k|", "outputs", "note")
    rows = [header]
    for s in summaries:
        rows.append((_display_path(s.input), s.status + (" (resumed)" if s.resumed else ""),
                     str(s.exit_code), _fmt(s.plan_time_s, ".3f"), _fmt(s.path_length_m, ".2f"),
                     _fmt(s.max_abs_kappa, ".4f"), " ".join(Path(o).name for o in s.outputs) or "-",
                     (s.error or "")[:80]))
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows)


class ProgressDisplay:
    """Progress on stderr: one rewritten bar on a terminal, else one line per finished input."""

    def __init__(self, stream: TextIO, enabled: bool = True) -> None:
        self.stream, self.enabled = stream, enabled
        self.tty = stream.isatty()

    def __call__(self, p) -> None:
        if not self.enabled:
            return
        eta = "-" if p.eta_s is None else time.strftime("%H:%M:%S", time.gmtime(p.eta_s))
        counts = f"{p.done}/{p.total} done, {p.failures} failed, {p.skipped} skipped, ETA {eta}"
        if self.tty:
            width = 30
            filled = int(width * p.done / max(p.total, 1))
            self.stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {counts}")
            if p.done == p.total:
                self.stream.write("\n")
        else:
            self.stream.write(f"[{p.done}/{p.total}] {p.last.status:<16} {_display_path(p.last.input)}"
                              f"  ({counts})\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")


def run_batch_command(args: argparse.Namespace) -> int:
    """Discover, read overrides, build jobs, run, print the summary; returns the exit status."""
    import json

    from pipeline import batch as B
    from pipeline.config import ConfigError

    try:
        inputs = B.discover_inputs(args.paths)
        overrides = B.read_overrides(args.overrides, inputs) if args.overrides else {}
        shared = _plan_options(args)
        subdirs = B.assign_output_dirs(inputs)
        jobs = []
        for path, subdir in zip(inputs, subdirs):
            o = overrides.get(path, B.EndpointOverride())
            where = f"{args.overrides} ({path.name}): " if path in overrides else ""
            # an override replaces the global option of the same end (start or goal) entirely
            start, start_cell = ((o.start, o.start_cell) if (o.start or o.start_cell)
                                 else (args.start, args.start_cell))
            goal, goal_cell = ((o.goal, o.goal_cell) if (o.goal or o.goal_cell)
                               else (args.goal, args.goal_cell))
            options = {**shared, **_endpoints(start, goal, start_cell, goal_cell, where)}
            jobs.append(B.BatchJob(path, options, subdir))
        display = ProgressDisplay(sys.stderr, enabled=not args.quiet)
        result = B.run_batch(jobs, args.outdir, workers=args.workers, ray_address=args.ray,
                             ray_num_cpus=args.ray_num_cpus, ray_max_retries=args.ray_max_retries,
                             force=args.force, progress=display)
    except (B.BatchError, ConfigError, ValueError) as e:
        print(f"hexpath batch: {e}", file=sys.stderr)
        return 2
    if args.json:
        for s in result.summaries:
            print(json.dumps(s.as_dict()))
    else:
        print(format_table(result.summaries))
    counts = {c: sum(s.exit_code == c for s in result.summaries) for c in (0, 1, 2)}
    print(f"{len(result.summaries)} inputs in {result.elapsed_s:.1f} s: {counts[0]} ok, "
          f"{counts[1]} without a path, {counts[2]} unusable"
          + (", interrupted" if result.interrupted else "")
          + f"; summary in {result.summary_paths[0].parent}", file=sys.stderr)
    return result.exit_code
