"""Replay speed: a 10 Hz log of 360-beam scans through each model, metrics at 1 s included.

    python bench/bench_replay.py [--repeat 1 3] [--models pafartna fartna grid] [--stages]
                                 [--scale [RINGS ...]] [--baseline REV] [--best 1]

The log is Experiment 2's world and routes with a 360° laser of 360 beams and 4 m range (its
second trial driven again, so that the log is about --repeat times as long). Each replay runs
in a fresh subprocess so that its peak memory is its own: peak RSS should not grow with the
log's length. ``--stages`` also splits one pafartna replay into its stages, per scan: reading
the log, mapping, filing the true surface points, the 1 s evaluations, and map.mcap's
OccupancyGrid (beams traced per scan, a grid per evaluation: a replay with and without it),
and the parts of one evaluation (map metrics, the next scan's beam metrics, writing map.mcap,
the grid), timed inside a replay; with ``--baseline``, for both trees.
``--scale`` times pafartna's mapping and its 1 s evaluations per scan of the same
log after the map has first learnt rings of walls in a survey area beside the world (3 m
rings, 12 m apart, out of the 4 m laser's reach): per-scan cost against the FARs a scan
cannot reach.

``--baseline REV`` also replays with the package as it was at git revision REV, each run right
after this tree's (this machine's speed drifts by tens of per cent within minutes: only runs
side by side compare), and says whether the two bundles are the same, table for table and map
snapshot for map snapshot (boxes and grid). ``--best K``: each row the best of K runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

from _baseline import environment, trees

from pafart_tools.record import record
from pafart_tools.scenarios import builtin_scenarios
from pafart_tools.sim import load_scenario

CHILD = """
import json, sys, time
from pafart_tools.replay import replay
from pafart_tools.logio import open_log
from pafart_tools.models import create_model
log, out, model = sys.argv[1:4]
replay(log, out + ".warm", model=model)          # numba cache and imports
result = replay(log, out, model=model)
with open_log(log) as reader:                    # mapping alone, on steps already in memory
    steps = list(reader.steps())
    bounds = reader.metadata["world_bounds"]
learner = create_model(model, bounds)
start = time.perf_counter()
for step in steps:
    learner.update(step, step.odom)
mapping = time.perf_counter() - start
print(json.dumps({**result.summary, "mapping_pts_per_s": learner.points_learned / mapping,
                  "mapping_scans_per_s": len(steps) / mapping}))
"""


def _log(path: Path, repeat: int) -> int:
    sc = load_scenario(builtin_scenarios()["exp2-object-removed"])
    laser = dataclasses.replace(sc.laser, aperture=math.radians(359.0), beams=360,
                                max_range=4.0)
    again = dataclasses.replace(sc.trials[1], changes=())
    sc = dataclasses.replace(sc, laser=laser, trials=sc.trials + (again,) * 2 * (repeat - 1))
    return record(sc, path).scans


STAGES = """
import json, sys, time
from pafart_tools.logio import open_log
from pafart_tools.models import create_model
from pafart_tools.metrics import GroundTruth
from pafart_tools.replay import replay
from pafart_tools.types import Step, WorldUpdate
log, out = sys.argv[1:3]
replay(log, out + ".warm")

def best(run):
    times = []
    for _ in range(3):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)

with open_log(log) as reader:
    records = list(reader.records())
    bounds = reader.metadata["world_bounds"]
steps = [r for r in records if isinstance(r, Step)]

def read():
    with open_log(log) as reader:
        for _ in reader.records():
            pass

def mapping():
    learner = create_model("pafartna", bounds)
    for step in steps:
        learner.update(step, step.odom)

def observe():
    truth = GroundTruth(tuple(bounds))
    for r in records:
        if isinstance(r, WorldUpdate):
            truth.apply(r)
        elif isinstance(r, Step):
            truth.observe(r.laser, r.truth)

cadence = best(lambda: replay(log, out + ".1", every=1.0))
ends_only = best(lambda: replay(log, out + ".0", every=1e6))
no_grid = best(lambda: replay(log, out + ".g", every=1.0, occupancy_resolution=0))
n = len(steps)
stages = {"read": best(read) / n, "mapping": best(mapping) / n, "observe": best(observe) / n,
          "evaluations": (cadence - ends_only) / n, "occupancy": (cadence - no_grid) / n,
          "replay": cadence / n}

# One evaluation's parts, timed inside a replay at 1 s (best of 3 replays, per evaluation).
import pafart_tools.replay as R
from pafart_tools.mapfile import MapWriter
from pafart_tools.occupancy import FreeSpace
spent = {}
def timed(name, f):
    def g(*a, **k):
        start = time.perf_counter()
        result = f(*a, **k)
        spent[name] = spent.get(name, 0.0) + time.perf_counter() - start
        return result
    return g
