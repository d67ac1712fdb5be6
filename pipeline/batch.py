"""Batch planning: many inputs, one isolated task each, on a local process pool or a Ray cluster.

The flow is ``discover_inputs`` (files, directories, globs) -> ``read_overrides`` (optional per-input
start/goal) -> ``BatchJob`` list (built by the caller, who owns parsing the plan options) ->
``run_batch`` -> ``InputSummary`` per input, also written as ``summary.jsonl`` / ``summary.csv``.

Layout of OUTDIR::

    OUTDIR/<outputs of each input>            (a sub-directory only for inputs whose stems collide)
    OUTDIR/.hexpath-batch/done/<key>.json     completion record: fingerprint, outputs, summary
    OUTDIR/.hexpath-batch/staging/<key>-<id>/ where a running task writes (removed afterwards)
    OUTDIR/summary.jsonl, OUTDIR/summary.csv

Every task plans into its own staging directory and only then moves its files into place
(``os.replace``, atomic on one file system) and writes its completion record last. So a task
that raises, is killed (SIGKILL, out of memory) or is interrupted never leaves a partial file
under its final name, and resume is a check of the completion record against the files (same
input and options fingerprint, same size and mtime, the plan JSON parses, the MCAP summary
section is readable) rather than a check that files exist.

Worker processes are forked from a ``forkserver`` that has imported only this module (or
started with ``spawn``): numba and open3d are not fork-safe once imported, and are only ever
imported inside the workers.
A crashed worker breaks a ``ProcessPoolExecutor``; the pool is rebuilt and the tasks that were
running with it are re-run one at a time, so the input that kills its worker is named exactly
(and gets the machine's memory to itself on the retry) while the others complete.
"""

from __future__ import annotations

import csv
import dataclasses
import enum
import glob
import hashlib
import io
import json
import math
import os
import re
import shutil
import signal
import time
import uuid
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "BatchError",
    "BatchJob",
    "BatchResult",
    "EndpointOverride",
    "InputNotFound",
    "InputSummary",
    "NoInputs",
    "OverridesError",
    "PlanReport",
    "Progress",
    "RayUnavailable",
    "UnsupportedInput",
    "assign_output_dirs",
    "batch_exit_code",
    "discover_inputs",
    "plan_with_pipeline",
    "read_overrides",
    "run_batch",
    "run_task",
    "write_summary",
]

#: File suffixes that are inputs; a directory holding ``metadata.yaml`` is a rosbag2 input.
INPUT_SUFFIXES = (".mcap", ".bag", ".yaml", ".hexmap")
OVERRIDE_COLUMNS = ("input", "start", "goal", "start_cell", "goal_cell")
SUMMARY_COLUMNS = ("input", "status", "exit_code", "plan_time_s", "path_length_m",
                   "max_abs_kappa", "outputs", "error", "resumed", "wall_time_s")
STATE_DIR = ".hexpath-batch"
DONE_SCHEMA = "hexpath.batch-done/1"
#: Per-input statuses of the batch itself, beside the planner's ``Status`` codes.
STATUS_ERROR = "error"              # the task raised
STATUS_CRASHED = "crashed"          # the worker process died (killed, out of memory, segfault)
STATUS_INTERRUPTED = "interrupted"  # Ctrl-C before the input finished
EXIT_INTERRUPTED = 130
_GLOB_CHARS = re.compile(r"[*?\[]")


# ----------------------------------------------------------------------------------------- errors

class BatchError(ValueError):
    """Unusable batch arguments (the CLI exits 2 with the message)."""


class InputNotFound(BatchError):
    def __init__(self, path: str) -> None:
        super().__init__(f"input not found: {path}")
        self.path = path


class NoInputs(BatchError):
    def __init__(self, pattern: str | None = None) -> None:
        where = f"pattern {pattern!r} matches nothing" if pattern else "no inputs given"
        super().__init__(f"no inputs: {where}")
        self.pattern = pattern


class UnsupportedInput(BatchError):
    def __init__(self, path: str) -> None:
        super().__init__(f"not a supported input (expected {', '.join(INPUT_SUFFIXES)} "
                         f"or a rosbag2 directory): {path}")
        self.path = path


