"""Result values of the planner stages: search, smoothing, certificate and the whole plan.

These are plain frozen values over numpy arrays; the pipeline writes them (JSON, MCAP, rerun, PNG)
and never needs anything else from the planner.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum, IntEnum

import numpy as np

from hexgrid import HexGrid


class Status(str, Enum):
    """Outcome of a planning call (design.md section 4); the value is what JSON and the CLI show."""

    OK = "ok"
    START_OUTSIDE_MAP = "START_OUTSIDE_MAP"
    GOAL_OUTSIDE_MAP = "GOAL_OUTSIDE_MAP"
    START_OCCUPIED = "START_OCCUPIED"
    GOAL_OCCUPIED = "GOAL_OCCUPIED"
    NO_VALID_PATH = "NO_VALID_PATH"
    TIMEOUT = "TIMEOUT"
    SMOOTHING_FAILED = "SMOOTHING_FAILED"
    INVALID_INPUT = "INVALID_INPUT"
    NO_MAP = "NO_MAP"
    NO_POSE = "NO_POSE"
    NO_GOAL = "NO_GOAL"


class TraceState(IntEnum):
    """Per-cell state of a search trace, the paper's Table I plus ``DEAD``."""

    FREE = 0  # light grey
    OCCUPIED = 1  # dark grey
    START = 2  # red
    TARGET = 3  # blue
    OPEN = 4  # green
    CLOSED = 5  # pink
    DEAD = 6  # yellow: expanded, no admissible successor


#: RGB colours of TraceState, as in the paper's Table I (dead = yellow, Fig. 6).
TRACE_COLOURS = np.array(
    [
        (200, 200, 200),
        (80, 80, 80),
        (220, 30, 30),
        (30, 60, 220),
        (60, 190, 60),
        (240, 150, 200),
        (240, 220, 40),
    ],
    dtype=np.uint8,
)


@dataclass(frozen=True)
class Pose:
    """A planar pose in the map frame; ``yaw`` (rad) may be absent."""

    x: float
    y: float
    yaw: float | None = None


@dataclass(frozen=True)
class Endpoint:
    """A resolved start or goal: the cell, the hex direction constraint (or None) and the pose."""

    cell: tuple[int, int]
    direction: int | None = None
    pose: Pose | None = None


@dataclass(frozen=True)
class GridPath:
    """A grid path c0..cN: ``cells`` (N+1, 2); ``directions`` (N,) of each step; ``turns`` (N-1,)
    in -2..3; ``primitive_ids`` (max(N-3, 0),) the paper's ID 1..9 of each 5-cell window (the
    window ending at cell i+4 is entry i)."""

    cells: np.ndarray
    directions: np.ndarray
    turns: np.ndarray
    primitive_ids: np.ndarray


@dataclass(frozen=True)
class SearchTrace:
    """What the search did, for review: ``cell_states`` (height, width) TraceState codes over the
    grid's stored region; ``arrows`` (M, 2, 2) int (parent cell, child cell) of expanded states."""

    cell_states: np.ndarray
    arrows: np.ndarray


@dataclass(frozen=True)
class SearchResult:
    status: Status
    message: str
    path: GridPath | None
    cost_total: float
    cost_cells: float
    cost_curvature: float
    expansions: int
    time_s: float
    heuristic: str
    model: str
    trace: SearchTrace | None = None


@dataclass(frozen=True)
class SmoothPath:
    """A G1 path of arcs and straight segments.

    ``arcs`` (K, 5): per piece (x0, y0, yaw0, kappa, length) with the start pose of the piece;
    samples ``s, x, y, yaw, kappa`` (M,) every <= sample_spacing metres along the path.
    """

    arcs: np.ndarray
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    kappa: np.ndarray

    @property
    def length(self) -> float:
        return float(self.arcs[:, 4].sum()) if len(self.arcs) else 0.0


@dataclass(frozen=True)
class Certificate:
    """Feasibility of a smooth path, computed independently of the smoother (design.md section 5)."""

    ok: bool
    max_abs_kappa: float
    kappa_limit: float
    min_margin_to_corridor: float
    min_clearance: float | None
    footprint_radius: float | None
    max_heading_jump: float
    start_position_error: float
    start_yaw_error: float | None
    end_in_goal_cell: bool
    goal_yaw_error: float | None
    length: float
    reasons: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        return {
            "ok": self.ok,
            "max_abs_kappa": self.max_abs_kappa,
            "kappa_limit": self.kappa_limit,
            "min_margin_to_corridor": self.min_margin_to_corridor,
            "min_clearance": self.min_clearance,
            "footprint_radius": self.footprint_radius,
            "max_heading_jump": self.max_heading_jump,
            "start_position_error": self.start_position_error,
            "start_yaw_error": self.start_yaw_error,
            "end_in_goal_cell": self.end_in_goal_cell,
            "goal_yaw_error": self.goal_yaw_error,
            "length": self.length,
            "reasons": list(self.reasons),
        }


@dataclass(frozen=True)
class PlanResult:
    """Search + smoothing + certificate for one start/goal on one grid."""

    status: Status
    message: str
    grid: HexGrid
    start: Endpoint | None
    goal: Endpoint | None
    search: SearchResult | None
    smooth: SmoothPath | None
    certificate: Certificate | None
    r_min: float
    timing: dict[str, float] = field(default_factory=dict)
    research_attempts: int = 0

    @property
    def ok(self) -> bool:
        return self.status is Status.OK
