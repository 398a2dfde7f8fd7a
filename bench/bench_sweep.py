"""Sweep throughput on Dask: 16 runs (a log × pafartna and fartna × 8 max_far_size values) with
1 and 2 local worker processes, against the same replays run bare in this process: speedup,
the cluster's start-up, the overhead per run (each worker's first load of the compiled kernels
included) and runs per hour per core.

    python bench/bench_sweep.py [--scenario smoke] [--workers 1 2]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

from dask.distributed import Client, LocalCluster

from pafart_tools.record import record
from pafart_tools.replay import replay
from pafart_tools.sweep import plan_sweep, sweep

VALUES = ["0.2", "0.25", "0.3", "0.35", "0.4", "0.5", "0.6", "0.8"]
MODELS = ["pafartna", "fartna"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="smoke")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    print(f"# {platform.machine()}, Python {platform.python_version()}, {os.cpu_count()} CPUs; "
          f"log: {args.scenario}; {len(MODELS)} models × {len(VALUES)} max_far_size values")
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "log.mcap"
        record(args.scenario, log)
        runs = plan_sweep([log], MODELS, {"max_far_size": VALUES})
        replay(log, Path(tmp) / "warm")  # numba's cache, as a worker's first task finds it
        start = time.perf_counter()
        for k, run in enumerate(runs):
            replay(log, Path(tmp) / f"bare{k}", model=run.model, settings=run.settings)
        bare = time.perf_counter() - start
        header = f"{'workers':>7} {'runs':>5} {'start s':>7} {'wall s':>7} {'speedup':>8} " \
                 f"{'overhead s/run':>15} {'runs/h/core':>12}"
        print(header)
        print("-" * len(header))
        print(f"{'bare':>7} {len(runs):>5} {0.0:>7.2f} {bare:>7.2f} {1.0:>8.2f} {0.0:>15.2f} "
              f"{len(runs) / bare * 3600:>12.0f}")
        for n in args.workers:
            start = time.perf_counter()
            with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                              dashboard_address=":0") as cluster, Client(cluster) as client:
                started = time.perf_counter() - start
                start = time.perf_counter()
                table = sweep([log], MODELS, Path(tmp) / f"sweep{n}", {"max_far_size": VALUES},
                              client=client)
                wall = time.perf_counter() - start
            assert (table.status == "ok").all()
            overhead = (wall * n - bare) / len(runs)  # each worker's first kernel load included
            print(f"{n:>7} {len(runs):>5} {started:>7.2f} {wall:>7.2f} {bare / wall:>8.2f} "
                  f"{overhead:>15.2f} {len(runs) / wall / n * 3600:>12.0f}")


if __name__ == "__main__":
    main()
