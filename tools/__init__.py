"""tools: the ``hexpath`` command line and project scripts (sample-log synthesis, benchmarks)."""
