"""Simulator + log writer throughput, and wall time of recording the paper scenarios.

    python bench/bench_record.py [--repeat 20] [--baseline REV]

Row "smoke xN": the smoke scenario's trials repeated N times (so fixed costs do not dominate),
simulated and written to a temporary MCAP. Rows "exp*": one `record` call each, as the CLI runs
it, after the first call has warmed the numba cache and imports.

``--baseline REV`` also records with the package as it was at git revision REV, each table in a
process of its own, the two taken turn about three times (this machine's speed drifts by tens
of per cent within minutes: only runs side by side compare); each row is the best of them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _baseline import environment, trees

from pafart_tools.record import record
from pafart_tools.scenarios import builtin_scenarios
from pafart_tools.sim import load_scenario


def _rows(repeat: int) -> list[tuple[str, int, int, float]]:
    """(row, trials, scans, best seconds of 3) for each row of the table."""
    scenarios = builtin_scenarios()
    out_rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mcap"
        smoke = load_scenario(scenarios["smoke"])
        repeated = dataclasses.replace(smoke, trials=(smoke.trials[0],) * repeat)
        rows = [(f"smoke x{repeat}", repeated)]
        rows += [(name, load_scenario(path)) for name, path in scenarios.items()
                 if name.startswith("exp") and not name.endswith("-goal")]  # goal mode: bench_nav
        record(smoke, out)  # warm-up: imports, numba cache, type store
        for name, sc in rows:
            best, scans = float("inf"), 0
            for _ in range(3):
                start = time.perf_counter()
                scans = record(sc, out).scans
                best = min(best, time.perf_counter() - start)
            out_rows.append((name, len(sc.trials), scans, best))
    return out_rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--baseline", metavar="REV",
                        help="also record with the package at git REV, side by side")
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # a child's rows
    args = parser.parse_args()
    if args.json:
        print(json.dumps(_rows(args.repeat)))
        return
    print(f"# {platform.machine()}, Python {platform.python_version()}; best of 3")
    print(f"{'scenario':<28} {'code':<8} {'trials':>6} {'scans':>7} {'seconds':>8} "
          f"{'scans/s':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        codes = trees(args.baseline, Path(tmp))
        tables: dict[str, list] = {}
        for _ in range(3 if args.baseline else 1):
            for name, tree in codes:
                child = subprocess.run([sys.executable, __file__, "--json", "--repeat",
                                        str(args.repeat)], capture_output=True, text=True,
                                       check=True, env=environment(tree), cwd=tmp)
                rows = json.loads(child.stdout.strip().splitlines()[-1])
                tables[name] = rows if name not in tables else [
                    min(a, b, key=lambda r: r[3]) for a, b in zip(tables[name], rows,
                                                                 strict=True)]
        for k in range(len(tables["this"])):
            for name, _ in codes:
                row, trials, scans, best = tables[name][k]
                print(f"{row:<28} {name:<8} {trials:>6} {scans:>7} {best:>8.3f} "
                      f"{scans / best:>9.0f}")


if __name__ == "__main__":
    main()