class OverridesError(BatchError):
    def __init__(self, path: str, line: int, message: str) -> None:
        super().__init__(f"{path}:{line}: {message}")
        self.path, self.line, self.message = path, line, message


class RayUnavailable(BatchError):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


# ---------------------------------------------------------------------------------------- records

@dataclasses.dataclass(frozen=True)
class EndpointOverride:
    """One row of the overrides file; strings in the ``hexpath plan`` option syntax, None = not set."""

    start: str | None = None
    goal: str | None = None
    start_cell: str | None = None
    goal_cell: str | None = None


@dataclasses.dataclass(frozen=True)
class BatchJob:
    """One input and the keyword arguments for the plan function (config, start, goal, ...).

    ``out_subdir`` is "" (outputs directly in OUTDIR) or a unique sub-directory name.
    ``options`` must be picklable; its canonical JSON is part of the resume fingerprint.
    """

    input: Path
    options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    out_subdir: str = ""


@dataclasses.dataclass(frozen=True)
class PlanReport:
    """What a plan function returns about one input (outputs are the files it wrote)."""

    status: str
    exit_code: int
    message: str = ""
    plan_time_s: float | None = None
    path_length_m: float | None = None
    max_abs_kappa: float | None = None


@dataclasses.dataclass(frozen=True)
class InputSummary:
    """The summary record of one input. Times in seconds, length in metres, kappa in 1/m."""

    input: str
    status: str
    exit_code: int
    plan_time_s: float | None = None
    path_length_m: float | None = None
    max_abs_kappa: float | None = None
    outputs: tuple[str, ...] = ()
    error: str | None = None
    resumed: bool = False
    wall_time_s: float | None = None

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["outputs"] = list(self.outputs)
        return d


@dataclasses.dataclass(frozen=True)
class Progress:
    """Sent to the progress callback after every finished (or skipped) input."""

    done: int
    total: int
    failures: int
    skipped: int
    elapsed_s: float
    eta_s: float | None
    last: InputSummary


@dataclasses.dataclass(frozen=True)
class BatchResult:
    summaries: tuple[InputSummary, ...]   # in job order
    interrupted: bool
    elapsed_s: float
    summary_paths: tuple[Path, ...]

    @property
    def exit_code(self) -> int:
        return EXIT_INTERRUPTED if self.interrupted else batch_exit_code(self.summaries)


@dataclasses.dataclass(frozen=True)
class _Task:
    """Everything a worker needs; picklable (``plan_fn`` must be a module-level function)."""

    job: BatchJob
    outdir: Path
    key: str
    fingerprint: str
    plan_fn: Callable[[Path, Path, Mapping[str, Any]], PlanReport]


PlanFn = Callable[[Path, Path, Mapping[str, Any]], PlanReport]


def batch_exit_code(summaries: Sequence[InputSummary]) -> int:
    """0 if every input succeeded, else the worst per-input exit code (2 unusable > 1 no path).

    Inputs that raised or crashed count as unusable (2). An empty batch is 0.
    """
    return max((s.exit_code for s in summaries), default=0)


# -------------------------------------------------------------------------------------- discovery

def _is_rosbag2_dir(path: Path) -> bool:
    return (path / "metadata.yaml").is_file()


