"""The size of a bundle's map.mcap against its log (issue 15's target: at most 2× on the Intel lab).

    python bench/bench_mapfile.py [LOG.mcap ...] [--baseline REV]

Default log: the Intel Research Lab (datasets/real), imported. Each log is replayed with
pafartna, with the default grid (0.05 m cells) and without one (``--grid-resolution 0``); the
table gives the log's and map.mcap's sizes, their ratio, the messages on each map topic, and
the replay's seconds (one run after a warm-up: the sizes are what counts). ``--baseline REV``
also replays with the package at git REV, in a subprocess, and says whether its map reads the
same: boxes and grid at every evaluation.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

from _baseline import environment, trees

from pafart_tools.logio.carmen import import_carmen

REAL = Path(__file__).resolve().parent.parent / "datasets" / "real"

CHILD = """
import json, sys, time
from collections import Counter
from mcap.reader import make_reader
from pafart_tools.replay import replay
log, out, grid = sys.argv[1:4]
options = {} if grid == "default" else {"occupancy_resolution": float(grid)}
replay(log, out + ".warm", **options)  # numba's cache, for a tree that has none yet
start = time.perf_counter()
replay(log, out, **options)
seconds = time.perf_counter() - start
with open(out + "/map.mcap", "rb") as f:
    summary = make_reader(f).get_summary()
counts = Counter({summary.channels[c].topic: n
                  for c, n in summary.statistics.channel_message_counts.items()})
print(json.dumps({"seconds": seconds, "counts": counts}))
"""

SAME = """
import sys
import numpy as np
from pafart_tools.mapfile import read_occupancy, read_snapshots
a, b = sys.argv[1] + "/map.mcap", sys.argv[2] + "/map.mcap"
mine, theirs = read_snapshots(a), read_snapshots(b)
same = mine.keys() == theirs.keys() and all(np.array_equal(mine[t], theirs[t]) for t in mine)
grids = [(read_occupancy(a, t), read_occupancy(b, t)) for t in mine]
same = same and all((x is None) == (y is None) and (x is None or np.array_equal(x[2], y[2]))
                    for x, y in grids)
print("yes" if same else "NO")
"""


def _replay(log: Path, out: Path, grid: str, tree: Path | None) -> dict:
    result = subprocess.run([sys.executable, "-c", CHILD, str(log), str(out), grid],
                            capture_output=True, text=True, check=True, env=environment(tree),
                            cwd=out.parent)
    return json.loads(result.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="*", type=Path)
    parser.add_argument("--baseline", metavar="REV",
                        help="also replay with the package at git REV and compare the maps")
    args = parser.parse_args()
    for log in args.logs:
        if not log.is_file():
            parser.error(f"{log}: no such log")
    print(f"# {platform.machine()}, Python {platform.python_version()}; pafartna, one run each")
    header = (f"{'log':<22} {'code':<8} {'grid':>7} {'log MB':>7} {'map MB':>7} {'x log':>6} "
              f"{'/map/fars':>9} {'/map':>6} {'updates':>7} {'replay s':>8}"
              + (f" {'same':>5}" if args.baseline else ""))
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory() as tmp:
        logs = list(args.logs)
        if not logs:
            logs = [Path(tmp) / "intel-lab.mcap"]
            import_carmen(REAL / "intel-lab-gfs-corrected" / "intel-corrected.log.gz", logs[0])
        codes = trees(args.baseline, Path(tmp))
        for log in logs:
            for grid in ("default", "0"):
                for name, tree in codes:
                    out = Path(tmp) / f"{log.stem}-{grid}-{name}"
                    s = _replay(log, out, grid, tree)
                    size = (out / "map.mcap").stat().st_size
                    same = ""
                    if args.baseline and name != "this":
                        same = subprocess.run(
                            [sys.executable, "-c", SAME, str(Path(tmp) / f"{log.stem}-{grid}-this"),
                             str(out)],
                            capture_output=True, text=True, check=True, cwd=tmp).stdout.strip()
                    c = s["counts"]
                    print(f"{log.stem[:22]:<22} {name:<8} {grid:>7} "
                          f"{log.stat().st_size / 1e6:>7.2f} {size / 1e6:>7.2f} "
                          f"{size / log.stat().st_size:>6.2f} {c.get('/map/fars', 0):>9} "
                          f"{c.get('/map', 0):>6} {c.get('/map_updates', 0):>7} "
                          f"{s['seconds']:>8.2f}" + (f" {same:>5}" if args.baseline else ""))


if __name__ == "__main__":
    main()
