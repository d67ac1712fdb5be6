"""The plan JSON document (``schema: "hexpath.plan/1"``, design.md section 6).

:func:`plan_to_dict` turns a :class:`planner.results.PlanResult` into plain JSON values with the
documented keys; a failed plan has the same keys with nulls where there is nothing to report.
:func:`format_plan_json` serialises deterministically (fixed key order, shortest round-trip float
text, numeric lists on one line), so the same plan always gives the same bytes;
:func:`write_plan_json` writes it atomically.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from planner.results import Endpoint, PlanResult

from .atomic import atomic_output

__all__ = ["PLAN_SCHEMA", "format_plan_json", "plan_to_dict", "write_plan_json"]

PLAN_SCHEMA = "hexpath.plan/1"


def _num(v: Any) -> float | None:
    """A JSON-safe float: numpy scalars become Python floats, -0.0 becomes 0.0, NaN/inf null."""
    if v is None:
        return None
    f = float(v)
    if not math.isfinite(f):
        return None
    return f + 0.0  # -0.0 + 0.0 == 0.0: one spelling of zero


def _floats(a: np.ndarray) -> list[float | None]:
    return [_num(v) for v in np.asarray(a, dtype=np.float64).ravel()]


def _plain(value: Any) -> Any:
    """Config / timing / input values as plain JSON: mappings get sorted keys, tuples become lists."""
    if isinstance(value, Mapping):
        return {str(k): _plain(value[k]) for k in sorted(value, key=str)}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _num(value)
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return str(getattr(value, "value", value))  # enums (Status, ...) by value, else their text


def _endpoint(ep: Endpoint | None) -> dict | None:
    if ep is None:
        return None
    pose = None
    if ep.pose is not None:
        pose = {"x": _num(ep.pose.x), "y": _num(ep.pose.y), "yaw": _num(ep.pose.yaw)}
    return {
        "pose": pose,
        "cell": [int(ep.cell[0]), int(ep.cell[1])],
        "direction": None if ep.direction is None else int(ep.direction),
    }


def plan_to_dict(
    result: PlanResult,
    *,
    config: Mapping[str, Any],
    input_info: Mapping[str, Any] | None = None,
    timing: Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """The plan JSON document as a dict, keys in the documented order.

    ``config`` is the resolved configuration (stored sorted); ``input_info`` (e.g. path, format,
    sha256) is stored under ``input`` (null when absent); ``timing`` (seconds per stage) defaults
    to ``result.timing``. Arrays become lists of floats/ints; NaN and inf become null. Whatever a
    failed plan did produce (e.g. the grid path of a SMOOTHING_FAILED plan) is kept, for review;
    ``status`` alone says whether the plan succeeded.
    """
    layout = result.grid.layout
    search = result.search
    path = search.path if search is not None else None
    smooth = result.smooth
    has_path = path is not None
    return {
        "schema": PLAN_SCHEMA,
        "status": result.status.value,
        "message": result.message,
        "input": None if input_info is None else _plain(input_info),
        "grid": {
            "r_c": _num(layout.r_c),
            "origin": [_num(layout.origin[0]), _num(layout.origin[1])],
            "rotation": _num(layout.rotation),
            "model": None if search is None else search.model,
        },
        "start": _endpoint(result.start),
        "goal": _endpoint(result.goal),
        "grid_path": [[int(q), int(r)] for q, r in path.cells] if has_path else None,
        "turns": [int(t) for t in path.turns] if has_path else None,
        "cost": {
            "total": _num(search.cost_total) if has_path else None,
            "cells": _num(search.cost_cells) if has_path else None,
            "curvature": _num(search.cost_curvature) if has_path else None,
        },
        "search": None
        if search is None
        else {
            "expansions": int(search.expansions),
            "time_s": _num(search.time_s),
            "heuristic": search.heuristic,
        },
        "smooth_path": None
        if smooth is None
        else {k: _floats(getattr(smooth, k)) for k in ("s", "x", "y", "yaw", "kappa")},
        "certificate": None if result.certificate is None else _plain(result.certificate.as_dict()),
        "timing": _plain(dict(result.timing if timing is None else timing)),
        "config": _plain(config),
    }


def _is_scalar(v: Any) -> bool:
    return v is None or isinstance(v, (bool, int, float, str))


def _dump(value: Any, indent: int) -> str:
    """JSON text: objects indented two spaces per level, lists of scalars (and [q, r] pairs) on one
    line, so a 2000-sample path stays readable and diffable."""
    if isinstance(value, dict):
        if not value:
            return "{}"
        pad = "  " * (indent + 1)
        items = [f"{pad}{json.dumps(k)}: {_dump(v, indent + 1)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + "  " * indent + "}"
    if isinstance(value, list):
        if all(_is_scalar(v) for v in value) or all(
            isinstance(v, list) and all(_is_scalar(x) for x in v) for v in value
        ):
            return json.dumps(value, allow_nan=False, separators=(", ", ": "))
        pad = "  " * (indent + 1)
        return "[\n" + ",\n".join(pad + _dump(v, indent + 1) for v in value) + "\n" + "  " * indent + "]"
    return json.dumps(value, allow_nan=False)


def format_plan_json(document: Mapping[str, Any]) -> str:
    """Deterministic JSON text of a plan document (ends with a newline)."""
    return _dump(dict(document), 0) + "\n"


def write_plan_json(
    path: str | os.PathLike[str],
    result: PlanResult,
    *,
    config: Mapping[str, Any],
    input_info: Mapping[str, Any] | None = None,
    timing: Mapping[str, float] | None = None,
    force: bool = False,
) -> dict[str, Any]:
    """Write the plan JSON atomically to ``path``; returns the document.

    Raises:
        OutputExists: ``path`` exists and ``force`` is False.
    """
    doc = plan_to_dict(result, config=config, input_info=input_info, timing=timing)
    with atomic_output(path, force=force) as f:
        f.write(format_plan_json(doc).encode("utf-8"))
    return doc
