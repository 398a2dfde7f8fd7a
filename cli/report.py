"""`pafart report`, `pafart compare` and `pafart demo`."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import click

from pafart_tools.compare import compare_bundles, load_rules
from pafart_tools.demo import run_demo
from pafart_tools.mapping import MODELS
from pafart_tools.report import build_report

from .progress import progress_bar
from .replay import format_value


@click.command("report")
@click.argument("bundles", nargs=-1, required=True,
                type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="HTML file to write; its PNGs go to <name>_figures/ beside it.")
@click.option("--save-table", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the comparison table as .csv, .md or .tex.")
@click.option("--save-trials", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the per-trial table (path length, optimal, ratio, splits, "
                   "merges...) as .csv, .md or .tex.")
@click.option("--log", "logs", multiple=True,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="A log the bundles were replayed from, when it is no longer where info.json "
                   "says (matched by sha256; repeatable).")
def report_command(bundles: tuple[Path, ...], output: Path, save_table: Path | None,
                   save_trials: Path | None, logs: tuple[Path, ...]) -> None:
    """Draw BUNDLES: maps per trial, metrics over time, and a table comparing them.

    Each bundle's log is looked for at its recorded path, relative to the bundle, beside it,
    and among the --log files.
    """
    with progress_bar("drawing", show_pos=True) as progress:
        result = build_report(bundles, output, save_table, progress=progress,
                              save_trials_to=save_trials, logs=logs)
    click.echo(f"Wrote {result.html} and {len(result.figures)} figure(s) in "
               f"{result.figures[0].parent if result.figures else '-'}")
    for table in (save_table, save_trials):
        if table:
            click.echo(f"Wrote {table}")


@click.command("compare")
@click.argument("base", type=click.Path(exists=True, path_type=Path))
@click.argument("new", type=click.Path(exists=True, path_type=Path))
@click.option("--rules", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=None, help="TOML rules (default: the package's compare_rules.toml).")
def compare_command(base: Path, new: Path, rules: Path | None) -> None:
    """Compare NEW against BASE (bundles, or directories of bundles matched by model:log).

    Exit status 0 when no metric regressed beyond its tolerance, 1 when one did, 2 on bad input.
    """
    results = compare_bundles(base, new, load_rules(rules))
    width = max([len(r.bundle) for r in results] + [6])
    click.echo(f"{'bundle':<{width}}  {'metric':<24} {'base':>10} {'new':>10} {'delta':>10}  "
               "verdict")
    for r in results:
        delta = "-" if math.isnan(r.delta) else f"{r.delta:+.4g}"
        click.echo(f"{r.bundle:<{width}}  {r.metric:<24} {format_value(r.base):>10} "
                   f"{format_value(r.new):>10} {delta:>10}  {r.verdict}")
    bad = [r for r in results if r.verdict in ("worse", "missing")]
    if bad:
        names = ", ".join(sorted({f"{r.bundle} {r.metric}" for r in bad}))
        click.echo(f"REGRESSION: {names}", err=True)
        sys.exit(1)
    click.echo("No regression.")


@click.command("demo")
@click.option("-o", "--output", type=click.Path(file_okay=False, path_type=Path),
              default=Path("pafart-demo"), show_default=True, help="Directory to write into.")
def demo_command(output: Path) -> None:
    """Record the paper's Experiment 2, replay it with pafartna, fartna and grid, and report."""
    with progress_bar(f"demo: record, replay ({', '.join(MODELS)}), report", show_pos=True) \
            as progress:
        result = run_demo(output, progress=progress)
    click.echo(f"Report: {result.html}")
    for row in result.table:
        click.echo(f"  {row['bundle']:<34} false_occupied_area "
                   f"{format_value(row.get('false_occupied_area', float('nan'))):>8}  "
                   f"phantom_fars {format_value(row.get('phantom_fars', float('nan'))):>3}  "
                   f"rejection {format_value(row.get('rejection', float('nan')))}")
