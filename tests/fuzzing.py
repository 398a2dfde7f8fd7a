"""A seeded mutation fuzzer for the parsers that read outside input: CARMEN text, scenario
TOML, log MCAP, bundles and what a live robot's server sends. Shared by ``tests/test_fuzz.py``
(a few hundred cases each, in CI) and ``bench/fuzz.py`` (as many as a time budget allows, with
a table).

Each case mutates a valid seed input (bit flips, inserted, deleted and duplicated spans, numbers
swapped for hostile ones, truncation) and feeds it to the parser. The outcome is ``clean`` (it
parsed, or raised the library's one-line ``PafartError``), ``crash`` (any other exception) or
``hang`` (slower than the limit)."""

from __future__ import annotations

import json
import re
import shutil
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pafart_tools.bundle import read_bundle
from pafart_tools.compare import compare_bundles
from pafart_tools.errors import PafartError
from pafart_tools.logio import LogWriter, open_log
from pafart_tools.logio.carmen import import_carmen
from pafart_tools.logio.describe import describe_mcap
from pafart_tools.record import record
from pafart_tools.replay import replay
from pafart_tools.sim.scenario import parse_scenario
from pafart_tools.types import Pose2D, Step

ROOT = Path(__file__).resolve().parents[1]
HOSTILE = [b"nan", b"-nan", b"inf", b"-inf", b"1e999", b"-1e999", b"1e300", b"-1", b"0",
           b"2147483648", b"4294967296", b"-2147483649", b"9" * 400, b"abc", b"", b"[[[[",
           b"{", b'"', b"true", b"null", b"1e-300", b"0x10", b"\x00", b"\xff\xfe"]
_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:e-?\d+)?")


def mutate(data: bytes, rng: np.random.Generator) -> bytes:
    """One to four random mutations of ``data``."""
    out = bytearray(data)
    for _ in range(int(rng.integers(1, 5))):
        kind = int(rng.integers(0, 7))
        n = len(out)
        if kind == 0 and n:  # flip bits
            for _ in range(int(rng.integers(1, 8))):
                out[int(rng.integers(0, n))] ^= 1 << int(rng.integers(0, 8))
        elif kind == 1:  # insert random bytes
            at = int(rng.integers(0, n + 1))
            out[at:at] = rng.integers(0, 256, int(rng.integers(1, 16)), dtype=np.uint8).tobytes()
        elif kind == 2 and n:  # delete a span
            at = int(rng.integers(0, n))
            del out[at: at + int(rng.integers(1, 64))]
        elif kind == 3 and n:  # duplicate a span
            at = int(rng.integers(0, n))
            span = out[at: at + int(rng.integers(1, 256))]
            where = int(rng.integers(0, n + 1))
            out[where:where] = span
        elif kind == 4:  # a number swapped for a hostile value
            numbers = list(_NUMBER.finditer(bytes(out[:200_000])))
            if numbers:
                m = numbers[int(rng.integers(0, len(numbers)))]
                out[m.start():m.end()] = HOSTILE[int(rng.integers(0, len(HOSTILE)))]
        elif kind == 5 and n:  # truncate
            del out[int(rng.integers(0, n)):]
        elif kind == 6 and n:  # overwrite a span with one byte value
            at = int(rng.integers(0, n))
            out[at: at + int(rng.integers(1, 32))] = bytes([int(rng.integers(0, 256))]) * 8
    return bytes(out)


@dataclass
class Outcome:
    cases: int = 0
    clean: int = 0
    crashes: int = 0
    hangs: int = 0
    examples: list[str] = field(default_factory=list)  # first crash of each kind


