"""Shared fixtures: built-in scenarios and logs recorded once per test session."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from pafart_tools.record import record
from pafart_tools.scenarios import builtin_scenarios

SCENARIOS = builtin_scenarios()
PAPER = [name for name in SCENARIOS if name.startswith("exp") and not name.endswith("-goal")]
GOAL = [name for name in SCENARIOS if name.startswith("exp") and name.endswith("-goal")]

# A 4 m world with one box and a one-waypoint trial: the smallest scenario a test can record.
TINY_SCENARIO = """format = 1
name = "t"
[world]
bounds = [0.0, 0.0, 4.0, 4.0]
[[world.obstacles]]
id = "a"
rect = [1.0, 1.0, 2.0, 2.0]
[[trials]]
start = [0.5, 0.5, 0.0]
waypoints = [[3.0, 0.5]]
"""


@pytest.fixture(scope="session")
def smoke_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("logs") / "smoke.mcap"
    record(SCENARIOS["smoke"], path)
    return path


# The CLI as a separate process, as a user runs it (signals, FIFOs, first-run compiles).
PAFART = [sys.executable, "-c", "from cli.main import main; main()"]


def error_lines(stderr: str) -> list[str]:
    """stderr's lines, less blanks and the one-time "compiling numba kernels" notice."""
    return [ln for ln in stderr.splitlines() if ln.strip() and "compiling numba kernels" not in ln]


def one_error_line(result) -> str:
    """The single error line of a CliRunner result (no traceback anywhere)."""
    lines = error_lines(result.stderr)
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]
