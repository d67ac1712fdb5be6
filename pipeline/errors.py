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
