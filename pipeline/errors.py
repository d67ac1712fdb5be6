"""Errors raised by the pipeline's output writers (each carries the data the CLI needs to explain it)."""

from __future__ import annotations

from pathlib import Path


class PipelineError(Exception):
    """Base of the pipeline's errors."""


class OutputExists(PipelineError, FileExistsError):
    """The output file exists and ``force`` was not given."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        super().__init__(f"output {self.path} exists (use --force to overwrite)")


class OutputIsInput(PipelineError, ValueError):
    """The output path names an input file; inputs are never written."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        super().__init__(f"output {self.path} is an input file; refusing to write it")


class UnsupportedInput(PipelineError, ValueError):
    """The input log cannot be copied into an output MCAP (format or message encoding)."""

    def __init__(self, path: Path, reason: str) -> None:
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"cannot copy {self.path} into an MCAP: {reason}")
