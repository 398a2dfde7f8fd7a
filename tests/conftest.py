"""Shared fixtures: built-in scenarios and logs recorded once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from pafart_tools.record import record
from pafart_tools.scenarios import builtin_scenarios

SCENARIOS = builtin_scenarios()
PAPER = [name for name in SCENARIOS if name.startswith("exp") and not name.endswith("-goal")]
GOAL = [name for name in SCENARIOS if name.startswith("exp") and name.endswith("-goal")]


@pytest.fixture(scope="session")
def smoke_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "smoke.mcap"
    record(SCENARIOS["smoke"], path)
    return path
