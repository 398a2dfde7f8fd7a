"""`demo`: the main job on the built-in default — record Experiment 2, replay it with every
model, and write the report."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .models import BUILTIN_MODELS
from .record import record
from .replay import replay
from .report import ReportResult, build_report
from .scenarios import builtin_scenarios

__all__ = ["DEMO_SCENARIO", "run_demo"]

DEMO_SCENARIO = "exp2-object-removed"


def run_demo(output: str | Path, progress: Callable[[int, int], None] | None = None,
             scenario: str = DEMO_SCENARIO) -> ReportResult:
    """Write ``log.mcap``, one bundle per model and ``report.html`` into ``output``.

    ``progress(done, total)`` counts the stages: the recording, one replay per model, the report.
    """
    say = progress or (lambda done, total: None)
    stages = len(BUILTIN_MODELS) + 2
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    log = output / f"{scenario}.mcap"
    say(0, stages)
    record(builtin_scenarios()[scenario], log)
    bundles = []
    for k, model in enumerate(BUILTIN_MODELS):
        say(k + 1, stages)
        bundles.append(replay(log, output / f"{scenario}-{model}", model=model).path)
    say(stages - 1, stages)
    return build_report(bundles, output / "report.html", output / "table.md")
