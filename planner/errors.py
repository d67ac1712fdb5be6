"""Errors raised by planner for programming-level misuse; each names what was wrong.

User-level failures of a search (start outside the map, no path, timeout, ...) are never raised:
they come back as a :class:`planner.results.Status` in the result.
"""

from __future__ import annotations


class PlannerError(ValueError):
    """Base class of planner errors."""


class InvalidCostTable(PlannerError):
    """A curvature cost table is unknown or malformed; ``key`` names the offending entry (or None)."""

    def __init__(self, message: str, key: object = None) -> None:
        super().__init__(message)
        self.key = key


class InvalidMotionModel(PlannerError):
    """A motion model's tables are inconsistent (shapes, dtypes, state indices)."""
