"""Simulator + log writer throughput, and wall time of recording the paper scenarios.

    python bench/bench_record.py [--repeat 20]

Row "smoke xN": the smoke scenario's trials repeated N times (so fixed costs do not dominate),
simulated and written to a temporary MCAP. Rows "exp*": one `record` call each, as the CLI runs
it, after the first call has warmed the numba cache and imports.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import tempfile
import time
from pathlib import Path

from pafart_tools.record import record
from pafart_tools.scenarios import builtin_scenarios
from pafart_tools.sim import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    scenarios = builtin_scenarios()
    print(f"# {platform.machine()}, Python {platform.python_version()}; best of 3")
    print(f"{'scenario':<28} {'trials':>6} {'scans':>7} {'seconds':>8} {'scans/s':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mcap"
        smoke = load_scenario(scenarios["smoke"])
        repeated = dataclasses.replace(smoke, trials=(smoke.trials[0],) * args.repeat)
        rows = [(f"smoke x{args.repeat}", repeated)]
        rows += [(name, load_scenario(path)) for name, path in scenarios.items()
                 if name.startswith("exp") and not name.endswith("-goal")]  # goal mode: bench_nav
        record(smoke, out)  # warm-up: imports, numba cache, type store
        for name, sc in rows:
            best, scans = float("inf"), 0
            for _ in range(3):
                start = time.perf_counter()
                scans = record(sc, out).scans
                best = min(best, time.perf_counter() - start)
            print(f"{name:<28} {len(sc.trials):>6} {scans:>7} {best:>8.3f} {scans / best:>9.0f}")


if __name__ == "__main__":
    main()
