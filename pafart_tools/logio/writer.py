"""Write ``log.mcap``: ROS 2 MCAP (profile ros2, cdr messages, ros2msg schemas), atomically.

Chunks are LZ4-compressed: about 25 % larger than zstd on our logs and faster both ways
(CARMEN import 22k against 19k scans/s here).

The file is written under a temporary name beside the target and renamed only when ``close``
succeeds; an exception inside the ``with`` block leaves nothing behind. A live recording names
its own partial (``recording=``): a kill leaves it, complete up to the last ``flush``, for
``pafart recover``.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..atomic import is_special, temp_file
from ..errors import LogError
from ..types import Event, PartitionCells, Plan, Pose2D, Step, StepBatch, WorldUpdate
from . import codecs
from . import contract as c

__all__ = ["LogWriter"]

_NO_OFFSET = Pose2D(0.0, 0.0, 0.0)


class LogWriter:
    """``with LogWriter(path, metadata) as log: log.write_step(step) ...``

    Replaces an existing file (atomically) unless ``overwrite=False``; metadata values are
    JSON-encoded into the ``pafart`` metadata record next to ``format_version`` (no record with
    ``metadata=None``, for a copy that brings its own; ``update_metadata`` adds a later record
    whose keys win).

    ``recording``: write there instead of a hidden temporary file, and never remove it on an
    error; it must not exist yet (an earlier recording that was killed is never replaced).

    ``engine``: ``"mcap"`` (the mcap package's writer; ``write_batch`` adds a batch's messages
    to the chunk in bulk) or ``"sdk"`` (foxglove-sdk's, in Rust: several times faster per
    message, for logs written step by step; its messages' sequence numbers and publish times
    are its own, and its header names it as the library).
    ``chunk_size``: bytes of messages per chunk before compression (None: the engine's own,
    1 MB for mcap's). ``compression_level``: zstd's level, with the sdk engine (0: its default;
    a bundle's map.mcap takes 9, see mapfile).
    """

    def __init__(self, path: str | Path, metadata: dict[str, Any] | None, *, overwrite: bool = True,
                 laser_mount: Pose2D = _NO_OFFSET, frames: c.Frames = c.Frames(),  # noqa: B008
                 compression: str = "lz4", recording: str | Path | None = None,
                 engine: str = "mcap", chunk_size: int | None = None,
                 compression_level: int = 0) -> None:
        if engine not in ("mcap", "sdk"):
            raise ValueError(f"engine must be mcap or sdk, got {engine!r}")
        self.path = Path(path)
        self._engine = engine
        self._recording = None if recording is None else Path(recording)
        self.frames = frames
        self._metadata = metadata
        self._overwrite = overwrite
        self._mount = laser_mount
        self._compression = compression  # "lz4" (fast, the logs) or "zstd" (small)
        self._chunk_size = chunk_size
        self._compression_level = compression_level
        self._file = None
        self._tmp: Path | None = None
        self._writer = None
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = {}

    # ---- lifetime --------------------------------------------------------------------------

    def open(self) -> LogWriter:
        from mcap.writer import CompressionType

        if self._writer is not None:
            raise LogError(f"{self.path}: writer is already open")
        if self.path.is_dir():
            raise LogError(f"{self.path}: is a directory; give a file name for the log")
        if self.path.exists() and not self._overwrite:
            raise LogError(f"{self.path}: exists; choose another output or allow overwriting")
        try:
            if is_special(self.path):  # /dev/null, a FIFO: written through, never replaced
                self._file, self._tmp = _Unseekable(open(self.path, "wb")), None  # noqa: SIM115
            elif self._recording is not None:
                self._tmp = self._recording
                self._file = os.fdopen(os.open(self._tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL,
                                               0o666), "wb")
            else:
                fd, self._tmp = temp_file(self.path)
                self._file = os.fdopen(fd, "wb")
        except OSError as exc:
            self.abort()
            raise LogError(f"{self.path}: cannot write here: {exc.strerror or exc}") from None
        except BaseException:  # Ctrl-C or SIGTERM as the file appeared: __exit__ will not run
            self.abort()
            raise
        try:  # a failure here is before __enter__ returns: __exit__ would not clean up
            if self._engine == "sdk" and not isinstance(self._file, _Unseekable):
                self._writer = _SdkWriter(self._file, self._compression, self._chunk_size,
                                          self._compression_level)
            else:
                self._writer = _bulk_writer_class()(
                    self._file, chunk_size=self._chunk_size or 1 << 20,
                    compression=CompressionType[self._compression.upper()])
            self._writer.start(profile="ros2", library=f"pafart-tools {__version__}")
            if self._metadata is not None:  # None: the caller copies a log's own record
                self.update_metadata(self._metadata)
        except BaseException:
            self.abort()
            raise
        return self

    def close(self) -> None:
        """Finish the MCAP summary and move the file into place."""
        if self._writer is None:
            return
        try:
            self._writer.finish()
            self._file.close()
            if self._tmp is not None:
                os.replace(self._tmp, self.path)
        except OSError as exc:
            self.abort()
            raise LogError(f"{self.path}: cannot write: {exc.strerror or exc}") from None
        except BaseException:  # interrupted while finishing: no half-written log is left
            self.abort()
            raise
        self._writer = None

    def abort(self) -> None:
        """Drop the partial file (a recording's is kept, for ``pafart recover``)."""
        if isinstance(self._writer, _SdkWriter):
            self._writer.abandon()
        if self._file is not None and not self._file.closed:
            with contextlib.suppress(OSError):  # a disk that failed a write may fail the flush
                self._file.close()
        if self._tmp is not None and self._tmp.exists() and self._tmp != self._recording:
            self._tmp.unlink()
        self._writer = None

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the system: a process killed
        after this loses nothing written before it."""
        self.mcap_writer.flush()

    def update_metadata(self, metadata: dict[str, Any]) -> None:
        """Another ``pafart`` metadata record; a reader merges them in file order."""
        meta = {"format_version": str(c.FORMAT_VERSION), "tool_version": __version__}
        meta.update({k: v if isinstance(v, str) else json.dumps(v) for k, v in metadata.items()})
        self.mcap_writer.add_metadata(c.METADATA_NAME, meta)

    def __enter__(self) -> LogWriter:
        return self.open()

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    @property
    def mcap_writer(self):
        """The underlying ``mcap.writer.Writer``, for copying records as they are."""
        if self._writer is None:
            raise LogError(f"{self.path}: write before open()")
        return self._writer

    # ---- records ---------------------------------------------------------------------------

    def _register(self, topic: str, typename: str | None = None) -> int:
        if self._writer is None:
            raise LogError(f"{self.path}: write before open()")
        typename = typename or c.TOPIC_TYPES[topic]
        schema = self._writer.register_schema(typename, "ros2msg",
                                              codecs.msgdef(typename).encode())
        channel = self._writer.register_channel(topic, "cdr", schema)
        self._channels[topic] = channel
        self._sequence[channel] = 0
        return channel

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._register(topic)
        sequence = self._sequence[channel]
        self._sequence[channel] = sequence + 1
        self._writer.add_message(channel, stamp_ns, data, stamp_ns, sequence)

    def write_raw(self, topic: str, typename: str, stamp_ns: int, data: bytes) -> None:
        """A CDR message of any type on any topic (e.g. a bundle's /map/fars)."""
        if topic not in self._channels:
            self._register(topic, typename)
        self.write(topic, stamp_ns, data)

    def write_static_tf(self, stamp_ns: int = 0, map_to_odom: bool = False) -> None:
        """The laser mount; with ``map_to_odom`` also an identity map → odom, for logs whose
        poses are their map's frame (imports: a learned map drawn in ``map`` lines up)."""
        f = self.frames
        transforms = [(f.base, f.laser, self._mount)]
        if map_to_odom:
            transforms.insert(0, (f.map, f.odom, _NO_OFFSET))
        self.write(c.TF_STATIC, stamp_ns, codecs.encode_tf(stamp_ns, transforms))

    def write_step(self, step: Step) -> None:
        """Laser, IR, odometry, tf and ground-truth pose, all at the step's stamp."""
        t = step.stamp_ns
        if step.laser is not None:
            self.write(c.SCAN, t, codecs.encode_laser_scan(step.laser))
        if step.ir is not None:
            self.write(c.IR, t, codecs.encode_laser_scan(step.ir))
        if step.odom is not None:
            f = self.frames
            self.write(c.ODOM, t, codecs.encode_odometry(t, step.odom, f.odom, f.base))
            transforms = [(f.odom, f.base, step.odom)]
            if step.truth is not None:
                transforms.insert(0, (f.map, f.odom, _map_to_odom(step.truth, step.odom)))
            self.write(c.TF, t, codecs.encode_tf(t, transforms))
        if step.truth is not None:
            self.write(c.TRUTH_POSE, t, codecs.encode_pose_stamped(t, step.truth, self.frames.map))

    def write_batch(self, batch: StepBatch) -> None:
        """``write_step`` for every step of a batch, encoding in bulk."""
        stamps = batch.stamps_ns
        streams = [(c.SCAN, codecs.encode_laser_scans(batch.laser_template, stamps, batch.laser))]
        if batch.ir_template is not None:
            streams.append((c.IR, codecs.encode_laser_scans(batch.ir_template, stamps, batch.ir)))
        if batch.truth is None:
            odom, tf = codecs.encode_odometry_many(stamps, batch.odom)
            streams += [(c.ODOM, odom), (c.TF, tf)]
        else:
            odom, tf, truth = codecs.encode_motion(stamps, batch.truth, batch.odom)
            streams += [(c.ODOM, odom), (c.TF, tf), (c.TRUTH_POSE, truth)]
        for topic, _ in streams:
            if topic not in self._channels:
                self._register(topic)
        channels = [self._channels[topic] for topic, _ in streams]
        sequence = self._sequence
        add_rows = getattr(self._writer, "add_rows", None)
        if add_rows is not None:
            add_rows(channels, [sequence[c] for c in channels], stamps, [m for _, m in streams])
            for channel in channels:
                sequence[channel] += len(stamps)
            return
        add = self._writer.add_message
        for k, stamp in enumerate(stamps.tolist()):
            for channel, (_, messages) in zip(channels, streams, strict=True):
                add(channel, stamp, messages[k].tobytes(), stamp, sequence[channel])
                sequence[channel] += 1

    def write_world(self, update: WorldUpdate) -> None:
        self.write(c.TRUTH_WORLD, update.stamp_ns, _world_markers(update))

    def write_event(self, event: Event) -> None:
        ts = codecs.typestore()
        text = json.dumps({"kind": event.kind, **event.data}, sort_keys=True)
        self.write(c.EVENTS, event.stamp_ns,
                   codecs.serialize(ts.types["std_msgs/msg/String"](data=text),
                                    "std_msgs/msg/String"))

    def write_plan(self, plan: Plan) -> None:
        T = codecs.typestore().types
        sec, nsec = divmod(plan.stamp_ns, 1_000_000_000)
        header = T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id="map")
        still = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        poses = [T["geometry_msgs/msg/PoseStamped"](header=header, pose=T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
            orientation=still)) for x, y in np.asarray(plan.path).reshape(-1, 2)]
        message = T["nav_msgs/msg/Path"](header=header, poses=poses)
        self.write(c.PLAN, plan.stamp_ns, codecs.serialize(message, "nav_msgs/msg/Path"))

    def write_partition(self, partition: PartitionCells) -> None:
        self.write(c.PARTITION, partition.stamp_ns, codecs.encode_triangle_marker(
            partition.stamp_ns, "map", "partition", 0, codecs.box_outlines(partition.cells),
            (0.4, 0.4, 0.4, 0.8), marker_type=codecs.LINE_LIST))

    def write_record(self, record) -> None:
        if isinstance(record, Plan):
            self.write_plan(record)
        elif isinstance(record, PartitionCells):
            self.write_partition(record)
        elif isinstance(record, StepBatch):
            self.write_batch(record)
        elif isinstance(record, Step):
            self.write_step(record)
        elif isinstance(record, WorldUpdate):
            self.write_world(record)
        else:
            self.write_event(record)


@functools.cache
def _bulk_writer_class() -> type:
    """mcap's Writer with ``add_rows`` (mcap is imported when a log is first written)."""
    from mcap.writer import Writer

    class BulkWriter(Writer):
        """mcap's Writer, with rows of messages added to the chunk in bulk.

        Why: ``add_message`` builds a record object and writes it field by field, about 5 µs a
        message here, and a recorded step is five messages; ``add_rows`` builds a batch's
        records with numpy, one array operation per field (bench/bench_record.py shows it).
        The chunks, message indexes and summary are mcap's own: it works on mcap 1's Writer
        internals (its chunk builder and statistics; pyproject.toml keeps mcap below 2), and
        tests/test_logio.py's round trips read every message back through mcap and rosbags.
        """

        def add_rows(self, channels: list[int], first_sequences: list[int], stamps: np.ndarray,
                     streams: list[np.ndarray]) -> None:
            """Row k: message k of each stream (a row of bytes) on its channel at
            ``stamps[k]`` (log and publish time), sequences counting up from
            ``first_sequences``, in row order; a chunk is closed where the next row would take
            it past the chunk size."""
            rows = len(stamps)
            if not rows:
                return
            sizes = [messages.shape[1] for messages in streams]
            width = sum(_MESSAGE_HEADER.itemsize + size for size in sizes)
            block = np.empty((rows, width), dtype=np.uint8)
            stamps = np.asarray(stamps, dtype="<u8")
            at = 0
            for channel, first, size, messages in zip(channels, first_sequences, sizes, streams,
                                                       strict=True):
                header = np.empty(rows, dtype=_MESSAGE_HEADER)
                header["opcode"] = 0x05
                header["length"] = _MESSAGE_HEADER.itemsize - 9 + size
                header["channel"] = channel
                header["sequence"] = (first + np.arange(rows)) & 0xFFFFFFFF
                header["log_time"] = header["publish_time"] = stamps
                block[:, at:at + _MESSAGE_HEADER.itemsize] = header.view(np.uint8).reshape(
                    rows, -1)
                data = at + _MESSAGE_HEADER.itemsize
                block[:, data:data + size] = messages
                at = data + size
            starts = np.cumsum([0] + [_MESSAGE_HEADER.itemsize + size for size in sizes[:-1]])
            done = 0
            while done < rows:
                builder = self._Writer__chunk_builder
                room = max(1, (self._Writer__chunk_size - builder.count) // width)
                part = slice(done, min(rows, done + room))
                self._add_block(builder, channels, stamps[part], block[part], starts)
                done = part.stop
                if builder.count + width > self._Writer__chunk_size:
                    self._Writer__finalize_chunk()

        def _add_block(self, builder, channels: list[int], stamps: np.ndarray,
                       block: np.ndarray, starts: np.ndarray) -> None:
            """Rows of records into the chunk in progress, with their index entries and the
            statistics ``add_message`` would have kept."""
            rows, width = block.shape
            base = builder.count
            builder.record_writer.write(np.ascontiguousarray(block).data)
            start, end = int(stamps.min()), int(stamps.max())
            stats = self._Writer__statistics
            for counter, empty in ((builder, builder.num_messages == 0),
                                   (stats, stats.message_count == 0)):
                counter.message_start_time = start if empty else min(counter.message_start_time,
                                                                      start)
                counter.message_end_time = max(counter.message_end_time, end)
            builder.num_messages += rows * len(channels)
            stats.message_count += rows * len(channels)
            row_starts = base + width * np.arange(rows, dtype=np.uint64)
            for channel, offset in zip(channels, starts.tolist(), strict=True):
                stats.channel_message_counts[channel] += rows
                index = builder.message_indices.get(channel)
                if index is None:
                    index = builder.message_indices[channel] = _message_index_class()(
                        channel_id=channel, records=[])
                if not hasattr(index, "add_block"):  # mcap's own, for a message added alone
                    index.records.extend(zip(stamps.tolist(), (row_starts + offset).tolist(),
                                             strict=True))
                else:
                    index.add_block(stamps, row_starts + np.uint64(offset))

    return BulkWriter


@functools.cache
def _message_index_class() -> type:
    """mcap's MessageIndex, written with one array operation: mcap's writes two integers
    per message, which took more time than the batch's messages themselves."""
    from mcap.opcode import Opcode
    from mcap.records import MessageIndex

    class BulkMessageIndex(MessageIndex):
        def add_block(self, stamps: np.ndarray, offsets: np.ndarray) -> None:
            self.__dict__.setdefault("blocks", []).append(np.column_stack([stamps, offsets]))

        def write(self, stream) -> None:
            parts = [*self.__dict__.get("blocks", []),
                     np.asarray(self.records, dtype="<u8").reshape(-1, 2)]  # add_message's
            entries = np.concatenate(parts).astype("<u8")
            entries = entries[np.argsort(entries[:, 1], kind="stable")]  # in file order
            stream.start_record(Opcode.MESSAGE_INDEX)
            stream.write2(self.channel_id)
            stream.write4(entries.nbytes)
            stream.write(entries.tobytes())
            stream.finish_record()

    return BulkMessageIndex


# opcode, record length, channel id, sequence, log time, publish time: a Message record's start
_MESSAGE_HEADER = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel", "<u2"),
                            ("sequence", "<u4"), ("log_time", "<u8"), ("publish_time", "<u8")])


class _KeptError:
    """The file the SDK writes through, keeping the first error the system gave: the SDK
    itself only logs a failed write and fails at close, without the system's reason."""

    def __init__(self, f) -> None:
        self._f, self.error = f, None

    def write(self, data) -> int:
        try:
            return self._f.write(data)
        except OSError as exc:
            self.error = self.error or exc
            raise

    def seek(self, offset: int, whence: int = 0) -> int:
        return self._f.seek(offset, whence)

    def flush(self) -> None:
        self._f.flush()


class _SdkWriter:
    """The calls LogWriter makes of ``mcap.writer.Writer``, on foxglove-sdk's MCAP writer.

    Why: ``record`` spent 75 % of its time in mcap's pure-Python ``add_message`` (1.17 of
    1.57 s for 6,800 scans, five messages each); the SDK's took the same messages at 235k
    against mcap's 45k per second here (bench/bench_record.py shows the whole effect).
    """

    def __init__(self, f, compression: str, chunk_size: int | None = None,
                 compression_level: int = 0) -> None:
        import logging

        import foxglove
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        # its failed writes are reported here, by the kept error, not as log lines on stderr
        logger = logging.getLogger("foxglove")
        if not any(isinstance(h, logging.NullHandler) for h in logger.handlers):
            logger.addHandler(logging.NullHandler())
        self._stream = _KeptError(f)
        self._context = foxglove.Context()
        # zstd in one thread: the same bytes whatever the machine's cores
        options = MCAPWriteOptions(compression=getattr(MCAPCompression, compression.title()),
                                   profile="ros2", compression_level=compression_level,
                                   compression_threads=0,
                                   **({} if chunk_size is None else {"chunk_size": chunk_size}))
        self._writer = self._call(foxglove.open_mcap, self._stream, context=self._context,
                                  writer_options=options)
        self._schemas: dict[int, Any] = {}
        self._channels: dict[int, Any] = {}

    def _call(self, fn, *args, **kwargs):
        """``fn`` with the system's own error where the SDK raises its RuntimeError."""
        try:
            result = fn(*args, **kwargs)
        except RuntimeError as exc:
            self._check()
            raise OSError(f"the MCAP writer failed: {str(exc)[:120]}") from None
        self._check()
        return result

    def _check(self) -> None:
        if self._stream.error is not None:
            raise self._stream.error

    def start(self, profile: str, library: str) -> None:
        """The profile is set at open; the SDK names itself as the library."""

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        from foxglove import Schema

        self._schemas[len(self._schemas) + 1] = Schema(name=name, encoding=encoding, data=data)
        return len(self._schemas)

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        # the context's own constructor: foxglove.Channel would also file the channel in a
        # process-wide table that is never emptied
        channel = self._context._create_channel(topic, message_encoding=message_encoding,
                                                schema=self._schemas.get(schema_id),
                                                metadata=metadata)
        self._channels[channel.id()] = channel
        return channel.id()

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        self._channels[channel_id].log(data, log_time, None)
        if self._stream.error is not None:
            raise self._stream.error

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._call(self._writer.write_metadata, name, data)

    def flush(self) -> None:
        self._call(self._writer.flush)

    def finish(self) -> None:
        self._call(self._writer.close)

    def abandon(self) -> None:
        with contextlib.suppress(Exception):  # the file is dropped: how it ends is moot
            self._writer.close()


class _Unseekable:
    """A pipe or device as the MCAP writer's stream: it asks ``tell()`` for record offsets,
    which a pipe cannot answer, so the bytes written are counted."""

    def __init__(self, f) -> None:
        self._f, self._written = f, 0

    def write(self, data) -> int:
        n = self._f.write(data)
        self._written += n
        return n

    def tell(self) -> int:
        return self._written

    @property
    def closed(self) -> bool:
        return self._f.closed

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        self._f.close()


def _map_to_odom(truth: Pose2D, odom: Pose2D) -> Pose2D:
    """T_map_odom = T_map_base · T_odom_base⁻¹."""
    dtheta = truth.theta - odom.theta
    if not math.isfinite(dtheta):  # written as NaN, which a reader refuses
        return Pose2D(math.nan, math.nan, math.nan)
    c, s = math.cos(dtheta), math.sin(dtheta)
    return Pose2D(truth.x - (c * odom.x - s * odom.y), truth.y - (s * odom.x + c * odom.y),
                  math.atan2(s, c))


def _world_markers(update: WorldUpdate) -> bytes:
    ts = codecs.typestore()
    T = ts.types
    sec, nsec = divmod(update.stamp_ns, 1_000_000_000)
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec,
                                                                              nanosec=nsec),
                                      frame_id="map")
    marker_type = T["visualization_msgs/msg/Marker"]

    def marker(ns: str, rect, action: int):
        x0, y0, x1, y1 = rect
        h = c.OBSTACLE_HEIGHT_M
        return marker_type(
            header=header, ns=ns, id=0, type=marker_type.CUBE, action=action,
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=(x0 + x1) / 2, y=(y0 + y1) / 2, z=h / 2),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
            scale=T["geometry_msgs/msg/Vector3"](x=x1 - x0, y=y1 - y0, z=h),
            color=T["std_msgs/msg/ColorRGBA"](r=0.5, g=0.5, b=0.5, a=1.0),
            lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
            frame_locked=False, points=[], colors=[], texture_resource="",
            texture=T["sensor_msgs/msg/CompressedImage"](
                header=header, format="", data=np.zeros(0, dtype=np.uint8)),
            uv_coordinates=[], text=json.dumps({"id": ns, "rect": list(rect)}), mesh_resource="",
            mesh_file=T["visualization_msgs/msg/MeshFile"](
                filename="", data=np.zeros(0, dtype=np.uint8)),
            mesh_use_embedded_materials=False,
        )

    markers = [marker(oid, (0, 0, 0, 0), marker_type.DELETE) for oid in update.removed]
    markers += [marker(oid, rect, marker_type.ADD) for oid, rect in update.added.items()]
    message = T["visualization_msgs/msg/MarkerArray"](markers=markers)
    return codecs.serialize(message, "visualization_msgs/msg/MarkerArray")
