"""`pafart sweep`."""

from __future__ import annotations

from pathlib import Path

import click

from pafart_tools.models import available_models
from pafart_tools.settings import split_settings
from pafart_tools.sweep import SWEEP_TABLE, parse_grid, sweep

from .progress import progress_bar


@click.command("sweep")
@click.argument("logs", nargs=-1, required=True,
                type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Directory for one bundle per run and sweep.csv.")
@click.option("--model", "models", multiple=True, type=click.Choice(available_models()),
              default=("pafartna",), show_default=True, help="A model to run (repeatable).")
@click.option("--grid", "grid", multiple=True, metavar="NAME=V1,V2,...",
              help="A parameter to sweep over its values (repeatable: the cross product).")
@click.option("--set", "settings", multiple=True, metavar="NAME=VALUE",
              help="A parameter held fixed in every run (repeatable).")
@click.option("--workers", type=click.IntRange(1, 1024), default=None,
              help="Worker processes of the local Dask cluster (default: one per CPU).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Submit to a running Dask scheduler (tcp://host:8786) instead; its workers "
                   "must see the logs and DIR at the same paths.")
@click.option("--resume", is_flag=True,
              help="Keep runs whose bundle exists with the same log sha256 and parameters.")
def sweep_command(logs: tuple[Path, ...], output: Path, models: tuple[str, ...],
                  grid: tuple[str, ...], settings: tuple[str, ...], workers: int | None,
                  scheduler: str | None, resume: bool) -> None:
    """Replay LOGS × models × parameter grids on Dask: a bundle per run, one table.

    Exit status 0 when every run succeeded, 1 when one failed (its row says why), 2 on bad
    arguments (found before anything runs).
    """
    if workers is not None and scheduler is not None:
        raise click.UsageError("give --workers or --scheduler, not both")
    with progress_bar("sweeping", show_pos=True) as progress:
        table = sweep(logs, models, output, parse_grid(grid), split_settings(settings),
                      workers=workers, scheduler=scheduler, resume=resume, progress=progress)
    failed = table[table.status != "ok"]
    resumed = int(table.resumed.sum())
    click.echo(f"Wrote {output / SWEEP_TABLE}: {len(table)} runs, {len(failed)} failed"
               + (f", {resumed} kept from before" if resumed else ""))
    for _, row in failed.iterrows():
        click.echo(f"  failed {Path(row.bundle).name}: {row.error}", err=True)
    if len(failed):
        raise SystemExit(1)
