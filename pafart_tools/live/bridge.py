"""`bridge`: a running robot's laser and poses into a log, over the Foxglove WebSocket protocol.

Most ROS 1 and ROS 2 robots run foxglove_bridge, so a laptop records them without ROS: the
bridge subscribes to one LaserScan channel and one pose source (an Odometry channel, else
``/tf`` ``odom → base_link``), reads the laser mount from ``/tf_static``, and writes the same
log contract as ``pafart import rosbag``.

Live, not after the fact: a scan is written once a pose at or after its stamp has come (held
at most ``HOLD_S`` of log time; then the latest pose stands in), and the first one waits up to
``MOUNT_WAIT_S`` for the mount. Scans older than the first pose received (its pose was sent
before the subscription took) are dropped, not given a later pose. The log is recorded into
``NAME.recording`` beside the output, a chunk is closed every ``flush_every`` seconds (with a
metadata record of the bounds when they grew), and the file is renamed into place when the
recording ends; a kill leaves the recording complete to its last flush, for ``pafart recover``.

    from pafart_tools.live.bridge import bridge
    summary = bridge("ws://robot:8765", "hall.mcap", duration=60)
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError, LogError
from ..logio.contract import Frames
from ..logio.rosmsg import (
    Extent,
    interpolate_pose,
    odometry_frames,
    odometry_pose,
    robot_transforms,
    scan_from_message,
    stamp_ns,
)
from ..logio.validate import scan_problem
from ..logio.writer import LogWriter
from ..types import Pose2D, Scan, Step
from .decode import decoder
from .protocol import SUBPROTOCOLS, Channel, ProtocolError, parse_binary, parse_text, subscribe

__all__ = ["BridgeSummary", "bridge", "recording_path"]

LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")
HOLD_S = 1.0  # of log time: a scan waits this long for a pose after it
MOUNT_WAIT_S = 1.0  # of wall time: the first scan waits this long for /tf_static
POSE_WAIT_S = 5.0  # of wall time after the first scan: no pose by then is an error
_SETTLE_S = 0.3  # the channel list is complete once no advertise came for this long
_POLL_S = 0.1  # how often a stop request is looked at
_NO_MOUNT = Pose2D(0.0, 0.0, 0.0)


@dataclass
class BridgeSummary:
    url: str
    output: Path
    subprotocol: str = ""
    scan_topic: str = ""
    pose_source: str = ""
    mount_source: str = ""
    scans: int = 0  # written
    poses: int = 0  # pose messages received
    messages: int = 0  # message-data frames received on the subscriptions
    malformed: int = 0  # frames or messages that did not decode: skipped
    out_of_order: int = 0  # scans not newer than the last one written: skipped
    unposed: int = 0  # scans older than the first pose, or still waiting for theirs at the end
    seconds: float = 0.0  # of wall time, subscribed
    log_seconds: float = 0.0  # from the first scan written to the last
    lost: str = ""  # why the connection ended early; "" when the bridge ended it


def recording_path(output: str | Path) -> Path:
    """Where a recording into ``output`` is written until it ends."""
    output = Path(output)
    return output.with_name(output.name + ".recording")


def bridge(url: str, output: str | Path, *, scan_topic: str | None = None,
           odom_topic: str | None = None, duration: float | None = None,
           stop: Callable[[], bool] = lambda: False,
           announce: Callable[[str], None] | None = None,
           progress: Callable[[BridgeSummary], None] | None = None,
           connect_timeout: float = 5.0, flush_every: float = 1.0,
           margin: float = 1.0) -> BridgeSummary:
    """Record from the server at ``url`` into ``output`` until ``duration`` seconds have
    passed, ``stop()`` is true (polled ten times a second), Ctrl-C, or the connection ends
    (``summary.lost`` says why; the log holds what came before).

    ``announce(line)`` hears the choices (server, topics, pose source, recording file);
    ``progress(summary)`` is called at every flush.
    """
    if not isinstance(url, str) or not url.startswith(("ws://", "wss://")):
        raise ConfigError(f"{str(url)[:80]}: not a WebSocket address (ws://HOST:PORT)")
    if duration is not None and not 0 < duration <= 1e7:  # NaN too
        raise ConfigError(f"--duration must lie in (0, 1e7] seconds, got {duration}")
    if not 0.05 <= flush_every <= 60:
        raise ConfigError(f"flush_every must lie in [0.05, 60] seconds, got {flush_every}")
    output = Path(output)
    if output.is_dir():
        raise LogError(f"{output}: is a directory; give a file name for the log")
    if not output.parent.is_dir():
        raise LogError(f"{output}: no directory {output.parent} to write it in")
    recording = recording_path(output)
    if recording.exists() or recording.is_symlink():
        raise LogError(f"{recording}: exists (a recording that was cut off?); recover it with "
                       f"`pafart recover {recording} -o LOG.mcap`, or remove it")
    say = announce or (lambda line: None)
    summary = BridgeSummary(url, output)
    ws = _connect(url, connect_timeout)
    try:
        summary.subprotocol = ws.subprotocol
        channels = _advertised(ws, url, connect_timeout, stop)
        session = _Session(url, output, recording, summary, channels, scan_topic, odom_topic,
                           margin)
        ws.send(subscribe(session.subscriptions))
        say(f"connected to {url} ({ws.subprotocol})")
        for line in session.choices:
            say(line)
        say(f"recording into {recording} (if this is killed: `pafart recover {recording} -o "
            f"{output}`)")
        session.run(ws, duration, stop, progress, flush_every)
    finally:
        ws.close()
    return summary


def _connect(url: str, timeout: float):
    from websockets.exceptions import InvalidHandshake, InvalidURI, WebSocketException
    from websockets.sync.client import connect

    try:
        ws = connect(url, subprotocols=list(SUBPROTOCOLS), open_timeout=timeout,
                     max_size=2**26, compression=None)
    except InvalidURI as exc:
        raise ConfigError(f"{url}: not a WebSocket address ({exc})") from None
    except TimeoutError:
        raise LogError(f"{url}: no answer within {timeout:g} s") from None
    except InvalidHandshake as exc:
        raise LogError(f"{url}: not a Foxglove WebSocket server ({exc})") from None
    except (OSError, WebSocketException) as exc:
        why = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        raise LogError(f"{url}: no server there ({why})") from None
    if ws.subprotocol not in SUBPROTOCOLS:
        ws.close()
        raise LogError(f"{url}: the server speaks none of {', '.join(SUBPROTOCOLS)}; is it a "
                       "Foxglove WebSocket server (foxglove_bridge)?")
    return ws


def _advertised(ws, url: str, timeout: float, stop: Callable[[], bool]) -> dict[int, Channel]:
    """The channels the server advertises on connecting, once it has gone quiet."""
    from websockets.exceptions import ConnectionClosed

    channels: dict[int, Channel] = {}
    deadline = time.monotonic() + timeout
    quiet_at = deadline
    while (now := time.monotonic()) < quiet_at:
        if stop():
            raise LogError(f"{url}: stopped before recording began; nothing written")
        try:
            message = ws.recv(timeout=min(quiet_at - now, _POLL_S))
        except TimeoutError:
            continue
        except ConnectionClosed:
            raise LogError(f"{url}: the server closed the connection before advertising "
                           "its channels") from None
        if isinstance(message, str):
            op, value = _text(message, url)
            if op == "advertise":
                channels.update((c.id, c) for c in value)
                quiet_at = min(deadline, time.monotonic() + _SETTLE_S)
            elif op == "unadvertise":
                for cid in value:
                    channels.pop(cid, None)
    return channels


def _text(message: str, url: str):
    try:
        return parse_text(message)
    except ProtocolError as exc:
        raise ProtocolError(f"{url}: {exc}") from None


def _listing(channels: dict[int, Channel]) -> str:
    return ", ".join(sorted(f"{c.topic} ({c.schema_name})" for c in channels.values())) or "none"


def _choose(url: str, channels: dict[int, Channel], types: tuple[str, ...], topic: str | None,
            option: str) -> Channel | None:
    if topic is not None:
        named = [c for c in channels.values() if c.topic == topic]
        if not named:
            raise ConfigError(f"{url}: no channel {topic}; channels: {_listing(channels)}")
        if named[0].type not in types:
            raise ConfigError(f"{url}: {topic} carries {named[0].schema_name}, not {types[0]}")
        return named[0]
    found = [c for c in channels.values() if c.type in types]
    if len(found) > 1:
        raise ConfigError(f"{url}: several {types[0]} channels "
                          f"({', '.join(sorted(c.topic for c in found))}); choose one with "
                          f"{option}")
    return found[0] if found else None


class _Session:
    """The choices made from the advertised channels, and the recording in progress."""

    def __init__(self, url: str, output: Path, recording: Path, summary: BridgeSummary,
                 channels: dict[int, Channel], scan_topic: str | None, odom_topic: str | None,
                 margin: float) -> None:
        self.url, self.output, self.recording = url, output, recording
        self.summary, self.margin = summary, margin
        scan = _choose(url, channels, (LASER_SCAN,), scan_topic, "--scan-topic")
        if scan is None:
            raise LogError(f"{url}: no {LASER_SCAN} channel; channels: {_listing(channels)}")
        odom = _choose(url, channels, (ODOMETRY,), odom_topic, "--odom-topic")
        tf = next((c for c in channels.values() if c.topic == "/tf" and c.type in TF_TYPES),
                  None)
        tf_static = next((c for c in channels.values() if c.topic == "/tf_static"
                          and c.type in TF_TYPES), None)
        if odom is None and tf is None:
            raise LogError(f"{url}: no {ODOMETRY} channel and no /tf for the robot's pose; "
                           f"channels: {_listing(channels)}")
        summary.scan_topic = scan.topic
        summary.pose_source = f"odometry {odom.topic}" if odom else "tf odom→base_link"
        self.choices = [f"scans: {scan.topic} ({scan.schema_name}, {scan.encoding})",
                        f"poses: {summary.pose_source}" + (
                            "" if tf_static else "; no /tf_static: the laser is taken at "
                            "base_link")]
        self.channel_ids = {c.id: c.topic for c in (scan, odom or tf, tf_static) if c}
        chosen = [(c, handle) for c, handle in (
            (scan, self._scan), (odom, self._odometry) if odom else (tf, self._tf),
            (tf_static, self._mount)) if c is not None]
        self._handlers = {k: (decoder(c), handle) for k, (c, handle) in enumerate(chosen, 1)}
        self.subscriptions = {k: c.id for k, (c, _) in enumerate(chosen, 1)}
        self.wait_for_mount = tf_static is not None
        self.pending: deque[Scan] = deque()
        self.pose_t: list[int] = []
        self.pose_xyh: list[tuple[float, float, float]] = []
        self.mounts: dict[str, Pose2D] = {}
        self.frames: tuple[str, str] | None = None  # odom, base
        self.first_scan_wall: float | None = None
        self.writer: LogWriter | None = None
        self.mount = _NO_MOUNT
        self.extent = Extent()
        self.bounds_grew = False
        self.first_stamp = self.last_stamp = -1

    # ---- messages --------------------------------------------------------------------------

    def _scan(self, msg, received: int) -> None:
        stamp = stamp_ns(msg.header) or received
        scan = scan_from_message(msg, stamp)
        if not (len(scan.ranges_m) and scan.angle_increment != 0
                and 0 < scan.range_max < math.inf) or scan_problem(scan) is not None:
            self.summary.malformed += 1
            return
        if self.first_scan_wall is None:
            self.first_scan_wall = time.monotonic()
        self.pending.append(scan)

    def _pose(self, stamp: int, pose: Pose2D, frames: tuple[str, str]) -> None:
        if not all(math.isfinite(v) for v in pose):
            self.summary.malformed += 1
            return
        self.summary.poses += 1
        if self.pose_t and stamp <= self.pose_t[-1]:
            return
        self.frames = self.frames or frames
        self.pose_t.append(stamp)
        self.pose_xyh.append(tuple(pose))

    def _odometry(self, msg, received: int) -> None:
        self._pose(stamp_ns(msg.header) or received, odometry_pose(msg), odometry_frames(msg))

    def _tf(self, msg, received: int) -> None:
        for role, parent, child, stamp, pose in robot_transforms(msg):
            if role == "pose":
                self._pose(stamp or received, pose, (parent, child))
            else:
                self._file_mount(child, pose)

    def _mount(self, msg, received: int) -> None:
        for role, _, child, _, pose in robot_transforms(msg):
            if role == "mount":
                self._file_mount(child, pose)

    def _file_mount(self, child: str, pose: Pose2D) -> None:
        if all(math.isfinite(v) for v in pose):
            self.mounts[child] = pose

    def handle(self, subscription: int, received: int, payload: bytes) -> None:
        entry = self._handlers.get(subscription)
        if entry is None:
            return
        self.summary.messages += 1
        decode, handle = entry
        try:
            message = decode(payload)
        except Exception:  # rosbags raises many kinds on bytes that do not fit the schema
            self.summary.malformed += 1
            return
        try:
            handle(message, received)
        except (AttributeError, TypeError, ValueError, OverflowError):  # a schema without
            self.summary.malformed += 1  # the fields the standard type has

    # ---- writing ---------------------------------------------------------------------------

    def drain(self, final: bool = False) -> None:
        """Write every scan whose pose is known. ``final``: the recording ends, so the scans
        after the last pose are dropped (their poses were still on the way: every step kept
        is whole, as ``recover`` keeps them)."""
        while self.pending:
            scan = self.pending[0]
            waited = time.monotonic() - (self.first_scan_wall or time.monotonic())
            if self.writer is None and self.wait_for_mount and not final and \
                    scan.frame_id not in self.mounts and waited < MOUNT_WAIT_S:
                return
            if not self.pose_t or (final and self.pose_t[-1] < scan.stamp_ns):
                if final:
                    self.summary.unposed += len(self.pending)
                    self.pending.clear()
                elif waited > POSE_WAIT_S:
                    raise LogError(f"{self.url}: no pose ({self.summary.pose_source}) within "
                                   f"{POSE_WAIT_S:g} s of the first scan")
                return
            held = self.pending[-1].stamp_ns - scan.stamp_ns
            if not (final or self.pose_t[-1] >= scan.stamp_ns or held > HOLD_S * 1e9):
                return
            self.pending.popleft()
            if scan.stamp_ns < self.pose_t[0] and self.writer is None:
                self.summary.unposed += 1  # its pose came before we subscribed: no guessing
                continue
            self._write(scan, interpolate_pose(np.asarray(self.pose_t),
                                               np.asarray(self.pose_xyh), scan.stamp_ns))
            self._forget_poses_before(scan.stamp_ns)

    def _forget_poses_before(self, stamp: int) -> None:
        k = int(np.searchsorted(self.pose_t, stamp)) - 1
        if k > 0:
            del self.pose_t[:k], self.pose_xyh[:k]

    def _write(self, scan: Scan, robot: Pose2D) -> None:
        if scan.stamp_ns <= self.last_stamp:
            self.summary.out_of_order += 1
            return
        if self.writer is None:
            self._open(scan, robot)
        else:
            self.bounds_grew |= self.extent.add(scan, robot, self.mount)
        self.writer.write_step(Step(scan.stamp_ns, scan, None, robot, None))
        if self.first_stamp < 0:
            self.first_stamp = scan.stamp_ns
        self.last_stamp = scan.stamp_ns
        self.summary.scans += 1
        self.summary.log_seconds = (self.last_stamp - self.first_stamp) / 1e9

    def _open(self, scan: Scan, robot: Pose2D) -> None:
        """The log, at its first scan: the mount and the bounds so far go in its metadata."""
        frame = scan.frame_id
        self.mount = self.mounts.get(frame, _NO_MOUNT)
        self.summary.mount_source = (f"/tf_static base→{frame}" if frame in self.mounts
                                     else "none: the laser is at base_link")
        self.extent.add(scan, robot, self.mount)
        frames = Frames("map", *(self.frames or ("odom", "base_link")), frame)
        meta = {"source": "bridge", "source_url": self.url,
                "subprotocol": self.summary.subprotocol, "pose_source": self.summary.pose_source,
                "scan_topic": self.summary.scan_topic, "world_bounds": self.extent.bounds(
                    self.margin),
                "laser": {"mount": list(self.mount), "frame_id": frame,
                          "max_range": scan.range_max},
                "frames": frames._asdict()}
        self.writer = LogWriter(self.output, meta, laser_mount=self.mount, frames=frames,
                                recording=self.recording).open()
        self.writer.write_static_tf(scan.stamp_ns, map_to_odom=True)

    def flush(self) -> None:
        if self.writer is None:
            return
        if self.bounds_grew:
            self.writer.update_metadata({"world_bounds": self.extent.bounds(self.margin)})
            self.bounds_grew = False
        self.writer.flush()

    # ---- the loop --------------------------------------------------------------------------

    def run(self, ws, duration: float | None, stop: Callable[[], bool],
            progress: Callable[[BridgeSummary], None] | None, flush_every: float) -> None:
        try:
            self._receive(ws, duration, stop, progress, flush_every)
            self.drain(final=True)
            if self.writer is None:
                raise LogError(f"{self.url}: no usable scan on {self.summary.scan_topic} in "
                               f"{self.summary.seconds:.1f} s" + (
                                   f" ({self.summary.lost})" if self.summary.lost else "")
                               + "; nothing written")
            self.flush()
            self.writer.close()
        except OSError as exc:
            if self.writer is None:
                raise
            self.writer.abort()
            raise LogError(f"{self.recording}: recording stopped ({exc.strerror or exc}); what "
                           f"was flushed is kept: `pafart recover {self.recording} -o "
                           f"{self.output}`") from None
        except BaseException:
            if self.writer is not None:
                self.writer.abort()  # the recording file stays, for `pafart recover`
            raise

    def _receive(self, ws, duration, stop, progress, flush_every) -> None:
        from websockets.exceptions import ConnectionClosed

        start = time.monotonic()
        end = math.inf if duration is None else start + duration
        next_flush = start + flush_every
        summary = self.summary
        while True:
            now = time.monotonic()
            summary.seconds = now - start
            if now >= end or stop():
                return
            if now >= next_flush:
                self.drain()
                self.flush()
                if progress is not None:
                    progress(summary)
                next_flush = now + flush_every
            try:
                message = ws.recv(timeout=max(0.0, min(next_flush, end, now + _POLL_S) - now))
            except TimeoutError:
                continue
            except KeyboardInterrupt:
                return
            except ConnectionClosed as exc:
                code = exc.rcvd.code if exc.rcvd is not None else "no close frame"
                summary.lost = f"the server closed the connection ({code})"
                return
            if isinstance(message, str):
                try:
                    op, value = parse_text(message)
                except ProtocolError:
                    summary.malformed += 1
                    continue
                if op == "unadvertise" and (gone := [self.channel_ids[c] for c in value
                                                     if c in self.channel_ids]):
                    summary.lost = f"the server stopped advertising {', '.join(gone)}"
                    return
                continue
            try:
                frame = parse_binary(message)
            except ProtocolError:
                summary.malformed += 1
                continue
            if frame is not None:
                self.handle(frame[0], frame[1], bytes(frame[2]))
                self.drain()
