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
import os
from pathlib import Path
from typing import Any, Sequence, TextIO

EPILOG = """\
inputs: files (.mcap, ROS 1 .bag, map_server .yaml, .hexmap), rosbag2 directories, directories
(searched recursively) and glob patterns (quote them: 'logs/**/*.mcap').

overrides file (CSV with a header, or .jsonl): columns input,start,goal,start_cell,goal_cell in
the syntax of the plan options; input paths are relative to the overrides file; empty = unchanged.

resume: an input whose outputs in OUTDIR are complete for the same input file and options is
skipped; --force redoes it. A failed run (error, crash, Ctrl-C) is redone on the next run.
Summary: a table on stdout (--json: one JSON line per input instead) and OUTDIR/summary.jsonl,
OUTDIR/summary.csv. Inputs whose names collide (two map.yaml) get OUTDIR/<stem>-<hash>/.

Ray: inputs and OUTDIR must be on a file system that every node sees at the same paths, and
hexpath must be installed on the nodes.

exit status: 0 all ok; 1 some input had no path; 2 unusable arguments or some input unusable
(including a task that raised or a worker that died); 130 interrupted.
"""


def add_batch_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``batch`` on the ``hexpath`` sub-parsers (every ``plan`` option, plus the batch
    ones); the command is ``args.func(args, out, err) -> int`` like the others."""
    from tools.cli import add_run_options

    p = subparsers.add_parser(
        "batch", help="plan many inputs on all cores or on a Ray cluster",
        description="Plan every input as `hexpath plan` would (its options apply to all inputs), "
        "in parallel, skipping inputs whose outputs are already complete.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+", metavar="PATH", help="inputs, directories or glob patterns")
    add_run_options(p, plan=True)
    g = p.add_argument_group("batch")
    run = g.add_mutually_exclusive_group()
    run.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: all cores)")
    run.add_argument("--ray", metavar="ADDRESS",
                     help="run on Ray: 'auto', HOST:PORT or ray://HOST:10001 (pip install 'hexpath[ray]')")
    g.add_argument("--ray-num-cpus", type=float, default=1.0, metavar="N",
                   help="CPUs reserved per Ray task (default 1)")
    g.add_argument("--ray-max-retries", type=int, default=2, metavar="N",
                   help="retries of a Ray task whose worker died (default 2)")
    g.add_argument("--overrides", metavar="FILE", dest="overrides_file",
                   help="per-input start/goal (CSV or JSONL)")
    progress = g.add_mutually_exclusive_group()
    progress.add_argument("--progress", action="store_true", default=None,
                          help="draw the progress bar even when stderr is not a terminal")
    progress.add_argument("--no-progress", action="store_false", dest="progress", help="never draw it")
    p.set_defaults(func=cmd_batch)
    return p


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _display_path(p: str) -> str:
    rel = os.path.relpath(p)
    return p if rel.startswith("..") else rel


def format_table(summaries: Sequence[Any]) -> str:
    """The final summary table, one row per input (the note column holds errors)."""
    header = ("input", "status", "exit", "plan_s", "length_m", "max|k|", "outputs", "note")
    rows = [header]
    for s in summaries:
        rows.append((_display_path(s.input), s.status + (" (resumed)" if s.resumed else ""),
                     str(s.exit_code), _fmt(s.plan_time_s, ".3f"), _fmt(s.path_length_m, ".2f"),
                     _fmt(s.max_abs_kappa, ".4f"), " ".join(Path(o).name for o in s.outputs) or "-",
                     " ".join((s.error or "").split())[:100]))
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows)


def _jobs(args: argparse.Namespace, config: Any) -> list[Any]:
    """One BatchJob per discovered input: the shared options with that input's overrides."""
    from pipeline import batch as B
    from tools.cli import parse_cell, parse_pose

    inputs = B.discover_inputs(args.paths, exclude=[args.outdir])
    overrides = B.read_overrides(args.overrides_file, inputs) if args.overrides_file else {}
    shared = {"config": config, "rerun": False if args.no_rerun else None,
              "png": True if args.png else None, "connect": args.connect, "recover": args.recover}
    jobs = []
    for path, subdir in zip(inputs, B.assign_output_dirs(inputs)):
        o = overrides.get(path, B.EndpointOverride())
        start, goal = args.start or args.start_cell, args.goal or args.goal_cell
        try:  # an override replaces the global start (or goal) of its end, pose or cell alike
            if o.start or o.start_cell:
                start = parse_pose(o.start) if o.start else parse_cell(o.start_cell)
            if o.goal or o.goal_cell:
                goal = parse_pose(o.goal) if o.goal else parse_cell(o.goal_cell)
        except argparse.ArgumentTypeError as e:
            raise B.BatchError(f"{args.overrides_file}: {path}: {e}") from None
        jobs.append(B.BatchJob(path, {**shared, "start": start, "goal": goal}, subdir))
    return jobs


def cmd_batch(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """Discover, read overrides, build jobs, run them, print the summary; the exit status."""
    import json

    from pipeline import batch as B
    from tools.cli import print_error, print_verbose, resolve_config
    from tools.progress import ProgressBar

    if args.spawn:
        print_error(err, "INVALID_INPUT", "--spawn would open one viewer per input; use --connect ADDR")
        return 2
    config = resolve_config(args)
    if args.verbose:
        print_verbose(config, err)
    try:
        jobs = _jobs(args, config)
        with ProgressBar("batch", len(jobs), stream=err, enabled=args.progress) as bar:
            def progress(p: Any) -> None:
                bar.update(p.done, p.total, f"{p.failures} failed, {p.skipped} skipped")

            result = B.run_batch(jobs, args.outdir, workers=args.workers, ray_address=args.ray,
                                 ray_num_cpus=args.ray_num_cpus, ray_max_retries=args.ray_max_retries,
                                 force=args.force, progress=progress)
    except B.BatchError as e:
        print_error(err, "INVALID_INPUT", str(e))
        return 2
    if args.json:
        out.write("".join(json.dumps(s.as_dict()) + "\n" for s in result.summaries))
    else:
        out.write(format_table(result.summaries) + "\n")
    n = {c: sum(s.exit_code == c for s in result.summaries) for c in (0, 1, 2)}
    err.write(f"{len(result.summaries)} inputs in {result.elapsed_s:.1f} s: {n[0]} ok, "
              f"{n[1]} without a path, {n[2]} unusable, "
              f"{sum(s.resumed for s in result.summaries)} skipped as complete"
              + (", interrupted" if result.interrupted else "")
              + f"; summary: {result.summary_paths[0]}\n")
    return result.exit_code
