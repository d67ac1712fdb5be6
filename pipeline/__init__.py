"""pipeline: hexpath's I/O edge: read logs and maps, build the obstacle map, write MCAP, rerun, JSON and PNG.

:func:`run` plans on a log or map file from Python (a notebook) and returns the same
:class:`planner.PlanResult` the ``hexpath`` command writes; the configuration is
:class:`pipeline.config.Config`.
"""

from .runner import run

__all__: list[str] = ["run"]
