"""Benchmark: end-to-end ``hexpath plan`` per sample log split by stage, and replay plans per second.

For each log: one cold run in a fresh process (``python -m tools.cli plan ... --json``: includes
the import of numba / open3d / rerun and numba's cache loading), then ``--repeat`` warm runs in this
process (median per stage), and as the same-process baseline the time to read and deserialise
every message of the log with rosbags (what any tool reading the log pays). Then one replay.

    python -m tools.bench_cli [--repeat 3] [LOG ...]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Sequence

STAGES = ("import", "read", "map", "rasterise_inflate", "search", "smooth", "certify", "write", "total")


def read_all(path: Path) -> float:
    """Seconds to read and deserialise every message of ``path`` (the baseline)."""
    from rosbags.highlevel import AnyReader

    from pipeline.ros_mcap import typestore

    t0 = time.perf_counter()
    with AnyReader([path], default_typestore=typestore()) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
    return time.perf_counter() - t0


def cold_run(path: Path, outdir: Path) -> tuple[float, dict[str, float]]:
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "tools.cli", "plan", str(path), "-o", str(outdir), "--force", "--json"],
        capture_output=True, text=True,
    )
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{path}: exit {proc.returncode}: {proc.stderr.strip()}")
    return wall, json.loads(proc.stdout)["timing"]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("logs", nargs="*", type=Path, help="logs (default: sample_logs/*.mcap)")
    parser.add_argument("--repeat", type=int, default=3, help="warm runs per log (default 3)")
    args = parser.parse_args(argv)
    logs = args.logs or sorted(Path("sample_logs").glob("*.mcap"))

    from pipeline.config import Config
    from pipeline.runner import run_plan, run_replay

    config = Config()
    rows = []
    with tempfile.TemporaryDirectory(prefix="hexpath-bench-") as tmp:
        out = Path(tmp)
        for log in logs:
            cold_wall, cold = cold_run(log, out / "cold")
            warm: dict[str, list[float]] = {k: [] for k in STAGES}
            for _ in range(args.repeat):
                outcome = run_plan(log, config, outdir=out / "warm", force=True)
                for k in STAGES:
                    warm[k].append(outcome.timing.get(k, 0.0))
            baseline = statistics.median(read_all(log) for _ in range(args.repeat))
            t0 = time.perf_counter()
            replay = run_replay(log, config, outdir=out / "replay", force=True, rerun=False)
            replay_s = time.perf_counter() - t0
            rows.append((log.name, cold_wall, cold, {k: statistics.median(v) for k, v in warm.items()}, baseline,
                         len(replay.steps), replay_s))

    head = f"{'log':<16} {'run':<5} " + " ".join(f"{k[:9]:>9}" for k in STAGES) + f" {'wall':>7} {'x read':>7}"
    print(head)
    print("-" * len(head))
    for name, cold_wall, cold, warm, baseline, _, _ in rows:
        for label, timing, wall in (("cold", cold, cold_wall), ("warm", warm, None)):
            cells = " ".join(f"{timing.get(k, 0.0):9.3f}" for k in STAGES)
            wall_text = f"{wall:7.2f}" if wall is not None else f"{'':>7}"
            print(f"{name:<16} {label:<5} {cells} {wall_text} {timing['total'] / baseline:7.1f}")
        print(f"{name:<16} {'read':<5} baseline: rosbags read + deserialise of every message {baseline:.3f} s")
    print()
    # x plan: seconds per replan over one warm `plan` of the same log (which reads the log once)
    print(f"{'log':<16} {'replans':>7} {'time s':>8} {'plans/s':>8} {'x plan':>7}")
    for name, _, _, warm, _, n, replay_s in rows:
        print(f"{name:<16} {n:7d} {replay_s:8.2f} {n / replay_s:8.2f} {replay_s / n / warm['total']:7.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
