"""Long fuzz run over hexpath's input parsers and decoders (the CI tests run the same targets briefly).

    python -m tools.fuzz_long [--examples 10000] [--targets hexmap,mcap] [--seed 0] [--time-limit S]

For every target of :mod:`tools.fuzzing` it draws ``--examples`` inputs with hypothesis (generate
phase only, no shrinking, no database), runs each under a per-input alarm (an input that takes
longer than ``--hang-s`` counts as a hang) and counts the outcomes: accepted, each allowed error
class, and unexpected (tracebacks, over-allocations, hangs). The cheap targets measure each input's
Python-heap peak (tracemalloc); the MCAP target (~0.2 s per input: rosbags compiles its
deserialisers per file) only checks the process's peak RSS at the end. Prints a Markdown table;
exits 1 if anything unexpected happened. The first few unexpected inputs are printed with their
errors.
"""

from __future__ import annotations

import argparse
import collections
import resource
import signal
import sys
import time
from typing import Any

from hypothesis import HealthCheck, Phase, given, seed, settings

from tools.fuzzing import TARGETS, UnexpectedError, run_one


class _Hang(Exception):
    pass


def _alarm(signum: int, frame: Any) -> None:
    raise _Hang()


def fuzz(name: str, examples: int, seed_value: int, hang_s: int, time_limit_s: float) -> dict[str, Any]:
    counts: collections.Counter[str] = collections.Counter()
    failures: list[str] = []
    measure = name != "mcap"
    t0 = time.perf_counter()

    @seed(seed_value)
    @settings(max_examples=examples, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(TARGETS[name][0]())
    def one(item: Any) -> None:
        if time.perf_counter() - t0 > time_limit_s:
            counts["(skipped: time limit)"] += 1
            return
        signal.alarm(hang_s)
        try:
            counts[run_one(name, item, measure_memory=measure) or "accepted"] += 1
        except UnexpectedError as exc:
            counts["UNEXPECTED"] += 1
            if len(failures) < 5:
                failures.append(f"{exc} <- {item!r:.300}")
        except _Hang:
            counts["UNEXPECTED"] += 1
            failures.append(f"hang > {hang_s} s <- {item!r:.300}")
        finally:
            signal.alarm(0)

    one()
    tried = sum(v for k, v in counts.items() if not k.startswith("(skipped"))
    return {"target": name, "tried": tried, "counts": dict(counts), "failures": failures,
            "seconds": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=10_000)
    ap.add_argument("--targets", default=",".join(TARGETS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--hang-s", type=int, default=30)
    ap.add_argument("--time-limit", type=float, default=float("inf"), help="seconds per target")
    args = ap.parse_args(argv)
    signal.signal(signal.SIGALRM, _alarm)
    rows = []
    for name in args.targets.split(","):
        r = fuzz(name, args.examples, args.seed, args.hang_s, args.time_limit)
        rows.append(r)
        print(f"{name}: {r['tried']} inputs in {r['seconds']:.0f} s: {r['counts']}", file=sys.stderr, flush=True)
    rss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print("| target | inputs | accepted | allowed errors | unexpected | time (s) |")
    print("| --- | ---: | ---: | --- | ---: | ---: |")
    bad = 0
    for r in rows:
        c = r["counts"]
        errors = ", ".join(f"{k} {v}" for k, v in sorted(c.items()) if k not in ("accepted", "UNEXPECTED")
                           and not k.startswith("(skipped"))
        bad += c.get("UNEXPECTED", 0)
        print(f"| {r['target']} | {r['tried']} | {c.get('accepted', 0)} | {errors} | {c.get('UNEXPECTED', 0)} "
              f"| {r['seconds']:.0f} |")
    print(f"\npeak RSS of the whole run: {rss_mib:.0f} MiB; seed {args.seed}")
    for r in rows:
        for f in r["failures"]:
            print(f"- {r['target']}: {f}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
