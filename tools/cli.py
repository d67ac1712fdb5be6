"""The ``hexpath`` command line: parses arguments and calls the pipeline; nothing else.

Commands: ``plan``, ``replay``, ``primitives``, ``config`` (design.md section 6). Exit status 0 on
success, 1 when no path was found (a failure code), 2 for unusable input or arguments. Every
failure is one line on stderr, ``hexpath: error: CODE: message``; a traceback only with
``--verbose``. Heavy modules (numba, open3d, rerun) are imported inside the command functions,
so ``hexpath --help`` is instant.
"""

from __future__ import annotations

import argparse
import math
import sys
import traceback
from typing import Any, Callable, Sequence, TextIO

PROG = "hexpath"

#: Exit statuses (design.md section 6).
EXIT_OK, EXIT_NO_PATH, EXIT_INPUT = 0, 1, 2


class UsageError(Exception):
    """Bad command-line arguments (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are exceptions (formatted once, by :func:`main`)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')")


# --------------------------------------------------------------------------------------------
# argument values


def parse_angle(text: str) -> float:
    """An angle in radians from ``"1.57"``, ``"1.57rad"`` or ``"90deg"``; finite."""
    t = text.strip().lower()
    scale = 1.0
    for suffix, factor in (("deg", math.pi / 180.0), ("rad", 1.0)):
        if t.endswith(suffix):
            t, scale = t[: -len(suffix)].strip(), factor
            break
    try:
        value = float(t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an angle: {text!r} (use radians or a 'deg' suffix, e.g. 90deg)") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"angle must be finite, got {text!r}")
    return value * scale


def _parts(text: str, what: str, n_min: int, n_max: int) -> list[str]:
    parts = [p.strip() for p in text.split(",")]
    if not n_min <= len(parts) <= n_max or not all(parts):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return parts


def parse_pose(text: str):
    """``"X,Y"`` or ``"X,Y,YAW"`` (metres in the map frame; YAW radians or with 'deg') -> Pose."""
    from planner.results import Pose

    parts = _parts(text, "X,Y[,YAW] (metres, yaw in radians or e.g. 90deg)", 2, 3)
    try:
        x, y = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y[,YAW] with numbers X and Y, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"X and Y must be finite, got {text!r}")
    return Pose(x, y, parse_angle(parts[2]) if len(parts) == 3 else None)


def parse_cell(text: str):
    """``"Q,R"`` or ``"Q,R,DIR"`` (axial cell, direction index 0..5) -> Endpoint."""
    from planner.results import Endpoint

    parts = _parts(text, "Q,R[,DIR] (integers; DIR a direction 0..5)", 2, 3)
    try:
        values = [int(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected integers Q,R[,DIR], got {text!r}") from None
    direction = values[2] if len(values) == 3 else None
    if direction is not None and not 0 <= direction <= 5:
        raise argparse.ArgumentTypeError(f"DIR must be a direction index 0..5, got {direction}")
    return Endpoint(cell=(values[0], values[1]), direction=direction)


# --------------------------------------------------------------------------------------------
# parser


def _add_config_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("configuration")
    g.add_argument("--config", metavar="FILE.toml", help="TOML configuration (see 'hexpath config --dump')")
    g.add_argument(
        "--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
        help="override one key, e.g. --set vehicle.r_min=4 --set planner.heuristic=euclidean (repeatable; "
        "TOML value syntax, anything else is taken as a string)",
    )
    p.add_argument("-v", "--verbose", action="store_true",
                   help="print the resolved config and stage timings; tracebacks for unexpected errors")


def add_run_options(p: argparse.ArgumentParser, *, plan: bool) -> None:
    """Add the start/goal, output and config options shared by ``plan``, ``replay`` and ``batch``."""
    ends = p.add_argument_group("start and goal" + (" (for a log: the last recorded pose and goal)" if plan else ""))
    start = ends.add_mutually_exclusive_group()
    start.add_argument("--start", type=parse_pose, metavar="X,Y[,YAW]",
                       help="start pose in the map frame (m; yaw in rad or e.g. 90deg)")
    start.add_argument("--start-cell", type=parse_cell, metavar="Q,R[,DIR]",
                       help="start cell; DIR 0..5: as if the vehicle arrived driving in that direction")
    goal = ends.add_mutually_exclusive_group()
    goal.add_argument("--goal", type=parse_pose, metavar="X,Y[,YAW]", help="goal pose in the map frame")
    goal.add_argument("--goal-cell", type=parse_cell, metavar="Q,R[,DIR]",
                      help="goal cell; DIR 0..5: the last step must go in that direction")
    _add_config_options(p)
    out = p.add_argument_group("output")
    out.add_argument("-o", "--outdir", default="hexpath-out", metavar="OUTDIR", help="output folder (default ./hexpath-out)")
    out.add_argument("--json", action="store_true",
                     help="print the plan JSON to stdout" if plan else "print the replay summary as JSON to stdout")
    out.add_argument("--no-rerun", action="store_true", help="do not write the rerun .rrd recording")
    if plan:
        out.add_argument("--png", action="store_true", help="also render <stem>.png")
        out.add_argument("--recover", action="store_true",
                         help="read a damaged (e.g. truncated) .mcap log up to its last complete record and say what was skipped")
    out.add_argument("--force", action="store_true", help="overwrite existing outputs")
    viewer = out.add_mutually_exclusive_group()
    viewer.add_argument("--spawn", action="store_true", help="also stream to a newly spawned rerun viewer")
    viewer.add_argument("--connect", metavar="ADDR",
                        help="also stream to a running rerun viewer at ADDR (e.g. rerun+http://127.0.0.1:9876/proxy)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="Turn recorded robot logs and maps into drivable, curvature-bounded paths for "
        "car-like vehicles (hex grid -> curvature-constrained A* -> ribbon smoother).",
        epilog="Exit status: 0 ok, 1 no path found (a failure code), 2 unusable input or arguments.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "plan", help="plan one path on a log or a map",
        description="Plan a path on INPUT and write <stem>.plan.json, <stem>.rrd and, for a log, "
        "<stem>.hexpath.mcap into OUTDIR.",
        epilog="Exit status: 0 ok, 1 no path found (a failure code), 2 unusable input or arguments.",
    )
    p.add_argument("input", metavar="INPUT",
                   help="a log (.mcap, rosbag2 folder or .db3, ROS 1 .bag), a map_server .yaml, a .hexmap, or a .pcd/.ply cloud")
    add_run_options(p, plan=True)
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser(
        "replay", help="replan at every map update along a recorded drive",
        description="Walk LOG in time order; at each map update (a new OccupancyGrid, or every "
        "[replay] every_n_clouds clouds / scans) replan from the vehicle's pose at that time to the "
        "goal valid then. Every plan goes into <stem>.hexpath.mcap at its log time and onto the rerun "
        "timeline; <stem>.replay.json and the printed summary give plans, failures by code, plan-time "
        "percentiles and how often the route changed.",
        epilog="Exit status: 0 when some plan succeeded, 1 when none did, 2 unusable input or arguments.",
    )
    p.add_argument("log", metavar="LOG", help="a log (.mcap, rosbag2 folder or .db3, ROS 1 .bag)")
    add_run_options(p, plan=False)
    progress = p.add_mutually_exclusive_group()
    progress.add_argument("--progress", action="store_true", default=None,
                          help="draw the progress bar even when stderr is not a terminal")
    progress.add_argument("--no-progress", action="store_false", dest="progress", help="never draw it")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser(
        "primitives", help="print the motion primitive table",
        description="Print the 9 primitives of the c3 model: canonical turn triple, the paper's ID, "
        "the three Table II cost columns and, with --compute, the costs computed by hexpath's own "
        "smoother (median curvature x r_min at the configured r_min / r_c) and their rank agreement "
        "with the paper's Ribbon column.",
    )
    p.add_argument("--compute", action="store_true", help="add the costs computed by the ribbon smoother")
    _add_config_options(p)
    p.set_defaults(func=cmd_primitives)

    p = sub.add_parser(
        "config", help="print the configuration",
        description="Print the resolved configuration of --config and --set as TOML (checking it), "
        "or with --dump every key with its default.",
    )
    p.add_argument("--dump", action="store_true", help="print the defaults, commented")
    _add_config_options(p)
    p.set_defaults(func=cmd_config)

    from .batch_cmd import add_batch_parser  # `hexpath batch` lives in its own module

    add_batch_parser(sub)
    return parser


# --------------------------------------------------------------------------------------------
# commands


def resolve_config(args: argparse.Namespace):
    """The Config from ``--config`` and ``--set`` (raises pipeline.config.ConfigError)."""
    from pipeline.config import load_config

    return load_config(args.config, args.overrides)


def print_verbose(config, stream: TextIO) -> None:
    """Write the resolved configuration as TOML (``--verbose``)."""
    from pipeline.config import format_toml

    stream.write(f"# resolved configuration (r_c = {config.r_c:.6g} m, sample_spacing = {config.sample_spacing:.6g} m)\n")
    stream.write(format_toml(config))


def _print_timing(timing: dict[str, float], stream: TextIO) -> None:
    stream.write("timing (s): " + ", ".join(f"{k} {v:.3f}" for k, v in timing.items()) + "\n")


def _summary_line(outcome) -> str:
    r = outcome.result
    parts = [r.status.value]
    if r.search is not None and r.search.path is not None:
        parts.append(f"{len(r.search.path.cells)} cells")
    if r.smooth is not None:
        parts.append(f"length {r.smooth.length:.2f} m")
    if r.certificate is not None:
        c = r.certificate
        parts.append(f"max |kappa| {c.max_abs_kappa:.4f} 1/m (limit {c.kappa_limit:.4f})")
        parts.append("certificate ok" if c.ok else "certificate FAILED")
    written = ", ".join(str(p) for p in outcome.outputs.values())
    return "; ".join(parts) + (f" -> {written}" if written else "")


def cmd_plan(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    config = resolve_config(args)
    if args.verbose:
        print_verbose(config, err)
    from pipeline.runner import run_plan

    outcome = run_plan(
        args.input, config,
        start=args.start or args.start_cell, goal=args.goal or args.goal_cell,
        outdir=args.outdir, rerun=False if args.no_rerun else None, png=True if args.png else None,
        force=args.force, spawn=args.spawn, connect=args.connect, recover=args.recover,
    )
    if outcome.recovered:
        err.write(f"{PROG}: warning: {outcome.recovered}\n")
    if args.json:
        from pipeline.plan_json import format_plan_json

        out.write(format_plan_json(outcome.document))
    else:
        out.write(_summary_line(outcome) + "\n")
    if args.verbose:
        _print_timing(outcome.timing, err)
    if not outcome.result.ok:
        print_error(err, outcome.result.status.value, outcome.result.message)
    return outcome.exit_status


def cmd_replay(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    import json

    config = resolve_config(args)
    if args.verbose:
        print_verbose(config, err)
    from pipeline.runner import run_replay

    from .progress import ProgressBar

    with ProgressBar("replay", stream=err, enabled=args.progress) as bar:
        outcome = run_replay(
            args.log, config,
            start=args.start or args.start_cell, goal=args.goal or args.goal_cell,
            outdir=args.outdir, rerun=False if args.no_rerun else None, force=args.force,
            spawn=args.spawn, connect=args.connect, progress=lambda done, total: bar.update(done, total),
        )
    summary = outcome.summary()
    if args.json:
        out.write(json.dumps(summary, indent=2) + "\n")
    else:
        out.write(_replay_text(summary, outcome.outputs))
    if args.verbose:
        _print_timing(outcome.timing, err)
    if outcome.exit_status != EXIT_OK:
        if outcome.steps:
            print_error(err, "NO_VALID_PATH", f"none of {len(outcome.steps)} plans succeeded")
        else:
            print_error(err, "NO_MAP", "no map update to plan on (none with a recorded pose and goal before it)")
    return outcome.exit_status


def _replay_text(summary: dict[str, Any], outputs: dict[str, Any]) -> str:
    t = summary["plan_time_s"]
    times = "n/a" if t["p50"] is None else f"p50 {t['p50'] * 1e3:.1f} ms, p90 {t['p90'] * 1e3:.1f} ms, max {t['max'] * 1e3:.1f} ms"
    failures = ", ".join(f"{k} {v}" for k, v in summary["failures"].items()) or "none"
    lines = [
        f"plans: {summary['plans']} ({summary['ok']} ok)",
        f"failures: {failures}",
        f"plan time: {times}",
        f"route changes: {summary['route_changes']}",
        "written: " + ", ".join(str(p) for p in outputs.values()),
    ]
    return "\n".join(lines) + "\n"


def cmd_primitives(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    config = resolve_config(args)
    if args.compute:
        from planner.primitive_costs import format_comparison_table

        out.write(format_comparison_table(config.vehicle.r_min / config.r_c))
    else:
        from planner import format_primitive_table

        out.write(format_primitive_table())
    return EXIT_OK


def cmd_config(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from pipeline.config import dump_defaults, format_toml

    out.write(dump_defaults() if args.dump else format_toml(resolve_config(args)))
    return EXIT_OK


# --------------------------------------------------------------------------------------------
# errors


def print_error(err: TextIO, code: str, message: str) -> None:
    """The one-line error every command prints: ``hexpath: error: CODE: message``."""
    err.write(f"{PROG}: error: {code}: {' '.join(str(message).split())}\n")


def _known_failure(exc: BaseException) -> tuple[int, str] | None:
    """(exit status, failure code) of an error the user can act on; None for anything else."""
    from hexgrid import HexgridError
    from pipeline.config import ConfigError
    from pipeline.errors import NoMapData, PipelineError
    from pipeline.runner import RunError, exit_status

    if isinstance(exc, RunError):
        return exit_status(exc.code), exc.code.value
    if isinstance(exc, NoMapData):
        return exc.exit_code, "NO_MAP"
    if isinstance(exc, PipelineError):
        return exc.exit_code, "INVALID_INPUT"
    if isinstance(exc, (ConfigError, HexgridError, OSError)):
        return EXIT_INPUT, "INVALID_INPUT"
    return None


def _describe(exc: BaseException) -> str:
    """The one-line message: library errors carry their own; a bare OSError gets "reason: file"."""
    if type(exc).__module__ == "builtins" and isinstance(exc, OSError) and exc.strerror:
        return f"{exc.strerror}: {exc.filename}" if exc.filename else exc.strerror
    return str(exc) or type(exc).__name__


def main(argv: Sequence[str] | None = None, *, stdout: TextIO | None = None, stderr: TextIO | None = None) -> int:
    """Run one ``hexpath`` command; returns the exit status (never raises, never exits)."""
    out = sys.stdout if stdout is None else stdout
    err = sys.stderr if stderr is None else stderr
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        print_error(err, "INVALID_INPUT", str(exc))
        return EXIT_INPUT
    except SystemExit as exc:  # --help and --version exit through argparse
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help(err)
        return EXIT_INPUT
    func: Callable[[argparse.Namespace, TextIO, TextIO], int] = args.func
    try:
        return func(args, out, err)
    except KeyboardInterrupt:
        err.write(f"{PROG}: interrupted\n")
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place library errors become messages
        known = _known_failure(exc)
        if args.verbose:
            traceback.print_exc(file=err)
        if known is not None:
            status, code = known
            print_error(err, code, _describe(exc))
            return status
        hint = "" if args.verbose else " (run with --verbose for the traceback)"
        print_error(err, "INTERNAL_ERROR", f"{type(exc).__name__}: {exc}{hint}")
        return EXIT_NO_PATH


if __name__ == "__main__":
    sys.exit(main())
