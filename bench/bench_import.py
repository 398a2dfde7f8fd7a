"""Import speed of the robot bridge, and replay time of the Intel log.

    python bench/bench_import.py

Rows: `pafart import carmen` on the Intel Research Lab log (datasets/real), `pafart import
rosbag` on the people bag (through rosbags) and on the CCNY bag (through the ROS 1 chunk
fallback), then `pafart replay` of the imported Intel log with pafartna. Best of 3.
"""

from __future__ import annotations

import platform
import tempfile
import time
from pathlib import Path

from pafart_tools.logio.carmen import import_carmen
from pafart_tools.logio.rosbag import import_rosbag
from pafart_tools.replay import replay
from pafart_tools.types import Pose2D

REAL = Path(__file__).resolve().parent.parent / "datasets" / "real"


def _best(fn) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(5):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> None:
    print(f"# {platform.machine()}, Python {platform.python_version()}; best of 5")
    print(f"{'job':<44} {'scans':>6} {'seconds':>8} {'scans/s':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        intel = Path(tmp) / "intel.mcap"
        jobs = [
            ("import carmen intel-corrected.log.gz",
             lambda: import_carmen(REAL / "intel-lab-gfs-corrected" / "intel-corrected.log.gz",
                                   intel).scans),
            ("import rosbag people bag (rosbags)",
             lambda: import_rosbag(REAL / "leg-tracker-stationary-people-bag" /
                                   "demo_stationary_simple_environment.bag",
                                   Path(tmp) / "p.mcap", static_pose=Pose2D(0, 0, 0)).scans),
            ("import rosbag CCNY bag (chunk fallback)",
             lambda: import_rosbag(REAL / "ccny-hokuyo-demo-bag" / "demo.bag",
                                   Path(tmp) / "c.mcap", static_pose=Pose2D(0, 0, 0)).scans),
            ("replay intel (pafartna, metrics at 1 s)",
             lambda: replay(intel, Path(tmp) / "b").summary["scans"]),
        ]
        for name, fn in jobs:
            seconds, scans = _best(fn)
            print(f"{name:<44} {scans:>6.0f} {seconds:>8.3f} {scans / seconds:>9.0f}")


if __name__ == "__main__":
    main()
