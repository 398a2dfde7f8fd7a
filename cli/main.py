"""`pafart`: one verb per task; library errors become one line on stderr and exit status 2."""

from __future__ import annotations

import sys

import click

from pafart_tools import PafartError, __version__, kernel_cache


def _say_compiling_once() -> None:
    said = []

    def say(kernel: str) -> None:
        if not said:
            said.append(kernel)
            click.echo(f"pafart: compiling numba kernels on first use (about 30 s, once; cached "
                       f"in {kernel_cache.cache_dir()})", err=True)

    kernel_cache.on_compile(say)


class _Group(click.Group):
    def invoke(self, ctx: click.Context) -> object:
        if ctx.protected_args or ctx.args:  # a command will run (not just --help)
            _say_compiling_once()
        try:
            return super().invoke(ctx)
        except PafartError as exc:
            click.echo(f"pafart: error: {exc}", err=True)
            sys.exit(2)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pafart")
def cli() -> None:
    """Learn maps of changing worlds with PAFARTNA and measure their quality.

    \b
    record   scenario.toml -> log.mcap   (built-in simulator)
    import   CARMEN log or ROS bag -> log.mcap
    info     describe a log
    replay   log.mcap -> results bundle (map learning + metrics)
    report   bundle(s) -> HTML + PNG report
    compare  base new -> pass / fail on map quality (exit 0 / 1)
    demo     record, replay and report the paper's Experiment 2
    """


def _register() -> None:
    from .importing import import_group
    from .record import info_command, record_command
    from .replay import replay_command
    from .report import compare_command, demo_command, report_command

    for command in (record_command, import_group, info_command, replay_command,
                    report_command, compare_command, demo_command):
        cli.add_command(command)


_register()


def main() -> None:
    cli()
