"""Planner invariants under random instances, and absurd parameters rejected before any work.

Every planner.plan result is a failure code with a one-line message, or OK with an ok certificate
that also passes independent checks (tools.stress_planner.check_result). The long run is
``python -m tools.stress_planner --instances 1000`` (docs/robustness.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hexgrid import CellState, HexGrid, InvalidRegion, Layout, Obstacles, region_for
from planner import Pose, Status, plan
from tools.stress_planner import check_result, random_instance


@pytest.mark.parametrize("seed", range(4))
def test_random_instances_give_a_certified_path_or_a_failure_code(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    for _ in range(10):
        inst = random_instance(rng, max_side=12)
        before = inst.grid.states.tobytes()
        result = plan(inst.grid, inst.start, inst.goal, r_min=inst.r_min, timeout_s=5.0)
        assert check_result(inst, result, before) == []


def _grid(h: int = 6, w: int = 8) -> HexGrid:
    return HexGrid(Layout(1.0), 0, 0, np.zeros((h, w), np.uint8))


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"r_min": 0.0}, "r_min must be a positive number"),
        ({"r_min": -3.0}, "r_min must be a positive number"),
        ({"r_min": math.nan}, "r_min must be a positive number"),
        ({"r_min": math.inf}, "r_min must be a positive number"),
        ({"r_min": True}, "r_min must be a positive number"),
        ({"r_min": 3.0, "start_yaw": math.nan}, "start_yaw must be finite"),
        ({"r_min": 3.0, "sample_spacing": 0.0}, "sample_spacing must be positive"),
        ({"r_min": 3.0, "max_research": -1}, "max_research"),
        ({"r_min": 3.0, "heuristic": "psychic"}, "unknown heuristic"),
    ],
)
def test_absurd_parameters_are_invalid_input_before_any_search(kwargs, words: str) -> None:
    result = plan(_grid(), (0, 0), (5, 3), **kwargs)
    assert result.status is Status.INVALID_INPUT
    assert words in result.message and "\n" not in result.message
    assert result.search is None or result.search.expansions == 0


@pytest.mark.parametrize(
    "start, goal",
    [
        (Pose(math.nan, 0.0, None), Pose(5.0, 3.0, None)),
        (Pose(0.0, 0.0, None), Pose(5.0, math.inf, None)),
        (Pose(0.0, 0.0, math.nan), Pose(5.0, 3.0, None)),  # was a nonsense direction index, not "yaw"
        ("here", (5, 3)),
        ((0.5, 0), (5, 3)),
    ],
)
def test_non_finite_or_malformed_poses_are_invalid_input(start, goal) -> None:
    result = plan(_grid(), start, goal, r_min=3.0)
    assert result.status is Status.INVALID_INPUT, result.message
    assert "\n" not in result.message and "direction index" not in result.message


def test_endpoints_outside_or_occupied_are_failure_codes_not_errors() -> None:
    g = _grid()
    states = g.states.copy()
    states[0, 0] = CellState.OCCUPIED
    g2 = g.with_states(states)
    assert plan(g, (-50, 0), (5, 3), r_min=3.0).status is Status.START_OUTSIDE_MAP
    assert plan(g, (0, 1), (500, 3), r_min=3.0).status is Status.GOAL_OUTSIDE_MAP
    assert plan(g2, (0, 0), (5, 3), r_min=3.0).status is Status.START_OCCUPIED
    assert plan(g2, (5, 3), (0, 0), r_min=3.0).status is Status.GOAL_OCCUPIED


def test_a_grid_that_would_exceed_memory_is_refused_before_allocating() -> None:
    with pytest.raises(InvalidRegion) as info:
        region_for(Obstacles.from_points(np.array([[0.0, 0.0], [1e4, 1e4]])), Layout(1e-4))
    assert info.value.cells is not None and info.value.cells > 10**9
