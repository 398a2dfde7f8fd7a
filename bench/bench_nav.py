"""Navigation cost: one parti-game planning step (J_WC + choice) on partitions of growing size,
and the wall time of recording the paper's experiments in goal mode (POTF at every aim).

"step ms" reuses the partition's arrays (kept until the next split or merge); "+ arrays ms"
is J_WC with them built again, as after a split.

    python bench/bench_nav.py [--cells 100 300 1000]

The partition is the paper's 7.2 m x 7.0 m world, split at random down to the requested number
of cells, with a random outcome database (a third of the actions observed, some stuck).
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from pafart_tools.planning.partigame import PartiGame
from pafart_tools.record import record
from pafart_tools.scenarios import builtin_scenarios


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, nargs="+", default=[100, 300, 1000])
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"# {platform.machine()}, Python {platform.python_version()}; best of 5")
    print(f"{'cells':>6} {'actions':>8} {'step ms':>8} {'+ arrays ms':>11}")
    for target in args.cells:
        game = PartiGame((0.0, 0.0, 7.2, 7.0), (6.2, 6.0, 6.8, 6.6), min_cell_size=0.01)
        while len(game.partition) < target:
            cells = [c for c in game.partition.leaves() if c != game.goal_cell]
            game.partition.split(int(rng.choice(cells)))
        cells = sorted(game.partition.leaves())
        actions = 0
        for i in cells:
            for j in game.partition.neighbours(i):
                actions += 1
                if rng.random() < 0.33:
                    game.outcomes.add(i, j, j if rng.random() < 0.8 else i)
        start = cells[0]
        best = float("inf")
        for _ in range(5):
            t = time.perf_counter()
            J = game.values()
            game.choose(start, J)
            best = min(best, time.perf_counter() - t)
        rebuild = float("inf")  # after a split: the partition's arrays are built again
        for _ in range(5):
            game._graph_cache = None
            t = time.perf_counter()
            game.values()
            rebuild = min(rebuild, time.perf_counter() - t)
        print(f"{len(cells):>6} {actions:>8} {best * 1e3:>8.2f} {rebuild * 1e3:>11.2f}")
    print(f"\n{'goal-mode scenario':<32} {'trials':>6} {'reached':>7} {'seconds':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in builtin_scenarios().items():
            if not name.endswith("-goal"):
                continue
            start = time.perf_counter()
            summary = record(path, Path(tmp) / "log.mcap")
            seconds = time.perf_counter() - start
            reached = sum(bool(t["success"]) for t in summary.trials)
            print(f"{name:<32} {len(summary.trials):>6} {reached:>7} {seconds:>8.1f}")


if __name__ == "__main__":
    main()
