"""`pafart import carmen` and `pafart import rosbag`."""

from __future__ import annotations

from pathlib import Path

import click

from pafart_tools.logio.carmen import DEFAULT_MAX_RANGE, import_carmen
from pafart_tools.logio.rosbag import import_rosbag
from pafart_tools.types import Pose2D

from .progress import fraction_bar


@click.group("import")
def import_group() -> None:
    """Convert robot logs (CARMEN, ROS 1 and ROS 2 bags) into pafart logs (ROS 2 MCAP)."""


_OUTPUT = click.option("-o", "--output", required=True,
                       type=click.Path(dir_okay=False, path_type=Path),
                       help="Log to write (MCAP); written atomically.")


@import_group.command("carmen")
@click.argument("file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@_OUTPUT
@click.option("--max-range", type=float, default=None,
              help=f"Ranges at or beyond this (m) are no-returns (default: the log's PARAM "
                   f"robot_front_laser_max, else {DEFAULT_MAX_RANGE:g}).")
def carmen_command(file: Path, output: Path, max_range: float) -> None:
    """Import a CARMEN log (.clf/.log, gzipped or not)."""
    with fraction_bar(f"importing {file.name}") as progress:
        summary = import_carmen(file, output, max_range=max_range, progress=progress)
    skipped = ", ".join(f"{k} x{v}" for k, v in sorted(summary.skipped.items())) or "none"
    click.echo(f"Wrote {output}: {summary.scans} scans, {summary.odometry} odometry lines; "
               f"skipped message types: {skipped}; malformed lines: {summary.malformed}"
               + (f" (first at line {summary.malformed_lines[0]})" if summary.malformed_lines
                  else "") + ".")


def _pose(ctx, param, value: str | None) -> Pose2D | None:
    if value is None:
        return None
    try:
        x, y, yaw = (float(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter("expected x,y,yaw (metres, metres, radians)") from None
    return Pose2D(x, y, yaw)


@import_group.command("rosbag")
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@_OUTPUT
@click.option("--scan-topic", default=None, help="LaserScan topic (default: the first).")
@click.option("--odom-topic", default=None, help="Odometry topic (default: the only one).")
@click.option("--static-pose", default=None, callback=_pose, metavar="X,Y,YAW",
              help="Pose of a sensor that does not move (when the bag has no odometry or TF).")
def rosbag_command(path: Path, output: Path, scan_topic: str | None, odom_topic: str | None,
                   static_pose: Pose2D | None) -> None:
    """Import a ROS 1 .bag, a ROS 2 bag folder or a ROS 2 .mcap."""
    with fraction_bar(f"importing {path.name}") as progress:
        s = import_rosbag(path, output, scan_topic=scan_topic, odom_topic=odom_topic,
                          static_pose=static_pose, progress=progress)
    click.echo(f"Wrote {output}: {s.scans} scans from {s.scan_topic}, poses from "
               f"{s.pose_source}, read with {s.reader}.")