def _is_map_yaml(path: Path) -> bool:
    """A map_server map YAML names its image; other YAML found while scanning is not an input."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            return any(re.match(r"\s*image\s*:", line) for line in f)
    except OSError:
        return False


def _scan_dir(root: Path, exclude: frozenset[Path]) -> Iterator[Path]:
    """Inputs below ``root`` in sorted order; rosbag2, hidden and excluded directories are not
    entered."""
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        keep = []
        for d in sorted(dirnames):
            if d.startswith(".") or (here / d).resolve() in exclude:
                continue
            if _is_rosbag2_dir(here / d):
                yield here / d
            else:
                keep.append(d)
        dirnames[:] = keep
        for name in sorted(filenames):
            p = here / name
            if p.suffix in (".mcap", ".bag", ".hexmap") or (p.suffix == ".yaml" and _is_map_yaml(p)):
                yield p


def discover_inputs(paths: Sequence[str | os.PathLike[str]], *,
                    exclude: Sequence[str | os.PathLike[str]] = ()) -> list[Path]:
    """Expand files, directories (recursively) and glob patterns into absolute input paths.

    Order: the arguments' order, each directory or glob expanded in sorted order; an input
    reached twice (same resolved path) is kept at its first position. Explicitly named files
    must have a supported suffix (any ``.yaml``); while scanning directories a ``.yaml`` is
    taken only if it names an ``image:`` (a map_server map). Directory scans and globs skip
    everything under ``exclude`` (the batch's OUTDIR, so that outputs never become inputs).

    Raises NoInputs (nothing given, or a glob matching nothing), InputNotFound, UnsupportedInput.
    """
    if not paths:
        raise NoInputs()
    found: list[Path] = []
    seen: set[Path] = set()
    excluded = frozenset(Path(e).resolve() for e in exclude)

    def is_excluded(p: Path) -> bool:
        r = p.resolve()
        return any(r == e or e in r.parents for e in excluded)

    def add(p: Path) -> None:
        r = p.resolve()
        if r not in seen:
            seen.add(r)
            found.append(r)

    for raw in paths:
        s = os.fspath(raw)
        if _GLOB_CHARS.search(s) and not os.path.exists(s):
            matches = sorted(glob.glob(s, recursive=True))
            if not matches:
                raise NoInputs(s)
            candidates = [Path(m) for m in matches if not is_excluded(Path(m))]
        else:
            candidates = [Path(s)]
        for p in candidates:
            if not p.exists():
                raise InputNotFound(s)
            if p.is_dir():
                if _is_rosbag2_dir(p):
                    add(p)
                else:
                    for q in _scan_dir(p, excluded):
                        add(q)
            elif p.suffix in INPUT_SUFFIXES:
                add(p)
            elif len(candidates) == 1:
                raise UnsupportedInput(s)
            # a glob may match unrelated files (e.g. *.png next to maps): they are not inputs
    if not found:
        raise NoInputs(", ".join(os.fspath(p) for p in paths))
    return found


def _stem(path: Path) -> str:
    return path.name if path.is_dir() else path.stem


def assign_output_dirs(inputs: Sequence[Path]) -> list[str]:
    """Output sub-directory per input: "" when its stem is unique in the batch, else
    ``<stem>-<8 hex digits of its path>`` for every input sharing that stem (maps are often
    all called ``map.yaml``). Deterministic for the same set of inputs."""
    counts: dict[str, int] = {}
    for p in inputs:
        counts[_stem(p)] = counts.get(_stem(p), 0) + 1
    out = []
    for p in inputs:
        stem = _stem(p)
        if counts[stem] == 1:
            out.append("")
        else:
            out.append(f"{stem}-{hashlib.sha1(os.fspath(p).encode()).hexdigest()[:8]}")
    return out


# -------------------------------------------------------------------------------------- overrides

def _override_value(value: Any, where: Callable[[str], OverridesError], column: str) -> str | None:
    if value is None:
        return None
    if isinstance(value, (list, tuple)):
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise where(f"{column}: a list must hold numbers, got {value!r}")
        return ",".join(repr(v) if isinstance(v, float) else str(v) for v in value)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        raise where(f"{column}: expected 'X,Y[,YAW]' text or a list of numbers, got {value!r}")
    if not isinstance(value, str):
        raise where(f"{column}: expected text or a list of numbers, got {type(value).__name__}")
    value = value.strip()
    return value or None


def read_overrides(path: str | os.PathLike[str], inputs: Sequence[Path]) -> dict[Path, EndpointOverride]:
    """Read per-input start/goal overrides from CSV (with a header) or JSONL (``.jsonl``).

    Columns/keys: ``input`` (required; relative paths are relative to the overrides file's
    directory) and any of ``start``, ``goal``, ``start_cell``, ``goal_cell`` in the ``hexpath
    plan`` option syntax (JSONL may give a list of numbers). Empty values mean "not overridden".
    Returns {resolved input path: override}. Raises OverridesError (with the 1-based line) for an
    unknown column, a missing input, an input that is not in ``inputs``, a duplicate row, or a
    row giving both ``start`` and ``start_cell`` (or both goals).
    """
    path = Path(path)
    name = os.fspath(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise OverridesError(name, 0, f"cannot read overrides file: {e}") from None
    rows: list[tuple[int, dict[str, Any]]] = []
    if path.suffix == ".jsonl":
        for lineno, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            try:
                obj = json.loads(line)
            except json.JSONDecodeError as e:
                raise OverridesError(name, lineno, f"not JSON: {e.msg}") from None
            if not isinstance(obj, dict):
                raise OverridesError(name, lineno, "each line must be a JSON object")
            rows.append((lineno, obj))
    else:
        reader = csv.DictReader(io.StringIO(text))
        if not reader.fieldnames:
            raise OverridesError(name, 1, "empty overrides file (a header line is required)")
        for row in reader:
            if None in row:
                raise OverridesError(name, reader.line_num, "more values than header columns")
            rows.append((reader.line_num, {k.strip(): v for k, v in row.items()}))
        unknown = [c for c in (f.strip() for f in reader.fieldnames) if c not in OVERRIDE_COLUMNS]
        if unknown:
            raise OverridesError(name, 1, f"unknown column {unknown[0]!r} "
                                          f"(allowed: {', '.join(OVERRIDE_COLUMNS)})")
    wanted = {p.resolve(): p for p in inputs}
    result: dict[Path, EndpointOverride] = {}
    for lineno, obj in rows:
        def where(msg: str, _l: int = lineno) -> OverridesError:
            return OverridesError(name, _l, msg)

        unknown = [k for k in obj if k not in OVERRIDE_COLUMNS]
        if unknown:
            raise where(f"unknown key {unknown[0]!r} (allowed: {', '.join(OVERRIDE_COLUMNS)})")
        raw_input = obj.get("input")
        if not isinstance(raw_input, str) or not raw_input.strip():
            raise where("missing 'input'")
        p = Path(raw_input.strip())
        p = (p if p.is_absolute() else path.parent / p).resolve()
        if p not in wanted:
            raise where(f"input {raw_input.strip()!r} is not among the batch inputs")
        if p in result:
            raise where(f"input {raw_input.strip()!r} is listed twice")
        vals = {c: _override_value(obj.get(c), where, c) for c in OVERRIDE_COLUMNS[1:]}
        for a, b in (("start", "start_cell"), ("goal", "goal_cell")):
            if vals[a] is not None and vals[b] is not None:
                raise where(f"give either {a!r} or {b!r}, not both")
        result[p] = EndpointOverride(**vals)
    return result


# ------------------------------------------------------------------------------ fingerprinting

def _canonical(obj: Any) -> Any:
    """A JSON-able, deterministic image of options (dataclasses, enums, paths, numpy values)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__type__": type(obj).__qualname__,
                **{f.name: _canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, enum.Enum):
        return _canonical(obj.value)
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, float):
        return repr(obj)
    if obj is None or isinstance(obj, (str, int, bool)):
        return obj
    if isinstance(obj, (np.ndarray, np.generic)):
        return _canonical(obj.tolist())
    return repr(obj)


