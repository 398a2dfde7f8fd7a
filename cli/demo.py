"""`pafart demo`."""

from __future__ import annotations

from pathlib import Path

import click

from pafart_tools.demo import run_demo
from pafart_tools.models import BUILTIN_MODELS

from .progress import progress_bar
from .replay import format_value


@click.command("demo")
@click.option("-o", "--output", type=click.Path(file_okay=False, path_type=Path),
              default=Path("pafart-demo"), show_default=True, help="Directory to write into.")
def demo_command(output: Path) -> None:
    """Record the paper's Experiment 2, replay it with pafartna, fartna and grid, and report."""
    stages = f"demo: record, replay ({', '.join(BUILTIN_MODELS)}), report"
    with progress_bar(stages, show_pos=True) as progress:
        result = run_demo(output, progress=progress)
    click.echo(f"Report: {result.html}")
    for row in result.table.to_dict("records"):
        click.echo(f"  {row['label']:<34} false_occupied_area "
                   f"{format_value(row.get('false_occupied_area', float('nan'))):>8}  "
                   f"phantom_fars {format_value(row.get('phantom_fars', float('nan'))):>3}  "
                   f"rejection {format_value(row.get('rejection', float('nan')))}")
