"""Fixtures for the output writers: hand-made plans (see handmade.py)."""

from __future__ import annotations

import pytest

from tests.pipeline.handmade import make_failed_plan, make_plan


@pytest.fixture
def plan():
    return make_plan()


@pytest.fixture
def failed_plan():
    return make_failed_plan()
