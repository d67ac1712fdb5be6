"""Fuzzing the MCAP reader path: random byte flips, truncations, insertions and huge length fields in
a small valid MCAP (written by RosMcapWriter); reading and decoding every message raises only
PipelineError (CorruptLog, MessageFormatError, ...) and never allocates by a declared length."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings

pytest.importorskip("pipeline.sources", reason="ingestion (pipeline.sources) not merged yet")

from tools.fuzzing import mcap_inputs, run_one  # noqa: E402


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mcap_inputs())
def test_mutated_mcap_reads_or_raises_a_pipeline_error(data: bytes) -> None:
    run_one("mcap", data)
