"""Reading a log: scans/s into ranges arrays, and steps/s (laser + IR + poses) for replay.

    python bench/bench_logio.py [--scans 10000]

Records a log of about --scans scans (the smoke scenario's trials repeated) into a temporary
file, then streams it with `open_log(...).scans()` and `.steps()`.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from pafart_tools.logio import open_log
from pafart_tools.record import record
from pafart_tools.scenarios import builtin_scenarios
from pafart_tools.sim import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=10_000)
    args = parser.parse_args()
    smoke = load_scenario(builtin_scenarios()["smoke"])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.mcap"
        per_trial = record(dataclasses.replace(smoke, trials=smoke.trials[:1]), path).scans
        repeats = max(1, round(args.scans / per_trial))
        n = record(dataclasses.replace(smoke, trials=(smoke.trials[0],) * repeats), path).scans
        size = path.stat().st_size / 1e6
        print(f"# {platform.machine()}, Python {platform.python_version()}; log of {n} scans, "
              f"{size:.1f} MB; best of 3")
        print(f"{'read':<34} {'seconds':>8} {'scans/s':>9}")
        cases = (("scans() -> ranges arrays", _scans), ("steps() -> laser+ir+poses", _steps))
        for label, fn in cases:
            best = float("inf")
            for _ in range(3):
                start = time.perf_counter()
                count = fn(path)
                best = min(best, time.perf_counter() - start)
            assert count == n
            print(f"{label:<34} {best:>8.3f} {n / best:>9.0f}")


def _scans(path: Path) -> int:
    with open_log(path) as log:
        ranges = [scan.ranges_m for scan in log.scans()]
    return len(np.asarray(ranges))


def _steps(path: Path) -> int:
    with open_log(path) as log:
        return sum(1 for _ in log.steps())


if __name__ == "__main__":
    main()
