"""`record`: run a scenario in the simulator and write its log."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from .logio import LogWriter
from .sim import Scenario, SimSummary, load_scenario
from .sim.simulator import simulate_batches
from .types import Event, Pose2D

__all__ = ["record", "scenario_metadata"]


def scenario_metadata(scenario: Scenario, seed: int) -> dict:
    """The ``pafart`` metadata record of a simulated log (docs/log-contract.md)."""
    return {
        "source": "sim",
        "scenario_name": scenario.name,
        "scenario_sha256": scenario.sha256,
        "description": scenario.description,
        "world_bounds": list(scenario.bounds),
        "robot_radius": scenario.robot.radius,
        "robot": asdict(scenario.robot),
        "laser": {**asdict(scenario.laser), "frame_id": "laser"},
        "ir": {**asdict(scenario.ir), "frame_id": "base_link"},
        "seed": seed,
        "navigation": asdict(scenario.navigation),
        "trials": [
            {"start": list(t.start), "goal": list(t.goal) if t.goal else None,
             "waypoints": [list(w) for w in t.waypoints] if t.waypoints else None,
             "time_limit": t.time_limit}
            for t in scenario.trials
        ],
    }


def record(
    scenario: Scenario | str | Path,
    output: str | Path,
    seed: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SimSummary:
    """Simulate ``scenario`` and write ``output`` atomically; return what happened.

    ``progress(trials_done, trials_total)`` is called after each trial.
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    seed = sc.seed if seed is None else seed
    summary = SimSummary()
    records = simulate_batches(sc, seed, summary)
    mount = Pose2D(*sc.laser.mount)
    with LogWriter(output, scenario_metadata(sc, seed), laser_mount=mount, engine="mcap") as log:
        log.write_static_tf()
        for item in records:
            log.write_record(item)
            if progress is not None and isinstance(item, Event) and item.kind == "trial_end":
                progress(item.data["trial"] + 1, len(sc.trials))
    return summary
