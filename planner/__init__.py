"""planner: the curvature-constrained hex A* and the ribbon smoother of hexpath.

Search over lifted states (cell, heading, turn history) with the paper's 5-cell motion primitives
and cost tables, then a ribbon smoother that plans circular arcs inside the chosen cells and a
feasibility certificate computed independently. Pure functions; no file I/O.
"""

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

__all__ = [
    "Certificate",
    "Endpoint",
    "GridPath",
    "PlanResult",
    "Pose",
    "SearchResult",
    "SearchTrace",
    "SmoothPath",
    "Status",
    "TraceState",
]
