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
from .search import search

__all__ = [
    "PRIMITIVES",
    "Certificate",
    "Endpoint",
    "GridPath",
    "MotionModel",
    "PlanResult",
    "Pose",
    "SearchResult",
    "SearchTrace",
    "SmoothPath",
    "Status",
    "TraceState",
    "c3_model",
    "cost_table",
    "format_primitive_table",
    "search",
    "unconstrained_model",
]
