"""`pafart export map` and `pafart export trajectory`."""

from __future__ import annotations

from pathlib import Path

import click

from pafart_tools.export import MAP_FORMATS, TRAJECTORY_FORMATS, export_map, export_trajectory

from .progress import fraction_bar


@click.group("export")
def export_group() -> None:
    """Write a learned map or a log's trajectory in the formats other tools read."""


@export_group.command("map")
@click.argument("bundle", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help=f"{', '.join(MAP_FORMATS)}: map.yaml writes nav2 map_server's pair "
                   "(map.yaml + map.pgm); .csv and .geojson the map's boxes with their ids.")
@click.option("--at", "at", type=float, default=None, metavar="SECONDS",
              help="Log time of the snapshot (the last one at or before it); default: the last.")
def map_command(bundle: Path, output: Path, at: float | None) -> None:
    """Export BUNDLE's learned map."""
    result = export_map(bundle, output, at)
    grid = f", {result.shape[1]} × {result.shape[0]} cells" if result.shape else ""
    click.echo(f"Wrote {', '.join(map(str, result.files))}: the map at t = "
               f"{result.stamp_s:.3f} s ({result.boxes} boxes{grid})")


@export_group.command("trajectory")
@click.argument("log", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help=f"{' or '.join(TRAJECTORY_FORMATS)} file (TUM: t x y z qx qy qz qw; KITTI: "
                   "a 3 × 4 pose matrix per line).")
@click.option("--source", type=click.Choice(["odom", "truth"]), default="odom",
              show_default=True, help="The odometry or the simulator's true pose.")
def trajectory_command(log: Path, output: Path, source: str) -> None:
    """Export LOG's robot trajectory for evo (evo_ape tum truth.tum odom.tum)."""
    with fraction_bar(f"exporting {log.name}") as progress:
        n = export_trajectory(log, output, source, progress)
    click.echo(f"Wrote {output}: {n} {source} poses")
