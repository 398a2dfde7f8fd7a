"""`pafart bridge`."""

from __future__ import annotations

import signal
from contextlib import contextmanager
from pathlib import Path

import click

from pafart_tools.errors import LogError
from pafart_tools.live.bridge import BridgeSummary, bridge


@contextmanager
def _stop_on_signals():
    """Ctrl-C and SIGTERM end the recording (the log is closed whole), not the process."""
    stopped: list[int] = []
    previous = {s: signal.signal(s, lambda signum, frame: stopped.append(signum))
                for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield lambda: bool(stopped)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _status(summary: BridgeSummary) -> None:
    stream = click.get_text_stream("stderr")
    if stream.isatty():
        stream.write(f"\rrecording: {summary.scans} scans, {summary.log_seconds:.1f} s of log, "
                     f"{summary.seconds:.0f} s ")
        stream.flush()


@click.command("bridge")
@click.argument("url", metavar="ws://HOST:PORT")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Log to write (MCAP); recorded into OUTPUT.recording until the end.")
@click.option("--scan-topic", default=None, help="LaserScan topic (default: the only one).")
@click.option("--odom-topic", default=None,
              help="Odometry topic (default: the only one; with none, /tf odom→base_link).")
@click.option("--duration", type=float, default=None, metavar="S",
              help="Stop after S seconds (default: at Ctrl-C or SIGTERM).")
@click.option("--timeout", "connect_timeout", type=float, default=5.0, show_default=True,
              metavar="S", help="Seconds to wait for the server and its channel list.")
def bridge_command(url: str, output: Path, scan_topic: str | None, odom_topic: str | None,
                   duration: float | None, connect_timeout: float) -> None:
    """Record a running robot into a log over the Foxglove WebSocket protocol.

    URL is a foxglove_bridge (ROS 1 or ROS 2) or a foxglove-sdk server. The bridge subscribes
    to the LaserScan and Odometry channels (or /tf odom→base_link) and /tf_static, and writes
    the same log as `pafart import rosbag`. It runs until --duration, Ctrl-C or SIGTERM, then
    closes a valid, indexed log; chunks are flushed every second, so a killed bridge leaves
    OUTPUT.recording for `pafart recover`.
    """
    if not 0.1 <= connect_timeout <= 600:  # NaN too
        raise click.BadParameter(f"must lie in [0.1, 600] seconds, got {connect_timeout}",
                                 param_hint="--timeout")
    with _stop_on_signals() as stop:
        s = bridge(url, output, scan_topic=scan_topic, odom_topic=odom_topic, duration=duration,
                   stop=stop, connect_timeout=connect_timeout, progress=_status,
                   announce=lambda line: click.echo(f"pafart bridge: {line}", err=True))
    if click.get_text_stream("stderr").isatty():
        click.echo("", err=True)
    skipped = [f"{n} {what}" for n, what in ((s.malformed, "malformed"),
                                            (s.out_of_order, "out of order"),
                                            (s.unposed, "without a pose")) if n]
    click.echo(f"Wrote {output}: {s.scans} scans ({s.log_seconds:.1f} s of log) from "
               f"{s.scan_topic}, poses from {s.pose_source}, laser mount "
               f"{s.mount_source}; {s.messages} messages in {s.seconds:.1f} s"
               + (f"; skipped {', '.join(skipped)}" if skipped else "") + ".")
    if s.lost:
        raise LogError(f"{url}: connection lost: {s.lost}; the {s.scans} scans before it are "
                       f"kept in {output}")
