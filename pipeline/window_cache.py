"""On-disk cache of derived window tables (planner.windows) for ratios not shipped with the package.

One small JSON file per (rho, n, derivation version) under ``$XDG_CACHE_HOME/hexpath/windows``
(default ``~/.cache/hexpath/windows``), written atomically (temporary file + rename), so
concurrent runs never see a half-written table. A file that cannot be parsed or does not match
its key is ignored and re-derived. Use :func:`cached_table` as ``table_source`` of
planner.derived_model.auto_model.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from planner.derived_model import derive_rule
from planner.windows import DERIVATION_VERSION, WindowTable


def cache_dir() -> Path:
    """``$XDG_CACHE_HOME/hexpath/windows`` or ``~/.cache/hexpath/windows``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "hexpath" / "windows"


def _path(directory: Path, rho: float, n: int | None) -> Path:
    return directory / f"rho{rho!r}_n{'auto' if n is None else n}_v{DERIVATION_VERSION}.json"


def _encode(table: WindowTable) -> str:
    return json.dumps(
        {
            "rho": table.rho,
            "n": table.n,
            "version": table.version,
            "closed": table.closed,
            "windows": [[list(w), c] for w, c in table.windows.items()],
            "strict": [list(w) for w in sorted(table.strict)],
            "goal": table.goal,
            "start": table.start,
        }
    )


def _decode(text: str, rho: float) -> WindowTable | None:
    try:
        d = json.loads(text)
        if d["version"] != DERIVATION_VERSION or d["rho"] != rho:
            return None
        return WindowTable(
            float(d["rho"]),
            int(d["n"]),
            {tuple(int(t) for t in w): float(c) for w, c in d["windows"]},
            frozenset(tuple(int(t) for t in w) for w in d["strict"]),
            str(d["goal"]),
            start=str(d["start"]),
            closed=d["closed"],
        )
    except (ValueError, KeyError, TypeError):
        return None


def cached_table(rho: float, n: int | None = None, directory: Path | None = None) -> WindowTable:
    """The derived table for rho (and n, default automatic): from the cache, else derived now
    (planner.derived_model.derive_rule, seconds) and stored. Raises what derive_rule raises."""
    d = cache_dir() if directory is None else Path(directory)
    rho = float(rho)
    path = _path(d, rho, n)
    if path.is_file():
        table = _decode(path.read_text(encoding="utf-8"), rho)
        if table is not None:
            return table
    table = derive_rule(rho, n)
    d.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(_encode(table))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return table