def _stat_entry(p: Path, rel: str) -> list[Any]:
    st = p.stat()
    return [rel, st.st_size, st.st_mtime_ns]


def _input_fingerprint(path: Path) -> list[Any]:
    """Size and mtime of the input's files (a rosbag2 directory's files; a map YAML's image)."""
    if path.is_dir():
        return [_stat_entry(Path(d) / f, os.path.relpath(Path(d) / f, path))
                for d, _, fs in sorted(os.walk(path)) for f in sorted(fs)]
    entries = [_stat_entry(path, path.name)]
    if path.suffix == ".yaml":
        try:
            m = re.search(r"^\s*image\s*:\s*['\"]?([^'\"\n#]+?)['\"]?\s*$",
                          path.read_text(encoding="utf-8", errors="replace"), re.M)
        except OSError:
            m = None
        if m:
            image = path.parent / m.group(1)
            if image.is_file():
                entries.append(_stat_entry(image, m.group(1)))
    return entries


def _fingerprint(job: BatchJob) -> str:
    try:
        from importlib.metadata import version
        hexpath_version = version("hexpath")
    except Exception:  # not installed (running from a checkout)
        hexpath_version = "checkout"
    blob = json.dumps({"input": os.fspath(job.input), "files": _input_fingerprint(job.input),
                       "options": _canonical(job.options), "out_subdir": job.out_subdir,
                       "hexpath": hexpath_version}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def _job_key(job: BatchJob) -> str:
    stem = job.out_subdir or _stem(job.input)
    return f"{stem}-{hashlib.sha1(os.fspath(job.input).encode()).hexdigest()[:12]}"


# ----------------------------------------------------------------------------------- atomic files

def _write_atomic(path: Path, data: str) -> None:
    """Write text to a temporary file beside ``path`` and rename it into place."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_summary(outdir: Path, summaries: Sequence[InputSummary]) -> tuple[Path, Path]:
    """Write ``summary.jsonl`` and ``summary.csv`` in OUTDIR atomically; returns their paths."""
    outdir.mkdir(parents=True, exist_ok=True)
    jsonl = "".join(json.dumps(s.as_dict(), sort_keys=False) + "\n" for s in summaries)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SUMMARY_COLUMNS)
    for s in summaries:
        d = s.as_dict()
        d["outputs"] = ";".join(s.outputs)
        w.writerow(["" if d[c] is None else d[c] for c in SUMMARY_COLUMNS])
    pj, pc = outdir / "summary.jsonl", outdir / "summary.csv"
    _write_atomic(pj, jsonl)
    _write_atomic(pc, buf.getvalue())
    return pj, pc


# ------------------------------------------------------------------------------------ the task

def _done_path(outdir: Path, key: str) -> Path:
    return outdir / STATE_DIR / "done" / f"{key}.json"


def _staging_root(outdir: Path) -> Path:
    return outdir / STATE_DIR / "staging"


def _error_text(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def run_task(task: _Task) -> InputSummary:
    """Plan one input into a staging directory, move its outputs into place, record completion.

    Module-level and picklable: the same function runs in a process-pool worker and as a Ray
    task. Exceptions of the plan function become an ``error`` summary (exit code 2); only the
    death of the process itself escapes (the caller records it as ``crashed``).
    """
    t0 = time.perf_counter()
    job, outdir = task.job, task.outdir
    staging = _staging_root(outdir) / f"{task.key}-{uuid.uuid4().hex[:8]}"
    final_dir = outdir / job.out_subdir if job.out_subdir else outdir
    done = _done_path(outdir, task.key)
    try:
        staging.mkdir(parents=True)
        try:
            report = task.plan_fn(job.input, staging, job.options)
        except Exception as e:  # the input's failure, not the batch's: record it and go on
            return InputSummary(os.fspath(job.input), STATUS_ERROR, 2, error=_error_text(e),
                                wall_time_s=time.perf_counter() - t0)
        # the old record goes first: a crash between here and the new record means "redo"
        done.unlink(missing_ok=True)
        final_dir.mkdir(parents=True, exist_ok=True)
        outputs = []
        for produced in sorted(staging.iterdir()):
            target = final_dir / produced.name
            os.replace(produced, target)
            st = target.stat()
            outputs.append({"path": os.fspath(target), "size": st.st_size, "mtime_ns": st.st_mtime_ns})
        summary = InputSummary(
            os.fspath(job.input), str(report.status), int(report.exit_code),
            plan_time_s=report.plan_time_s, path_length_m=report.path_length_m,
            max_abs_kappa=report.max_abs_kappa, outputs=tuple(o["path"] for o in outputs),
            error=(report.message or None) if report.exit_code else None,
            wall_time_s=time.perf_counter() - t0)
        done.parent.mkdir(parents=True, exist_ok=True)
        _write_atomic(done, json.dumps({"schema": DONE_SCHEMA, "fingerprint": task.fingerprint,
                                        "outputs": outputs, "summary": summary.as_dict()}))
        return summary
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _output_is_complete(entry: Mapping[str, Any], status: str) -> bool:
    p = Path(entry["path"])
    try:
        st = p.stat()
    except OSError:
        return False
    if st.st_size != entry["size"] or st.st_mtime_ns != entry["mtime_ns"]:
        return False
    if p.suffix == ".json":
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return False
        return not (isinstance(doc, dict) and "status" in doc and doc["status"] != status)
    if p.suffix == ".mcap":
        from mcap.reader import make_reader
        try:
            with open(p, "rb") as f:
                return make_reader(f).get_summary() is not None
        except Exception:  # any decoding error means the file is not a complete MCAP
            return False
    return True


def _completed(task: _Task) -> InputSummary | None:
    """The recorded summary if this task's outputs are complete for the same fingerprint."""
    try:
        rec = json.loads(_done_path(task.outdir, task.key).read_text(encoding="utf-8"))
        if rec.get("schema") != DONE_SCHEMA or rec.get("fingerprint") != task.fingerprint:
            return None
        s = rec["summary"]
        if not all(_output_is_complete(o, s["status"]) for o in rec["outputs"]):
            return None
        s["outputs"] = tuple(s["outputs"])
        s["resumed"] = True
        return InputSummary(**s)
    except (OSError, ValueError, KeyError, TypeError):
        return None


# ------------------------------------------------------------------------------------ executors

def _all_cores() -> int:
    """The CPUs this process may run on (the affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _ignore_sigint() -> None:
    """Pool worker initialiser: Ctrl-C goes to the driver, which stops the workers itself."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _crashed(task: _Task, reason: str) -> InputSummary:
    return InputSummary(os.fspath(task.job.input), STATUS_CRASHED, 2, error=reason)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and kill the workers (their staging dirs are removed later)."""
    # _processes is the executor's own table of its workers; there is no public way to
    # terminate running tasks, and waiting for them could take as long as the slowest input.
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)
        if p.is_alive():
            p.kill()
            p.join(timeout=5)


def _iter_local(tasks: Sequence[_Task], workers: int, mp_context: str) -> Iterator[InputSummary]:
    """Run tasks on a process pool, yielding summaries as they finish.

    At most ``workers`` tasks are in flight, so when a worker dies exactly the running tasks are
    suspects: one suspect is the culprit; several are re-run one at a time on the new pool.
    """
    ctx = get_context(mp_context)
    if mp_context == "forkserver":
        # the server imports only this module (numpy, no numba / open3d, no threads of ours)
        # once; workers forked from it start in a fraction of a spawn's time, which matters
        # when a pool is rebuilt after a crash. Takes effect when the server first starts.
        ctx.set_forkserver_preload(["pipeline.batch"])
    queue: deque[_Task] = deque(tasks)
    isolate: deque[_Task] = deque()
    inflight: dict[Future[InputSummary], tuple[_Task, bool]] = {}
    pool: ProcessPoolExecutor | None = None
    finished = False
    try:
        while queue or isolate or inflight:
            if pool is None:
                pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                           initializer=_ignore_sigint)
            if isolate:
                if not inflight:
                    t = isolate.popleft()
                    inflight[pool.submit(run_task, t)] = (t, True)
            else:
                while queue and len(inflight) < workers:
                    t = queue.popleft()
                    inflight[pool.submit(run_task, t)] = (t, False)
            done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
            if any(isinstance(f.exception(), BrokenProcessPool) for f in done):
                done, _ = wait(list(inflight))  # the pool fails every task it still holds
            suspects = []
            for f in done:
                t, isolated = inflight.pop(f)
                exc = f.exception()
                if exc is None:
                    yield f.result()
                elif isinstance(exc, BrokenProcessPool):
                    suspects.append((t, isolated))
                else:  # e.g. the task could not be pickled
                    yield InputSummary(os.fspath(t.job.input), STATUS_ERROR, 2, error=_error_text(exc))
            if suspects:
                pool.shutdown(wait=True)
                pool = None
                if len(suspects) == 1 or suspects[0][1]:
                    yield _crashed(suspects[0][0], "worker process died (killed, out of memory or crashed)")
                else:
                    isolate.extend(t for t, _ in sorted(suspects, key=lambda s: tasks.index(s[0])))
        finished = True
    finally:
        if pool is not None:
            if finished:
                pool.shutdown(wait=True)
            else:
                _stop_pool(pool)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise RayUnavailable("--ray needs the optional dependency ray: "
                             "pip install 'hexpath[ray]' (or pip install 'ray>=2.9')") from None
    return ray


def _iter_ray(tasks: Sequence[_Task], address: str, num_cpus: float,
              max_retries: int) -> Iterator[InputSummary]:
    """Run tasks as Ray tasks (``num_cpus`` each, retried ``max_retries`` times when the worker
    dies), yielding summaries as ``ray.wait`` returns them. Connects to ``address`` ("auto",
    "HOST:PORT", "ray://HOST:10001") unless Ray is already initialised in this process.
    Inputs and OUTDIR must be on a file system every node sees at the same paths."""
    ray = _import_ray()
    owned = not ray.is_initialized()
    if owned:
        try:
            ray.init(address=address, log_to_driver=False)
        except (ConnectionError, ValueError, RuntimeError) as e:
            raise RayUnavailable(f"cannot connect to the Ray cluster at {address!r}: {e}") from None
    remote = ray.remote(num_cpus=num_cpus, max_retries=max_retries)(run_task)
    refs = {remote.remote(t): t for t in tasks}
    try:
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                t = refs.pop(ref)
                try:
                    yield ray.get(ref)
                except ray.exceptions.RayError as e:  # worker died after its retries, OOM, ...
                    yield _crashed(t, _error_text(e))
    finally:
        for ref in refs:
            ray.cancel(ref, force=True)
        if owned:
            ray.shutdown()


# ------------------------------------------------------------------------------------- the batch

def run_batch(jobs: Sequence[BatchJob], outdir: str | os.PathLike[str], *,
              plan_fn: PlanFn | None = None, workers: int | None = None,
              ray_address: str | None = None, ray_num_cpus: float = 1.0, ray_max_retries: int = 2,
              force: bool = False, progress: Callable[[Progress], None] | None = None,
              mp_context: str | None = None) -> BatchResult:
    """Plan every job, skipping those already complete (unless ``force``), and write the summary.

    ``plan_fn(input_path, staging_dir, options) -> PlanReport`` does the work for one input and
    writes its files into ``staging_dir``; default ``plan_with_pipeline``. It must be a
    module-level function (it is pickled to the workers). ``workers`` defaults to all cores;
    ``ray_address`` switches to Ray. ``progress`` is called after each input. ``mp_context``:
    "forkserver" (default where available) or "spawn"; never "fork" (numba and open3d are not
    fork-safe once imported).

    Ctrl-C (KeyboardInterrupt) cancels what has not started, stops the running tasks, removes
    their staging directories, writes the summary with the unfinished inputs marked
    ``interrupted`` and returns with ``interrupted=True`` (exit code 130).

    Raises BatchError for unusable arguments (including RayUnavailable).
    """
    t0 = time.perf_counter()
    outdir = Path(outdir).resolve()
    plan_fn = plan_fn or plan_with_pipeline
    if workers is None:
        workers = _all_cores()
    if workers < 1:
        raise BatchError(f"--workers must be at least 1, got {workers}")
    if mp_context is None:
        mp_context = "forkserver" if "forkserver" in get_all_start_methods() else "spawn"
    if mp_context not in ("forkserver", "spawn"):
        raise BatchError(f"mp_context must be 'forkserver' or 'spawn', got {mp_context!r}")
    if ray_address is not None:
        _import_ray()
        if not ray_num_cpus > 0:
            raise BatchError(f"--ray-num-cpus must be positive, got {ray_num_cpus}")
        if ray_max_retries < 0:
            raise BatchError(f"--ray-max-retries must be >= 0, got {ray_max_retries}")
    outdir.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(_staging_root(outdir), ignore_errors=True)  # leftovers of a killed run
    names = [os.fspath(j.input) for j in jobs]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise BatchError(f"input given twice: {dup}")
    tasks = [_Task(j, outdir, _job_key(j), _fingerprint(j), plan_fn) for j in jobs]
    index = {id(t): i for i, t in enumerate(tasks)}
    results: list[InputSummary | None] = [None] * len(tasks)
    counts = {"done": 0, "failures": 0, "skipped": 0, "ran": 0}
    t_run = time.perf_counter()

    def record(i: int, s: InputSummary) -> None:
        results[i] = s
        counts["done"] += 1
        counts["failures"] += s.exit_code != 0
        counts["skipped"] += s.resumed
        counts["ran"] += not s.resumed
        if progress is not None:
            remaining = len(tasks) - counts["done"]
            elapsed = time.perf_counter() - t_run
            eta = elapsed / counts["ran"] * remaining if counts["ran"] else None
            progress(Progress(counts["done"], len(tasks), counts["failures"], counts["skipped"],
                              time.perf_counter() - t0, eta, s))

    interrupted = False
    gen: Iterator[InputSummary] | None = None
    try:
        todo = []
        for i, t in enumerate(tasks):
            prev = None if force else _completed(t)
            if prev is None:
                todo.append(t)
            else:
                record(i, prev)
        t_run = time.perf_counter()
        if todo:
            gen = (_iter_ray(todo, ray_address, ray_num_cpus, ray_max_retries) if ray_address
                   else _iter_local(todo, min(workers, len(todo)), mp_context))
            by_input = {os.fspath(t.job.input): index[id(t)] for t in todo}
            for s in gen:
                record(by_input[s.input], s)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if gen is not None:
            gen.close()  # stops workers when leaving early (interrupt or error)
        shutil.rmtree(_staging_root(outdir), ignore_errors=True)
    summaries = tuple(s if s is not None else InputSummary(os.fspath(t.job.input), STATUS_INTERRUPTED,
                                                          EXIT_INTERRUPTED)
                      for s, t in zip(results, tasks))
    paths = write_summary(outdir, summaries)
    return BatchResult(summaries, interrupted, time.perf_counter() - t0, paths)


# ---------------------------------------------------------------------- the real plan function

def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def plan_with_pipeline(input_path: Path, outdir: Path, options: Mapping[str, Any]) -> PlanReport:
    """The default plan function: ``pipeline.runner.run_plan(input_path, outdir=outdir, **options)``.

    ``options`` holds ``config`` and the other keyword arguments of ``run_plan`` (start, goal,
    rerun, png, connect). A run that cannot start (RunError: NO_POSE, NO_GOAL, ...) or an input
    the readers reject (PipelineError, HexgridError) is a result with its failure code, as for
    ``hexpath plan``; anything else (e.g. an OSError) propagates and is recorded as ``error``.
    """
    from hexgrid.errors import HexgridError
    from pipeline.errors import PipelineError
    from pipeline.runner import RunError, exit_status, run_plan
    from planner.results import Status

    try:
        outcome = run_plan(input_path, outdir=outdir, force=True, **options)
    except RunError as e:
        return PlanReport(e.code.value, exit_status(e.code), str(e))
    except PipelineError as e:
        from pipeline.errors import NoMapData  # the ingestion stage's error (as in tools.cli)

        code = Status.NO_MAP if isinstance(e, NoMapData) else Status.INVALID_INPUT
        return PlanReport(code.value, e.exit_code, str(e))
    except HexgridError as e:
        return PlanReport(Status.INVALID_INPUT.value, 2, str(e))
    result = outcome.result
    cert = result.certificate
    timing = outcome.timing
    plan_s = sum(timing.get(k, 0.0) for k in ("search", "smooth")) if timing else None
    return PlanReport(
        status=result.status.value, exit_code=outcome.exit_status, message=result.message or "",
        plan_time_s=_finite(plan_s),
        path_length_m=_finite(cert.length) if cert is not None else None,
        max_abs_kappa=_finite(cert.max_abs_kappa) if cert is not None else None)
