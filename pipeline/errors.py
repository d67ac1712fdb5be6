"""Errors raised by pipeline's readers and map builders; each carries the data that explains it.

Every error is a :class:`PipelineError` with an ``exit_code`` (the CLI's exit status class:
2 = unusable input) and a one-line ``str()`` that the CLI prints as is.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

#: Exit status for unusable input or arguments (design.md §6).
EXIT_INPUT = 2


class PipelineError(Exception):
    """Base class of pipeline errors; ``exit_code`` is the CLI exit status for it."""

    exit_code: int = EXIT_INPUT


class InputNotFound(PipelineError):
    """The input path does not exist (or a file a map yaml names is missing)."""

    def __init__(self, path: str | Path, what: str = "input") -> None:
        self.path = Path(path)
        self.what = what
        super().__init__(f"{what} not found: {self.path}")


class UnsupportedInput(PipelineError):
    """The input exists but is of a kind hexpath does not read."""

    def __init__(self, path: str | Path, detail: str) -> None:
        self.path = Path(path)
        self.detail = detail
        super().__init__(f"unsupported input {self.path}: {detail}")


class CorruptLog(PipelineError):
    """A log file cannot be read: truncated, corrupted, wrong schema, or a reader failure."""

    def __init__(self, path: str | Path, detail: str) -> None:
        self.path = Path(path)
        self.detail = " ".join(str(detail).split()) or "unreadable"
        super().__init__(f"cannot read log {self.path}: {self.detail}")


def _format_topics(available: Sequence[tuple[str, str]]) -> str:
    if not available:
        return "the log has no topics"
    return "available topics: " + ", ".join(f"{t} ({ty})" for t, ty in available)


class TopicNotFound(PipelineError):
    """No topic matches the request (a name, or a message kind when ``requested`` is None)."""

    def __init__(self, requested: str, available: Sequence[tuple[str, str]], kind: str | None = None) -> None:
        self.requested = requested
        self.kind = kind
        self.available = [(str(t), str(ty)) for t, ty in available]
        what = f"topic {requested!r}" if requested else f"no topic of type {kind}"
        if requested and kind:
            what = f"topic {requested!r} of type {kind}"
        super().__init__(f"{what} not found; {_format_topics(self.available)}")


class AmbiguousTopic(PipelineError):
    """Several topics have the wanted message kind and none was named."""

    def __init__(self, kind: str, candidates: Sequence[tuple[str, str]]) -> None:
        self.kind = kind
        self.candidates = [(str(t), str(ty)) for t, ty in candidates]
        names = ", ".join(f"{t} ({ty})" for t, ty in self.candidates)
        super().__init__(f"several topics of type {kind}: {names}; name one")


class TransformNotFound(PipelineError):
    """No transform from ``source`` to ``target`` at ``time_ns`` (unknown or disconnected frame,
    or a time outside the buffered range beyond the tolerance)."""

    def __init__(self, target: str, source: str, time_ns: int | None, detail: str) -> None:
        self.target = target
        self.source = source
        self.time_ns = time_ns
        self.detail = detail
        at = "" if time_ns is None else f" at t={time_ns / 1e9:.9f} s"
        super().__init__(f"no transform {source!r} -> {target!r}{at}: {detail}")


class EmptyCloud(PipelineError):
    """A point cloud (file, message or accumulated map) has no usable (finite) points."""

    def __init__(self, source: str, detail: str = "no finite points") -> None:
        self.source = source
        self.detail = detail
        super().__init__(f"empty point cloud from {source}: {detail}")


class NoFreeCell(PipelineError):
    """A map has no free cell, so nothing can be planned on it."""

    def __init__(self, source: str, shape: tuple[int, int]) -> None:
        self.source = source
        self.shape = shape
        super().__init__(f"map {source} ({shape[1]}x{shape[0]} cells) has no free cell")


class MapFormatError(PipelineError):
    """A map file (map_server yaml/image, .hexmap, OccupancyGrid message) is malformed."""

    def __init__(self, path: str | Path, detail: str) -> None:
        self.path = str(path)
        self.detail = " ".join(str(detail).split())
        super().__init__(f"bad map {self.path}: {self.detail}")


class MessageFormatError(PipelineError):
    """A message's content is inconsistent (e.g. PointCloud2 data length vs its declared size)."""

    def __init__(self, msgtype: str, detail: str) -> None:
        self.msgtype = msgtype
        self.detail = detail
        super().__init__(f"bad {msgtype} message: {detail}")


class NoMapData(PipelineError):
    """A log holds no message a map can be built from (no clouds, scans or occupancy grids)."""

    def __init__(self, path: str | Path, available: Sequence[tuple[str, str]]) -> None:
        self.path = Path(path)
        self.available = [(str(t), str(ty)) for t, ty in available]
        super().__init__(
            f"log {self.path} has no PointCloud2, LaserScan or OccupancyGrid topic; {_format_topics(self.available)}"
        )


# --- output writers (pipeline.atomic, mcap_output, rerun_output, plan_json, render) -------------


class OutputExists(PipelineError, FileExistsError):
    """The output file exists and ``force`` was not given."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        super().__init__(f"output {self.path} exists (use --force to overwrite)")


class OutputIsInput(PipelineError, ValueError):
    """The output path names an input file; inputs are never written."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        super().__init__(f"output {self.path} is an input file; refusing to write it")
