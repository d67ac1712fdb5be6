"""Atomic output files: write beside the target under a unique temporary name, rename on success.

Every hexpath writer goes through :func:`atomic_output`, so an interrupted or failed run never
leaves a half-written output, concurrent runs never collide on a temporary name, an existing output
is only replaced with ``force=True``, and an input file is never opened for writing.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from .errors import OutputExists, OutputIsInput

__all__ = ["atomic_output", "atomic_path", "temporary_name"]


def temporary_name(target: Path) -> Path:
    """A temporary path in ``target``'s directory, unique per process and call.

    The name starts with ``.`` and ends with ``.tmp`` so that directory listings and globbing for
    outputs skip it; pid + random suffix keep concurrent runs (and threads) apart.
    """
    return target.with_name(f".{target.name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.tmp")


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (b.exists() and a.exists() and os.path.samefile(a, b))
    except OSError:
        return False


@contextmanager
def atomic_path(
    path: str | os.PathLike[str],
    *,
    force: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> Iterator[Path]:
    """A temporary path beside ``path`` for writers that open the file themselves (rerun's file
    sink); on normal exit the file is fsynced and renamed to ``path``, on any exception (including
    KeyboardInterrupt) it is removed. Same checks and errors as :func:`atomic_output`.
    """
    target = Path(path)
    for inp in inputs:
        if _same_file(target, Path(inp)):
            raise OutputIsInput(target)
    if target.exists() and not force:
        raise OutputExists(target)
    tmp = temporary_name(target)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        _publish(tmp, target, force)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(target.parent)


@contextmanager
def atomic_output(
    path: str | os.PathLike[str],
    *,
    force: bool = False,
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> Iterator[IO[bytes]]:
    """Open a binary stream whose content becomes ``path`` only if the block completes.

    The stream writes to :func:`temporary_name` beside ``path``; on normal exit it is flushed,
    fsynced and renamed over ``path`` (atomic on POSIX within a filesystem), and the directory is
    fsynced. On any exception, including KeyboardInterrupt, the temporary file is removed and the
    exception propagates; ``path`` is untouched.

    Raises:
        OutputExists: ``path`` exists and ``force`` is False (checked before writing and again,
            atomically, when publishing, so a concurrent run that finished first is not clobbered).
        OutputIsInput: ``path`` is one of ``inputs`` (the same file), whatever ``force`` says.
    """
    with atomic_path(path, force=force, inputs=inputs) as tmp:
        # "xb": never reuse (or follow) an existing file under the temporary name.
        with open(tmp, "xb") as stream:
            yield stream
            stream.flush()


def _publish(tmp: Path, target: Path, force: bool) -> None:
    """Move ``tmp`` to ``target``; without ``force`` a hard link makes "create only if absent"
    atomic, so a concurrent run that finished first is never clobbered."""
    if force:
        os.replace(tmp, target)
        return
    try:
        os.link(tmp, target)
    except FileExistsError:
        raise OutputExists(target) from None
    except OSError:
        # Filesystems without hard links: check, then rename (a small race, documented).
        if target.exists():
            raise OutputExists(target) from None
        os.replace(tmp, target)
        return
    tmp.unlink()


def _fsync_dir(directory: Path) -> None:
    """Persist the rename itself (best effort: some filesystems refuse directory fsync)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class Aborted(Exception):
    """Thrown into an entered atomic_path / atomic_output context to make it discard its temp file."""


def discard(ctx) -> None:
    """Exit an entered atomic context (or an ExitStack holding one) so that nothing is published."""
    try:
        ctx.__exit__(Aborted, Aborted(), None)
    except Aborted:
        pass


class CloseOrAbort:
    """Mixin for writers with ``close()`` and ``abort()``: ``with`` closes on success, aborts on error."""

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
