"""`pafart replay`."""

from __future__ import annotations

import math
from pathlib import Path

import click

from pafart_tools.metric_table import default_tolerances, metric, summary_keys
from pafart_tools.models import available_models
from pafart_tools.replay import replay
from pafart_tools.settings import split_settings

from .progress import fraction_bar

# Each shown metric's final value, and the whole-log means that compare gates.
_SHOWN = [k for k in summary_keys() if metric(k).shown
          and (not k.endswith("_mean") or k in default_tolerances())]


def format_value(value: float) -> str:
    if isinstance(value, float) and math.isnan(value):
        return "-"
    if isinstance(value, int) or (float(value).is_integer() and abs(value) >= 1):
        return f"{int(value)}"
    return f"{value:.4g}"


@click.command("replay")
@click.argument("log", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True,
              help="Bundle directory to write (replaced atomically).")
@click.option("--model", type=click.Choice(available_models()), default="pafartna",
              show_default=True,
              help="Map model: pafartna (with removal perception), fartna (without), grid "
                   "(OctoMap-like) or an installed one (`pafart models` lists them).")
@click.option("--set", "settings", multiple=True, metavar="NAME=VALUE",
              help="Set a parameter of the model, e.g. --set max_far_size=0.4 (repeatable; "
                   "`pafart models` lists them).")
@click.option("--pose", type=click.Choice(["odom", "truth"]), default="odom", show_default=True,
              help="Robot pose to map with: the odometry or the simulator's true pose.")
@click.option("--every", type=float, default=1.0, show_default=True,
              help="Metric cadence in seconds of log time (also at trial ends and changes).")
@click.option("--plan-eval", is_flag=True,
              help="At each trial start, plan to the goal on the learned map and check the plan "
                   "in the true world (trials.csv: plan_length, plan_collision_free).")
@click.option("--grid-resolution", type=float, default=None,
              help="Cell size (m) of the OccupancyGrid that map.mcap carries on /map (nav2, "
                   "RViz, Foxglove, `pafart export map`); 0 writes none. Default 0.05, "
                   "coarsened for a world too large for it.")
@click.option("--serve", is_flag=True,
              help="Show the replay in Foxglove while it runs: scan, FARs, grid, path and "
                   "metrics on a Foxglove WebSocket server (docs/live.md).")
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="With --serve: the server's port on localhost (0: any free one).")
@click.option("--rate", type=float, default=1.0, show_default=True,
              help="With --serve: pace at this many times the log's own time (0: as fast as "
                   "possible).")
def replay_command(log: Path, output: Path, model: str, settings: tuple[str, ...], pose: str,
                   every: float, plan_eval: bool, grid_resolution: float | None, serve: bool,
                   port: int, rate: float) -> None:
    """Replay LOG through a map learner and write a results bundle.

    The bundle holds info.json, summary.json (one number per metric), timeseries.csv,
    trials.csv and map.mcap. With --serve, Foxglove on ws://localhost:PORT watches the map
    learn and forget; the bundle is the same.
    """
    live = None
    if serve:
        from pafart_tools.live.serve import LiveView

        live = LiveView(port=port, rate=rate)
        click.echo(f"pafart replay: serving on {live.url} at {rate:g}× the log's time: open "
                   "it in Foxglove (Open connection, Foxglove WebSocket)", err=True)
    try:
        with fraction_bar(f"replaying {log.name} ({model})") as progress:
            result = replay(log, output, model=model, settings=split_settings(settings),
                            pose=pose, every=every, progress=progress, plan_eval=plan_eval,
                            occupancy_resolution=grid_resolution, live=live)
    finally:
        if live is not None:
            live.close()
    click.echo(f"Wrote {result.path}")
    width = max(len(k) for k in _SHOWN)
    for key in _SHOWN:
        if key in result.summary:
            click.echo(f"  {key:<{width}}  {format_value(result.summary[key])}")
