"""planner: the curvature-constrained hex A* and the ribbon smoother of hexpath.

Search over lifted states (cell, heading, turn history) with the paper's 5-cell motion primitives
and cost tables, then a ribbon smoother that plans circular arcs inside the chosen cells and a
feasibility certificate computed independently. Pure functions; no file I/O.
"""

from .motion_model import MotionModel, c3_model, unconstrained_model
from .primitives import PRIMITIVES, cost_table, format_primitive_table
from .results import (
    Certificate,
    Endpoint,
    GridPath,
    PlanResult,
    Pose,
    SearchResult,
    SearchTrace,
    SmoothPath,
    Status,
    TraceState,
)
from .certificate import certify
from .planning import plan
from .primitive_costs import compute_primitive_costs, format_comparison_table
from .ribbon import Corridor, RibbonError, build_corridor
from .search import search
from .smoothing import SmoothResult, smooth

__all__ = [
    "Certificate",
    "Corridor",
    "Endpoint",
    "GridPath",
    "MotionModel",
    "PRIMITIVES",
    "PlanResult",
    "Pose",
    "RibbonError",
    "SearchResult",
    "SearchTrace",
    "SmoothPath",
    "SmoothResult",
    "Status",
    "TraceState",
    "build_corridor",
    "c3_model",
    "certify",
    "compute_primitive_costs",
    "cost_table",
    "format_comparison_table",
    "format_primitive_table",
    "plan",
    "search",
    "smooth",
    "unconstrained_model",
]
