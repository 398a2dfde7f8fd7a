"""`pafart models`: the map models this installation can replay, and their parameters."""

from __future__ import annotations

import click

from pafart_tools import ConfigError
from pafart_tools.models import available_models, model_spec


@click.command("models")
@click.option("-v", "--verbose", is_flag=True, help="Also list each model's parameters.")
def models_command(verbose: bool) -> None:
    """List the map models: built-in, and installed through the `pafart.models` entry points."""
    names = available_models()
    width = max(len(n) for n in names)
    for name in names:
        spec = model_spec(name)
        try:
            description, parameters = spec.description, spec.parameters
        except ConfigError as exc:  # listed, so that the user sees which plugin is broken
            click.echo(f"{name:<{width}}  BROKEN: {exc}")
            continue
        click.echo(f"{name:<{width}}  {description}  [{spec.origin}: {spec.target}]")
        if verbose:
            if parameters is None:
                click.echo("    parameters: not declared (the model checks its own)")
            else:
                click.echo("    " + ", ".join(f"{k}={v}" for k, v in parameters.items())
                           if parameters else "    no parameters")
