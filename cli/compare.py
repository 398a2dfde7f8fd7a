"""`pafart compare`: the map-quality gate."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import click

from pafart_tools.compare import compare_bundles, load_rules

from .replay import format_value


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
