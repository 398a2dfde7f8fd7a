"""`recover`: a log cut off mid-write (a killed recorder, a full disk, a lost connection) into
a valid, indexed log holding everything complete in it (the role of ``mcap recover``).

The cut file is read record by record from the start. A chunk is kept only whole and with a
valid CRC; schemas, channels, metadata and messages outside chunks are kept as they come. The
first incomplete or damaged record ends the reading: everything after it is lost. A time
step's messages (scan, odometry, tf, truth) share one stamp, and the cut may fall between them,
so the messages of the last stamp read are dropped: every step kept is whole.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

from ..errors import LogError
from ..inputs import regular_file
from .writer import LogWriter

__all__ = ["RecoverSummary", "recover_log"]


@dataclass
class RecoverSummary:
    messages: int = 0
    channels: int = 0
    kept_bytes: int = 0  # of the input, up to the end of the last record kept
    input_bytes: int = 0
    damaged_chunks: int = 0  # complete but with a wrong CRC: skipped
    dropped: int = 0  # messages of the last stamp of a cut log (its step may be partial)
    stopped: str = ""  # why the reading ended early ("" when the input was complete)


def recover_log(partial: str | Path, output: str | Path) -> RecoverSummary:
    """Write ``output`` from the complete records of ``partial``; ``partial`` is not changed."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
    from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

    partial, output = Path(partial), Path(output)
    regular_file(partial, LogError)
    if partial.resolve() == output.resolve():
        raise LogError(f"{output}: recover into a new file, not over the damaged one")
    summary = RecoverSummary(input_bytes=partial.stat().st_size)
    with open(partial, "rb") as f:
        if f.read(8) != b"\x89MCAP0\r\n":
            raise LogError(f"{partial}: not an MCAP file (no MCAP magic); nothing to recover")
        f.seek(0)
        reader = StreamReader(f, emit_chunks=True, record_size_limit=summary.input_bytes)
        with LogWriter(output, None) as log:
            writer = log.mcap_writer
            schemas: dict[int, int] = {}
            channels: dict[int, int] = {}
            step: list = []  # the messages of the latest stamp, held until a later one comes

            def flush() -> None:
                for m in step:
                    writer.add_message(channels[m.channel_id], m.log_time, m.data,
                                       m.publish_time, m.sequence)
                summary.messages += len(step)
                step.clear()

            def copy(record) -> None:
                if isinstance(record, Schema):
                    schemas[record.id] = writer.register_schema(record.name, record.encoding,
                                                                record.data)
                elif isinstance(record, Channel):
                    if record.id not in channels:
                        channels[record.id] = writer.register_channel(
                            record.topic, record.message_encoding,
                            schemas.get(record.schema_id, 0), record.metadata)
                        summary.channels += 1
                elif isinstance(record, Message) and record.channel_id in channels:
                    if step and record.log_time > step[-1].log_time:
                        flush()
                    step.append(record)
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, record.metadata)

            try:
                for record in reader.records:
                    if isinstance(record, Footer):
                        break
                    if isinstance(record, Chunk):
                        try:
                            inner = breakup_chunk(record, validate_crc=True)
                        except (CRCValidationError, McapError, ValueError, RuntimeError,
                                struct.error):  # a wrong CRC, or data lz4 cannot decompress
                            summary.damaged_chunks += 1
                            continue
                        for item in inner:
                            copy(item)
                    elif not isinstance(record, Header):
                        copy(record)
                    summary.kept_bytes = f.tell()
            except (McapError, EOFError, struct.error):
                summary.stopped = f"the file ends or breaks inside a record after byte " \
                                  f"{summary.kept_bytes}"
            except (ValueError, KeyError, OSError, MemoryError) as exc:
                summary.stopped = f"{type(exc).__name__}: {str(exc)[:80]}".rstrip(": ")
            if not summary.stopped:
                flush()  # a complete log: its last step is whole
            summary.dropped = len(step)
            if summary.messages == 0:
                raise LogError(f"{partial}: no complete message to recover "
                               f"({summary.stopped or 'the log is empty'})")
    return summary
