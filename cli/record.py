"""`pafart record` and `pafart info`."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import click

from pafart_tools.models import available_models
from pafart_tools.record import record
from pafart_tools.settings import apply_settings
from pafart_tools.sim import load_scenario

from .progress import progress_bar


@click.command("record")
@click.argument("scenario", metavar="SCENARIO")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Log to write (MCAP); written atomically.")
@click.option("--seed", type=int, default=None, help="Override the scenario's seed.")
@click.option("--model", type=click.Choice(available_models()), default=None,
              help="Goal mode: the online map model (default: the scenario's [navigation] "
                   "model, else pafartna; `pafart models` lists them).")
@click.option("--set", "settings", multiple=True, metavar="NAME=VALUE",
              help="Goal mode: set a [navigation] parameter, e.g. --set sbg=0.9 (repeatable): "
                   "model, sbg, min_cell_size, potf_max_runs, unit_cost, max_aims, "
                   "initial_splits.")
def record_command(scenario: str, output: Path, seed: int | None, model: str | None,
                   settings: tuple[str, ...]) -> None:
    """Simulate SCENARIO and write its log.

    SCENARIO is a scenario file (.toml, format 1) or the name of a built-in scenario
    (datasets/scenarios/), e.g. `pafart record exp2-object-removed -o exp2.mcap`.
    Trials without waypoints navigate to their goal (goal mode):
    `pafart record exp4-path-opened-goal --model fartna -o exp4-fartna.mcap`.
    """
    sc = load_scenario(scenario)
    navigation = apply_settings(sc.navigation, settings + ((f"model={model}",) if model else ()))
    sc = dataclasses.replace(sc, navigation=navigation)
    with progress_bar(f"recording {sc.name}", len(sc.trials), show_pos=True) as advance:
        summary = record(sc, output, seed=seed, progress=advance)
    click.echo(
        f"Recorded {output}: {summary.duration_s:.1f} s of simulated time, {summary.scans} "
        f"scans in {len(sc.trials)} trial(s), {summary.changes} world change(s), "
        f"{summary.stuck} stuck event(s)."
    )
