"""`pafart report`."""

from __future__ import annotations

from pathlib import Path

import click

from pafart_tools.report import FIGURE_FORMATS, build_report
from pafart_tools.tables import TABLE_FORMATS

from .progress import progress_bar


@click.command("report")
@click.argument("bundles", nargs=-1, required=True,
                type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="HTML file to write; its PNGs go to <name>_figures/ beside it.")
@click.option("--save-table", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the summary table, one row per bundle, as "
                   f"{', '.join(TABLE_FORMATS)} (parquet needs pyarrow).")
@click.option("--save-trials", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the per-trial table (path length, optimal, ratio, splits, "
                   "merges...), same formats.")
@click.option("--dpi", type=click.IntRange(30, 600), default=150, show_default=True,
              help="Resolution of the figures.")
@click.option("--format", "figure_format", type=click.Choice(FIGURE_FORMATS), default="png",
              show_default=True, help="Format of the figure files (the page embeds PNG for "
                                      "pdf).")
@click.option("--log", "logs", multiple=True,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="A log the bundles were replayed from, when it is no longer where info.json "
                   "says (matched by sha256; repeatable).")
def report_command(bundles: tuple[Path, ...], output: Path, save_table: Path | None,
                   save_trials: Path | None, logs: tuple[Path, ...], dpi: int,
                   figure_format: str) -> None:
    """Draw BUNDLES: maps per trial, metrics over time, and a table comparing them.

    Each bundle's log is looked for at its recorded path, relative to the bundle, beside it,
    and among the --log files.
    """
    with progress_bar("drawing", show_pos=True) as progress:
        result = build_report(bundles, output, save_table, progress=progress,
                              save_trials_to=save_trials, logs=logs, dpi=dpi,
                              figure_format=figure_format)
    click.echo(f"Wrote {result.html} and {len(result.figures)} figure(s) in "
               f"{result.figures[0].parent if result.figures else '-'}")
    for table in (save_table, save_trials):
        if table:
            click.echo(f"Wrote {table}")