R.map_metrics = timed("eval: map metrics", R.map_metrics)
R.beam_metrics = timed("eval: beam metrics", R.beam_metrics)
MapWriter.snapshot = timed("eval: map.mcap", MapWriter.snapshot)
FreeSpace.grid = timed("eval: grid", FreeSpace.grid)
parts = {}
for _ in range(3):
    spent.clear()
    rows = len(replay(log, out + ".p", every=1.0).timeseries)
    for name, seconds in spent.items():
        parts[name] = min(parts.get(name, 1e9), seconds / rows)
print(json.dumps(stages | parts))
"""


SCALE = """
import json, math, sys, time
import numpy as np
from pafart_tools.logio import open_log
from pafart_tools.metrics import GroundTruth, beam_metrics, map_metrics
from pafart_tools.models import create_model
from pafart_tools.perception import sensor_pose
from pafart_tools.types import Pose2D, Step, WorldUpdate
log, rings = sys.argv[1], int(sys.argv[2])
with open_log(log) as reader:
    records = list(reader.records())
    x0, y0, x1, y1 = reader.metadata["world_bounds"]
    mount = Pose2D(*(reader.metadata.get("laser") or {}).get("mount", (0.0, 0.0, 0.0)))
steps = [r for r in records if isinstance(r, Step)]
# The map first learns rings of walls in a survey area beside the world, out of the laser's
# reach from anywhere in it: a map that holds N FARs of which the scans see only their own.
side = max(1, math.ceil(math.sqrt(rings)))
pitch = 12.0
bounds = (x0, y0, x1 + 10.0 + side * pitch, max(y1, y0 + side * pitch))
learner = create_model("pafartna", bounds, laser_mount=mount)
template = steps[0].laser
for k in range(rings):
    pose = Pose2D(x1 + 10.0 + (k % side + 0.5) * pitch, y0 + (k // side + 0.5) * pitch, 0.0)
    ring = template._replace(ranges_m=np.full(len(template.ranges_m), 1.5))
    learner.update(Step(0, ring, None, pose, pose), pose)
surveyed = learner.n_categories
truth = GroundTruth((x0, y0, x1, y1))
start = time.perf_counter()
for step in steps:
    learner.update(step, step.odom)
mapping = (time.perf_counter() - start) / len(steps)
# As replay evaluates every 1 s: the map metrics, then the next scan's beam metrics.
evaluations, t_next, waiting = [], 0, False
for r in records:
    if isinstance(r, WorldUpdate):
        truth.apply(r)
    elif isinstance(r, Step) and r.laser is not None:
        truth.observe(r.laser, r.truth)
        if waiting:
            start = time.perf_counter()
            beam_metrics(learner.rects(), r.laser, sensor_pose(r.truth, mount), truth.tol,
                         learner.perceptual_range)
            evaluations[-1] += time.perf_counter() - start
            waiting = False
        if r.stamp_ns >= t_next:
            start = time.perf_counter()
            map_metrics(learner.rects(), truth, 0.25)
            evaluations.append(time.perf_counter() - start)
            t_next, waiting = r.stamp_ns + 1_000_000_000, True
print(json.dumps({"n": learner.n_categories, "surveyed": surveyed, "mapping": mapping,
                  "evaluation": float(np.mean(evaluations)),
                  "evaluations_per_scan": sum(evaluations) / len(steps)}))
"""


def _scale(log: Path, sizes: list[int]) -> None:
    """Per-scan cost against the size of the map, for the FARs the scans cannot reach."""
    print("\npafartna by map size: the log's scans after a survey of rings of walls beside the "
          "world\n(us per scan; 'evaluation': one 1 s evaluation, map and beam metrics; "
          "'eval/scan': them all per scan)")
    header = (f"{'N':>7} {'surveyed':>9} {'mapping':>9} {'evaluation':>11} {'eval/scan':>10} "
              f"{'sum':>8}")
    print(header)
    print("-" * len(header))
    for rings in sizes:
        out = subprocess.run([sys.executable, "-c", SCALE, str(log), str(rings)],
                             capture_output=True, text=True, check=True)
        s = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"{s['n']:>7} {s['surveyed']:>9} {s['mapping'] * 1e6:>9.1f} "
              f"{s['evaluation'] * 1e6:>11.1f} {s['evaluations_per_scan'] * 1e6:>10.1f} "
              f"{(s['mapping'] + s['evaluations_per_scan']) * 1e6:>8.1f}")


def _stages(log: Path, out: Path, codes: list[tuple[str, Path | None]]) -> None:
    found: list[dict[str, float]] = []
    for name, tree in codes:  # one after the other, as the replays above
        out.mkdir(exist_ok=True)
        result = subprocess.run([sys.executable, "-c", STAGES, str(log), str(out / name)],
                                capture_output=True, text=True, check=True,
                                env=environment(tree), cwd=out)
        found.append(json.loads(result.stdout.strip().splitlines()[-1]))
    print("\npafartna replay by stage, us per scan (best of 3; the rest of 'replay' is the loop "
          "and the bundle); 'eval:' rows are the parts of one evaluation, us per evaluation")
    print(f"  {'':<20}" + "".join(f"{name:>10}" for name, _ in codes))
    for key in found[0]:
        print(f"  {key:<20}" + "".join(f"{f.get(key, float('nan')) * 1e6:>10.1f}"
                                       for f in found))


SAME = """
import sys
from pathlib import Path
import numpy as np
from pafart_tools.mapfile import read_occupancy, read_snapshots
a, b = Path(sys.argv[1]), Path(sys.argv[2])
tables = all((a / f).read_bytes() == (b / f).read_bytes() for f in ("timeseries.csv", "trials.csv"))
mine, theirs = read_snapshots(a / "map.mcap"), read_snapshots(b / "map.mcap")
maps = mine.keys() == theirs.keys() and all(np.array_equal(mine[t], theirs[t]) for t in mine)
grids = [(read_occupancy(a / "map.mcap", t), read_occupancy(b / "map.mcap", t)) for t in mine]
grids = all((x is None) == (y is None) and (x is None or np.array_equal(x[2], y[2]))
            for x, y in grids)
print("yes" if tables and maps and grids else "NO")
"""


def _replay(log: Path, out: Path, model: str, tree: Path | None) -> dict:
    result = subprocess.run([sys.executable, "-c", CHILD, str(log), str(out), model],
                            capture_output=True, text=True, check=True, env=environment(tree),
                            cwd=out.parent)  # not the repository: -c imports from the cwd
    return json.loads(result.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, nargs="+", default=[1, 3])
    parser.add_argument("--models", nargs="+", default=["pafartna", "fartna", "grid"])
    parser.add_argument("--stages", action="store_true",
                        help="also time the stages of one pafartna replay")
    parser.add_argument("--scale", type=int, nargs="*", metavar="RINGS",
                        help="also time pafartna's per-scan cost after surveying this many "
                        "rings of walls out of the log's reach (default 0 60 640: N ~ 130, "
                        "1,300, 13,000)")
    parser.add_argument("--baseline", metavar="REV",
                        help="also replay with the package at git REV, side by side")
    parser.add_argument("--best", type=int, default=1, metavar="K",
                        help="each row the best of K runs (default 1)")
    args = parser.parse_args()
    if args.scale == []:
        args.scale = [0, 60, 640]
    print(f"# {platform.machine()}, Python {platform.python_version()}; one core, 10 Hz log, "
          f"360 beams, 4 m; best of {args.best}")
    header = (f"{'model':<9} {'code':<8} {'scans':>6} {'log s':>6} {'replay s':>8} "
              f"{'x realtime':>10} {'map Mpts/s':>10} {'us/scan':>8} {'peak MB':>8} {'N':>6}"
              + (f" {'same':>5}" if args.baseline else ""))
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory() as tmp:
        codes = trees(args.baseline, Path(tmp))
        for repeat in args.repeat:
            log = Path(tmp) / f"log{repeat}.mcap"
            scans = _log(log, repeat)
            for model in args.models:
                best: dict[str, dict] = {}
                for _ in range(args.best):
                    for name, tree in codes:
                        s = _replay(log, Path(tmp) / f"{model}{repeat}-{name}", model, tree)
                        if name not in best or s["replay_seconds"] < best[name]["replay_seconds"]:
                            best[name] = s
                for name, _ in codes:
                    s = best[name]
                    log_s = s["replay_seconds"] * s["realtime_factor"]
                    same = ""
                    if args.baseline and name != "this":
                        same = subprocess.run(
                            [sys.executable, "-c", SAME, str(Path(tmp) / f"{model}{repeat}-this"),
                             str(Path(tmp) / f"{model}{repeat}-{name}")], capture_output=True,
                            text=True, check=True, cwd=tmp).stdout.strip()
                    print(f"{model:<9} {name:<8} {scans:>6} {log_s:>6.0f} "
                          f"{s['replay_seconds']:>8.3f} {s['realtime_factor']:>10.0f} "
                          f"{s['mapping_pts_per_s'] / 1e6:>10.2f} "
                          f"{1e6 / s['mapping_scans_per_s']:>8.1f} {s['peak_rss_mb']:>8.0f} "
                          f"{s['n_categories']:>6.0f}" + (f" {same:>5}" if args.baseline else ""))
        if args.stages:
            _stages(Path(tmp) / f"log{args.repeat[0]}.mcap", Path(tmp) / "stages", codes)
        if args.scale:
            _scale(Path(tmp) / f"log{args.repeat[0]}.mcap", args.scale)


if __name__ == "__main__":
    main()
