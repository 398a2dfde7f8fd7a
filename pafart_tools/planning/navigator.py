"""Goal mode's robot brain (Section VI, docs/navigation.md): the online map model, one
parti-game per goal region, POTF, forgetting and merging, behind a controller's interface.

The world it drives is not its business: it is told what the sensors saw (``observe``) and,
per trial, it yields the next aim and is sent back where the robot got to (``trial``, a
generator over ``partigame.step_loop``). The simulator drives it; a bridge to a real robot
could drive the same object.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from typing import Any, Protocol

import numpy as np

from ..models import MapModel, create_model
from ..types import Pose2D, Step
from .partigame import Aim, BoxWorldMover, Outcome, PartiGame, navigate, step_loop

__all__ = ["Controller", "NavigationParams", "Navigator"]

# on_plan(path, cells): POTF's predicted path before a real aim, and the partition's cells
# when they changed since the last call (else None).
PlanListener = Callable[[np.ndarray, np.ndarray | None], None]


class Controller(Protocol):
    """What the simulator drives in goal mode: a ``Navigator``, or any other brain."""

    def observe(self, step: Step) -> None:
        """The sensors' step just sampled (the odometry pose in it is what the robot believes)."""

    def trial(self, goal: tuple, start: tuple[float, float], expired: Callable[[], bool],
              on_plan: PlanListener) -> Generator[Aim, Outcome, dict[str, Any]]:
        """Yield aims toward ``goal``, be sent each outcome; return the trial's result (at
        least ``success`` and ``reason``; the simulator adds ``stuck_count`` if missing)."""


class NavigationParams(Protocol):
    """What the brain reads of a scenario's ``[navigation]`` table (sim.NavigationSpec)."""

    model: str
    sbg: float
    min_cell_size: float
    potf_max_runs: int
    unit_cost: bool
    max_aims: int
    initial_splits: int


class Navigator:
    """Parti-game with POTF on the map that ``model`` learns from the robot's own sensors,
    kept, with the outcome database of each goal region, from trial to trial."""

    def __init__(self, model: MapModel, bounds, params: NavigationParams, radius: float,
                 stop_distance: float) -> None:
        self.model = model
        self.bounds = tuple(float(v) for v in bounds)
        self.params = params
        self.radius, self.stop_distance = radius, stop_distance
        self.gap = params.sbg * radius  # the security border gap
        self.games: dict[tuple, PartiGame] = {}
        self._freed: list[tuple] = []  # regions the map gave up since the last plan
        self._cells_seen = -1

    @classmethod
    def for_scenario(cls, scenario) -> Navigator:
        """The brain a scenario's ``[navigation]`` table describes, with its laser mount."""
        model = create_model(scenario.navigation.model, scenario.bounds, {},
                             Pose2D(*scenario.laser.mount))
        return cls(model, scenario.bounds, scenario.navigation, scenario.robot.radius,
                   scenario.robot.stop_distance)

    def observe(self, step: Step) -> None:
        """Learn one step, seen from its odometry pose (what the robot believes)."""
        events = self.model.update(step, step.odom)
        self._freed += [region for e in events for region in getattr(e, "freed", ())]

    def trial(self, goal: tuple, start: tuple[float, float], expired: Callable[[], bool],
              on_plan: PlanListener) -> Generator[Aim, Outcome, dict[str, Any]]:
        """Navigate to ``goal`` from ``start``: yields each real aim, is sent its outcome;
        returns the trial's counts, success and reason."""
        p = self.params
        game = self.games.get(goal)
        if game is None:
            game = self.games[goal] = PartiGame(self.bounds, goal, p.min_cell_size,
                                                p.unit_cost, p.initial_splits)
        counts = {"real_aims": 0, "predictive_aims": 0, "splits": 0, "merges": 0,
                  "stuck_count": 0}

        def before_aim(x: float, y: float) -> str | None:
            if self._freed:
                counts["merges"] += self._simplify(game)
            path = self._potf(game, (x, y), counts)
            if path is None:  # POTF: the real robot moves only after a predictive arrival
                return "no predictive arrival"
            part = game.partition
            changed = part.version != self._cells_seen
            self._cells_seen = part.version
            on_plan(np.array(path),
                    np.array(list(part.leaves().values())) if changed else None)
            return None

        run = yield from step_loop(game, start, p.max_aims, True, before_aim, expired)
        counts["real_aims"] = run.aims
        counts["splits"] += run.splits
        counts["stuck_count"] = run.stuck
        return {**counts, "success": run.success, "timed_out": run.reason == "time limit",
                "reason": run.reason, "cells": len(game.partition)}

    def _grown_fars(self) -> np.ndarray:
        g = self.gap
        return self.model.rects() + np.array([-g, -g, g, g])

    def _potf(self, game: PartiGame, start: tuple[float, float],
              counts: dict[str, int]) -> list[tuple[float, float]] | None:
        """Predictive runs in the learned model until two in a row arrive through the same
        cells (at most ``potf_max_runs``); the last arriving path, or None."""
        x0, y0, x1, y1 = self.bounds
        g = self.gap
        inner = (x0 + g, y0 + g, x1 - g, y1 - g)
        part = game.partition
        previous, plan = None, None
        for _ in range(self.params.potf_max_runs):
            mover = BoxWorldMover(self._grown_fars(), inner, 1e-6, stop_distance=0.05,
                                  ignore_touching=True)
            run = navigate(game, start, mover, max_aims=500, real=False)
            counts["predictive_aims"] += run.aims
            counts["splits"] += run.splits
            cells = [part.locate(*q) for q in run.path]
            if run.success:
                plan = run.path
            if run.success and cells == previous:
                break
            previous = cells if run.success else None
        return plan

    def _simplify(self, game: PartiGame) -> int:
        """FARs were removed or shrunk since the last plan (at a trial start too): the world got
        simpler there. What parti-game learned about cells meeting those regions is void, and
        cells there merge (Section VI); returns the number of merges."""
        g = self.gap
        regions = [(x0 - g, y0 - g, x1 + g, y1 + g) for x0, y0, x1, y1 in self._freed]
        self._freed = []
        game.forget_regions(regions, self.radius + self.stop_distance)
        fars = self._grown_fars()

        def blocked(box) -> bool:
            return bool(((fars[:, 0] < box[2]) & (fars[:, 2] > box[0])
                         & (fars[:, 1] < box[3]) & (fars[:, 3] > box[1])).any())

        return len(game.merge_free(blocked, regions))