class Target:
    """A parser with its seed inputs; ``feed(data, work)`` parses one mutated input."""

    name = ""

    def __init__(self, work: Path) -> None:
        self.work = work

    def seeds(self) -> list[bytes]:
        raise NotImplementedError

    def feed(self, data: bytes) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Release what the cases shared (open files)."""


class Carmen(Target):
    name = "carmen"

    def seeds(self) -> list[bytes]:
        import gzip

        intel = gzip.decompress((ROOT / "datasets/real/intel-lab-gfs-corrected/"
                                 "intel-corrected.log.gz").read_bytes())
        lines = intel.splitlines(keepends=True)
        params = [ln for ln in lines if ln.startswith(b"PARAM")][:20]
        r5 = b" ".join([b"1.5"] * 4 + [b"81.83"])
        hand = (b"PARAM robot_frontlaser_offset 0.25 nohost 0\n"
                b"FLASER 5 " + r5 + b" 1.0 2.0 0.5 1.0 2.0 0.5 10.0 host 10.0\n"
                b"ODOM 1.0 2.0 0.5 0.1 0.0 0.0 12.0 host 12.0\n"
                b"ROBOTLASER1 0 -1.5708 3.1416 0.7854 8.0 0.01 0 5 " + r5 +
                b" 0 3.0 4.0 1.0 2.9 4.0 1.0 0.1 0.0 0.5 0.3 0.0 13.0 host 13.0\n"
                b"ODOM 3.0 2.0 0.5 0.1 0.0 0.0 14.0 host 14.0\n"
                b"RAWLASER1 0 -1.5708 3.1416 0.7854 8.0 0.01 0 5 " + r5 + b" 0 13.5 host 13.5\n")
        return [b"".join(params + lines[200:230]), hand]

    def feed(self, data: bytes) -> None:
        source = self.work / "in.clf"
        source.write_bytes(data)
        import_carmen(source, self.work / "out.mcap")


class Scenario(Target):
    name = "scenario"

    def seeds(self) -> list[bytes]:
        return [(ROOT / "pafart_tools/scenarios" / f"{n}.toml").read_bytes()
                for n in ("smoke", "smoke-goal", "exp3-five-trials-goal")]

    def feed(self, data: bytes) -> None:
        parse_scenario(data, "fuzz.toml")


_TINY = b"""format = 1
name = "tiny"
[world]
bounds = [0.0, 0.0, 2.0, 2.0]
[[world.obstacles]]
id = "a"
rect = [1.2, 0.2, 1.5, 0.6]
[[trials]]
start = [0.5, 0.5, 0.0]
waypoints = [[1.0, 1.5]]
time_limit = 3.0
[[trials]]
start = [0.5, 0.5, 0.0]
waypoints = [[0.6, 1.5]]
time_limit = 2.0
[[trials.changes]]
at = 0.0
remove = ["a"]
"""


class Log(Target):
    """A short simulated log, mutated, then described as any MCAP (what info does for a file
    pafart did not write), opened and read to the end (what info and replay do before
    mapping)."""

    name = "log"

    def seeds(self) -> list[bytes]:
        path = self.work / "seed.mcap"
        record(parse_scenario(_TINY, "tiny.toml"), path)
        return [path.read_bytes()]

    def feed(self, data: bytes) -> None:
        path = self.work / "in.mcap"
        path.write_bytes(data)
        describe_mcap(path)
        with open_log(path) as log:
            log.time_range_ns()
            log.topics()
            for _ in log.records():
                pass


class Steps(Target):
    """The tiny log's steps as text, one line of numbers each (scan angles and limits,
    odometry and true pose, ranges), mutated, written back as a log (a line that no longer
    reads as its numbers is left as it was; a scan field keeps what float32 makes of its
    number, as any writer's log would) and replayed: hostile values inside well-formed
    messages, which byte mutations of compressed chunks seldom reach."""

    name = "steps"

    def seeds(self) -> list[bytes]:
        seed = self.work / "seed.mcap"
        record(parse_scenario(_TINY, "tiny.toml"), seed)
        lines = []
        with open_log(seed) as log:
            self.meta = {k: v for k, v in log.metadata.items()
                         if k not in ("format_version", "tool_version")}
            self.records = list(log.records())
        for r in self.records:
            if isinstance(r, Step) and r.laser is not None:
                scan = r.laser
                numbers = [scan.angle_min, scan.angle_increment, scan.range_min,
                           scan.range_max, *r.odom, *r.truth, *scan.ranges_m]
                lines.append(" ".join(repr(float(v)) for v in numbers))
        return ["\n".join(lines).encode()]

    def feed(self, data: bytes) -> None:
        rows = data.decode(errors="replace").split("\n")
        path = self.work / "in.mcap"
        with LogWriter(path, self.meta, laser_mount=Pose2D(0.0, 0.0, 0.0)) as w:
            k = 0
            for r in self.records:
                if isinstance(r, Step) and r.laser is not None:
                    r = _steps_row(r, rows[k] if k < len(rows) else "")
                    k += 1
                w.write_record(r)
        replay(path, self.work / "out", every=0.5)


def _steps_row(step: Step, row: str) -> Step:
    scan = step.laser
    try:
        numbers = [float(t) for t in row.split()]
    except ValueError:
        return step
    if len(numbers) != 10 + len(scan.ranges_m):
        return step
    with np.errstate(over="ignore"):  # what float32 makes of 1e300: inf
        f32 = np.array(numbers[:4] + numbers[10:], dtype=np.float32).astype(np.float64)
    return step._replace(
        laser=scan._replace(angle_min=f32[0], angle_increment=f32[1], range_min=f32[2],
                            range_max=f32[3], ranges_m=f32[4:]),
        odom=Pose2D(*numbers[4:7]), truth=Pose2D(*numbers[7:10]))


class BundleFiles(Target):
    """A bundle with one of its files mutated, read and compared with the original."""

    name = "bundle"
    FILES = ("info.json", "summary.json", "timeseries.csv", "trials.csv")

    def seeds(self) -> list[bytes]:
        log = self.work / "b.mcap"
        record(parse_scenario(_TINY, "tiny.toml"), log)
        self.original = replay(log, self.work / "original", every=1.0).path
        return [json.dumps({"file": k}).encode() + b"\n" + (self.original / f).read_bytes()
                for k, f in enumerate(self.FILES)]

    def feed(self, data: bytes) -> None:
        bad = self.work / "bad"
        if bad.exists():
            shutil.rmtree(bad)
        shutil.copytree(self.original, bad)
        head, _, body = data.partition(b"\n")
        try:
            which = self.FILES[int(json.loads(head)["file"]) % len(self.FILES)]
        except (ValueError, KeyError, TypeError, IndexError, OverflowError):
            which = "summary.json"
        (bad / which).write_bytes(body)
        read_bundle(bad)
        compare_bundles(self.original, bad)


class Live(Target):
    """What a Foxglove WebSocket server sends the bridge: its channel list (JSON, with the
    schemas the messages are decoded by) and Message Data frames of CDR LaserScan, Odometry
    and TF. A mutated list is parsed and the bridge's choices made from it (topics, pose
    source, one decoder per schema); a mutated frame is parsed and handled (decoded, checked,
    queued, placed and written to a log) by a session made from the valid list."""

    name = "live"

    def seeds(self) -> list[bytes]:
        import struct

        from pafart_tools.logio import codecs
        from pafart_tools.types import Pose2D, Scan

        types = {"/scan": "sensor_msgs/msg/LaserScan", "/odom": "nav_msgs/msg/Odometry",
                 "/tf_static": "tf2_msgs/msg/TFMessage"}
        advertise = json.dumps({"op": "advertise", "channels": [
            {"id": k, "topic": topic, "encoding": "cdr", "schemaName": name,
             "schemaEncoding": "ros2msg", "schema": codecs.msgdef(name)}
            for k, (topic, name) in enumerate(types.items(), start=7)]}).encode()
        self.session = self._session(advertise)
        scan = Scan(10**9, np.linspace(0.1, 4.0, 90), -1.5, 0.03, 0.05, 4.0, "laser")
        payloads = [codecs.encode_laser_scan(scan), codecs.encode_odometry(
            10**9, Pose2D(1.0, 2.0, 0.5)), codecs.encode_tf(0, [("base_link", "laser",
                                                                  Pose2D(0.1, 0.0, 0.0))])]
        frames = [struct.pack("<BIQ", 1, k, 10**9) + p for k, p in enumerate(payloads, 1)]
        return [advertise, *frames]

    def _session(self, advertise: bytes):
        from pafart_tools.live.bridge import BridgeSummary, _Session
        from pafart_tools.live.protocol import parse_text

        op, channels = parse_text(advertise)
        if op != "advertise":
            return None
        out = self.work / "live.mcap"
        return _Session("ws://fuzz", out, out.with_suffix(".recording"),
                        BridgeSummary("ws://fuzz", out), {c.id: c for c in channels},
                        None, None, 1.0)

    def feed(self, data: bytes) -> None:
        from pafart_tools.live.protocol import parse_binary

        if data[:1] == b"{":
            self._session(data)
            return
        frame = parse_binary(data)
        if frame is not None:
            self.session.handle(frame[0], frame[1], bytes(frame[2]))
            self.session.drain(final=True)  # placed and written to the log

    def close(self) -> None:
        if self.session.writer is not None:
            self.session.writer.abort()


TARGETS: dict[str, Callable[[Path], Target]] = {
    t.name: t for t in (Carmen, Scenario, Log, Steps, BundleFiles, Live)}


def run(name: str, cases: int | None = None, seconds: float | None = None, seed: int = 0,
        hang_s: float = 10.0) -> Outcome:
    """Fuzz one target for ``cases`` inputs or ``seconds`` of time, whichever ends first."""
    rng = np.random.default_rng(seed)
    outcome = Outcome()
    with tempfile.TemporaryDirectory() as tmp:
        target = TARGETS[name](Path(tmp))
        seeds = target.seeds()
        end = time.monotonic() + (seconds if seconds is not None else float("inf"))
        while (cases is None or outcome.cases < cases) and time.monotonic() < end:
            data = mutate(seeds[int(rng.integers(0, len(seeds)))], rng)
            started = time.monotonic()
            try:
                target.feed(data)
                outcome.clean += 1
            except PafartError:
                outcome.clean += 1
            except Exception as exc:  # the fuzzer's job: anything else is a crash
                outcome.crashes += 1
                kind = f"{type(exc).__name__} at {traceback.extract_tb(exc.__traceback__)[-1]}"
                if len(outcome.examples) < 5 and all(kind not in e for e in outcome.examples):
                    outcome.examples.append(f"{kind}: {str(exc)[:120]}")
            if time.monotonic() - started > hang_s:
                outcome.hangs += 1
            outcome.cases += 1
        target.close()
    return outcome
