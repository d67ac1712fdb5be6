"""Plan JSON: the documented keys, values from the plan, nulls on failure, byte-identical output."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.errors import OutputExists
from pipeline.plan_json import PLAN_SCHEMA, format_plan_json, plan_to_dict, write_plan_json
from tests.pipeline.handmade import CELLS, CONFIG, TURNS, make_failed_plan, make_plan

@pytest.fixture
def plan():
    return make_plan()


@pytest.fixture
def failed_plan():
    return make_failed_plan()


KEYS = [
    "schema", "status", "message", "input", "grid", "start", "goal", "grid_path", "turns", "cost",
    "search", "smooth_path", "certificate", "timing", "config",
]


def test_keys_and_values(plan):
    d = plan_to_dict(plan, config=CONFIG, input_info={"path": "log.mcap", "sha256": "ab"})
    assert list(d) == KEYS
    assert d["schema"] == PLAN_SCHEMA and d["status"] == "ok"
    assert d["grid"] == {"r_c": 0.5, "origin": [1.0, 2.0], "rotation": 0.0, "model": "c3"}
    assert d["start"] == {"pose": {"x": 3.0, "y": pytest.approx(2 + 3**0.5), "yaw": 0.0},
                          "cell": [1, 2], "direction": 0}
    assert d["goal"]["pose"]["yaw"] is None and d["goal"]["direction"] is None
    assert d["grid_path"] == CELLS.tolist() and d["turns"] == TURNS.tolist()
    assert d["cost"] == {"total": 6.5, "cells": 6.0, "curvature": 0.5}
    assert d["search"] == {"expansions": 42, "time_s": 0.0012, "heuristic": "obstacle_aware"}
    assert set(d["smooth_path"]) == {"s", "x", "y", "yaw", "kappa"}
    np.testing.assert_array_equal(d["smooth_path"]["kappa"], plan.smooth.kappa)
    assert d["certificate"]["ok"] is True and d["certificate"]["reasons"] == []
    assert list(d["timing"]) == ["grid", "search", "smooth"]  # sorted
    assert d["config"]["vehicle"] == {"footprint_radius": 0.3, "r_min": 1.5}
    assert d["input"] == {"path": "log.mcap", "sha256": "ab"}


def test_failure_has_same_keys_with_nulls(failed_plan):
    d = plan_to_dict(failed_plan, config=CONFIG)
    assert list(d) == KEYS
    assert d["status"] == "NO_VALID_PATH"
    assert d["grid_path"] is None and d["turns"] is None and d["smooth_path"] is None
    assert d["certificate"] is None and d["input"] is None
    assert d["cost"] == {"total": None, "cells": None, "curvature": None}  # inf is not JSON
    assert d["search"]["expansions"] == 17


def test_text_is_strict_json_and_round_trips(plan, failed_plan):
    for p in (plan, failed_plan):
        d = plan_to_dict(p, config=CONFIG)
        text = format_plan_json(d)
        assert json.loads(text) == d
        assert "NaN" not in text and "Infinity" not in text and text.endswith("}\n")


def test_identical_input_gives_identical_bytes(tmp_path):
    shuffled = {"planner": CONFIG["planner"], "grid": CONFIG["grid"], "vehicle": CONFIG["vehicle"]}
    write_plan_json(tmp_path / "a.json", make_plan(), config=CONFIG)
    write_plan_json(tmp_path / "b.json", make_plan(), config=shuffled)
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()


def test_negative_zero_and_numpy_scalars_are_normalised(plan):
    cfg = {"a": np.float32(-0.0), "b": np.int64(3), "c": (1, 2), "d": np.bool_(True)}
    d = plan_to_dict(plan, config=cfg)
    assert format_plan_json(d).count('"a": 0.0') == 1
    assert d["config"] == {"a": 0.0, "b": 3, "c": [1, 2], "d": True}


def test_write_refuses_existing_without_force(tmp_path, plan):
    p = tmp_path / "plan.json"
    p.write_text("old")
    with pytest.raises(OutputExists):
        write_plan_json(p, plan, config=CONFIG)
    assert p.read_text() == "old"
    write_plan_json(p, plan, config=CONFIG, force=True)
    assert json.loads(p.read_text())["status"] == "ok"


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1, max_size=30))
def test_smooth_path_floats_round_trip_exactly(values):
    import dataclasses

    plan = make_plan()
    a = np.array(values)
    smooth = dataclasses.replace(plan.smooth, s=a, x=a, y=a, yaw=a, kappa=a)
    doc = plan_to_dict(dataclasses.replace(plan, smooth=smooth), config=CONFIG)
    text = format_plan_json(doc)
    back = json.loads(text)["smooth_path"]["kappa"]
    for v, b in zip(values, back):
        if np.isfinite(v):
            assert b == v and not (b == 0 and str(b).startswith("-"))
        else:
            assert b is None
    assert text == format_plan_json(plan_to_dict(dataclasses.replace(plan, smooth=smooth), config=CONFIG))
