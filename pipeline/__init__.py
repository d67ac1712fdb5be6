"""pipeline: hexpath's I/O edge: read logs and maps, build the obstacle map, write MCAP, rerun, JSON and PNG."""

__all__: list[str] = []
