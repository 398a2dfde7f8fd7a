"""Fuzz the parsers of outside input (CARMEN, scenario TOML, log MCAP, bundles) with the
seeded mutation fuzzer of tests/fuzzing.py and print a table.

    python bench/fuzz.py                      # 100,000 cases per parser
    python bench/fuzz.py --seconds 60         # a time budget per parser instead
    python bench/fuzz.py --target carmen --cases 1000000 --seed 7
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from fuzzing import TARGETS, run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", choices=sorted(TARGETS), action="append")
    parser.add_argument("--cases", type=int, default=None)
    parser.add_argument("--seconds", type=float, default=None)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cases = args.cases if args.cases or args.seconds else 100_000
    print(f"machine: {platform.machine()}, Python {platform.python_version()}; seed {args.seed}")
    print(f"{'target':<10} {'cases':>9} {'clean':>9} {'crashes':>8} {'hangs':>6} "
          f"{'cases/s':>9}")
    examples = []
    for name in args.target or sorted(TARGETS):
        start = time.perf_counter()
        o = run(name, cases=cases, seconds=args.seconds, seed=args.seed)
        rate = o.cases / (time.perf_counter() - start)
        print(f"{name:<10} {o.cases:>9,} {o.clean:>9,} {o.crashes:>8} {o.hangs:>6} "
              f"{rate:>9,.0f}", flush=True)
        examples += [f"{name}: {e}" for e in o.examples]
    for e in examples:
        print("  crash:", e)


if __name__ == "__main__":
    main()
