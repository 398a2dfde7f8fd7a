"""`replay --plan-eval`: what path would the learned map give? Parti-game in predictive mode on
the map (FARs grown by the security border gap), checked against the true world."""

from __future__ import annotations

import math

import numpy as np

from .optimal import segment_is_free
from .partigame import BoxWorldMover, PartiGame, navigate

__all__ = ["evaluate_plan"]


def evaluate_plan(fars: np.ndarray, start, goal, bounds, gap: float,
                  obstacles: np.ndarray | None = None, min_cell_size: float = 0.1,
                  max_aims: int = 3000, stop_distance: float = 0.05
                  ) -> dict[str, float | bool]:
    """plan_length, plan_success and (with ``obstacles``) plan_collision_free.

    The virtual robot is a point among the map's boxes grown by ``gap`` (an SBG of 100 % of the
    robot radius: the paper's Experiment 1); collision-freedom is judged for the disc robot of
    radius ``gap`` among the true obstacles.
    """
    grown = np.asarray(fars, dtype=np.float64).reshape(-1, 4) + np.array([-gap, -gap, gap, gap])
    x0, y0, x1, y1 = bounds
    game = PartiGame(tuple(bounds), tuple(goal), min_cell_size=min_cell_size)
    # the virtual robot stops short of the grown FARs, as the real one stops short of objects
    mover = BoxWorldMover(grown, (x0 + gap, y0 + gap, x1 - gap, y1 - gap), 1e-6,
                          stop_distance=stop_distance, ignore_touching=True)
    result = navigate(game, (float(start[0]), float(start[1])), mover, max_aims=max_aims,
                      real=False)
    out: dict[str, float | bool] = {"plan_success": result.success,
                                    "plan_length": mover.travelled if result.success
                                    else math.nan}
    if obstacles is not None:
        true = np.asarray(obstacles, dtype=np.float64).reshape(-1, 4) + \
            np.array([-gap, -gap, gap, gap])
        free = (x0 + gap, y0 + gap, x1 - gap, y1 - gap)
        out["plan_collision_free"] = result.success and all(
            segment_is_free(a, b, true, free) for a, b in zip(result.path, result.path[1:],
                                                               strict=False))
    return out
