"""Live: what `pafart bridge` sustains, and what `replay --serve` adds per scan.

    python bench/bench_bridge.py [--seconds 5] [--rates 10 100 0] [--beams 720]

Bridge: a foxglove-sdk server in a separate process publishes 720-beam LaserScans with
Odometry (ROS 2 CDR) at each rate (0: as fast as it can; its per-client backlog then drops the
oldest messages when the client falls behind); the bridge records for --seconds. The table:
messages per second sent and received, scans written per second, and the bridge's CPU.

Serve: bench_replay's Experiment 2 log (360 beams, 10 Hz) replayed with pafartna three times:
without --serve, with --serve and no client, with --serve and a client subscribed to every
topic (--rate 0: unpaced), in µs per scan.
"""

from __future__ import annotations

import argparse
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

PUBLISHER = """
import math, sys, time
import numpy as np
from pafart_tools.live.publish import Robot
from pafart_tools.live.server import Server
from pafart_tools.types import Pose2D, Scan, Step
rate, beams, seconds = float(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
rng = np.random.default_rng(0)
with Server(port=0) as server:
    robot = Robot(server, mount=Pose2D(0.1, 0.0, 0.0))
    print(server.url, flush=True)
    sys.stdin.readline()  # the bridge has subscribed
    start = time.monotonic()
    k = 0
    while (now := time.monotonic()) - start < seconds:
        if rate > 0 and now < start + k / rate:
            time.sleep(start + k / rate - now)
        stamp = 1_000_000_000 + k * 10_000_000
        ranges = rng.uniform(0.5, 10.0, beams)
        scan = Scan(stamp, ranges, -math.pi, 2 * math.pi / beams, 0.05, 30.0, "laser")
        robot.publish(Step(stamp, scan, None, Pose2D(0.001 * k, 0.0, 0.0), None))
        k += 1
    print(k, flush=True)
    time.sleep(1.0)  # let the last messages go out
"""


def bench_bridge(rate: float, beams: int, seconds: float, out: Path) -> dict:
    from pafart_tools.live.bridge import bridge

    publisher = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(rate), str(beams),
                                  str(seconds)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                 text=True)
    url = publisher.stdout.readline().strip()
    out.unlink(missing_ok=True)

    def start_the_robot(line: str) -> None:  # once the bridge has subscribed
        if line.startswith("recording"):
            publisher.stdin.write("go\n")
            publisher.stdin.flush()

    cpu = resource.getrusage(resource.RUSAGE_SELF)
    summary = bridge(url, out, duration=seconds + 1.5, announce=start_the_robot)
    after = resource.getrusage(resource.RUSAGE_SELF)
    sent = int(publisher.stdout.readline())
    publisher.wait(timeout=30)
    busy = after.ru_utime + after.ru_stime - cpu.ru_utime - cpu.ru_stime
    return {"rate_hz": rate or "max", "beams": beams, "sent_msgs_per_s": 2 * sent / seconds,
            "received_msgs_per_s": summary.messages / seconds,
            "scans_written": summary.scans, "scans_per_s": summary.scans / seconds,
            "received_share": summary.messages / max(2 * sent, 1),
            "bridge_cpu_share": busy / (seconds + 1.5),
            "us_cpu_per_scan": busy / max(summary.scans, 1) * 1e6}


def bench_serve(log: Path, work: Path, repeat: int = 3) -> list[dict]:
    """Best of ``repeat`` for each case, in µs per scan."""
    from pafart_tools.replay import replay

    replay(log, work / "warm")  # imports, numba
    rows = []
    for case in ("without --serve", "--serve, no client", "--serve, a client on every topic"):
        rows.append(min((_serve_once(log, work, case) for _ in range(repeat)),
                        key=lambda row: row["us_per_scan"]))
    base = rows[0]["us_per_scan"]
    for row in rows:
        row["added_us_per_scan"] = row["us_per_scan"] - base
    return rows


def _serve_once(log: Path, work: Path, case: str) -> dict:
    from pafart_tools.live.serve import LiveView
    from pafart_tools.replay import replay

    live = None if case.startswith("without") else LiveView(port=0, rate=0)
    watcher = None
    if case.endswith("topic"):  # Foxglove's part, in a process of its own
        watcher = subprocess.Popen([sys.executable, "-c", WATCHER, live.url],
                                   stdout=subprocess.PIPE, text=True)
        watcher.stdout.readline()
        time.sleep(0.5)
    start = time.perf_counter()
    result = replay(log, work / "b", live=live)
    wall = time.perf_counter() - start
    if live is not None:
        live.close()
    if watcher is not None:
        watcher.wait(timeout=30)
    return {"case": case, "scans": result.summary["scans"],
            "us_per_scan": wall / result.summary["scans"] * 1e6}


WATCHER = """
import sys
from websockets.sync.client import connect
from pafart_tools.live.protocol import SUBPROTOCOLS, parse_text, subscribe
with connect(sys.argv[1], subprotocols=list(SUBPROTOCOLS), max_size=None) as ws:
    channels = {}
    while not channels:
        op, value = parse_text(ws.recv())
        if op == "advertise":
            channels = {c.id: c for c in value}
    ws.send(subscribe({cid: cid for cid in channels}))
    print("subscribed", flush=True)
    try:
        while True:
            ws.recv()
    except Exception:  # the server stopped
        pass
"""


def main() -> None:
    import pandas as pd

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--rates", type=float, nargs="+", default=[10, 100, 0])
    parser.add_argument("--beams", type=int, default=720)
    parser.add_argument("--no-serve", action="store_true")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {platform.processor() or '?'}, Python "
          f"{platform.python_version()}, numpy {np.__version__}")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        bench_bridge(10, args.beams, 1.0, work / "live.mcap")  # imports and first use: 0.5 s
        rows = [bench_bridge(r, args.beams, args.seconds, work / "live.mcap")
                for r in args.rates]
        print("\npafart bridge (a foxglove-sdk robot in another process):")
        print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        if args.no_serve:
            return
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from bench_replay import _log

        log = work / "exp2.mcap"
        _log(log, 1)
        print("\npafart replay --serve --rate 0 (pafartna, 360-beam 10 Hz log):")
        print(pd.DataFrame(bench_serve(log, work)).to_string(
            index=False, float_format=lambda v: f"{v:.4g}"))


if __name__ == "__main__":
    main()
