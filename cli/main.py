"""`pafart`: one verb per task; library errors become one line on stderr and exit status 2."""

from __future__ import annotations

import os
import signal
import sys
from importlib import import_module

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


class Terminated(BaseException):
    """SIGTERM, raised where the process is, so that every writer's cleanup runs."""


def _terminate(signum, frame) -> None:
    raise Terminated


# name -> (module of cli, attribute): imported when the command runs or is listed, so that
# `pafart --help` and a Ctrl-C during start-up stay cheap and clean.
_COMMANDS = {
    "record": ("record", "record_command"),
    "import": ("importing", "import_group"),
    "bridge": ("bridge", "bridge_command"),
    "info": ("info", "info_command"),
    "replay": ("replay", "replay_command"),
    "report": ("report", "report_command"),
    "compare": ("compare", "compare_command"),
    "demo": ("demo", "demo_command"),
    "models": ("models", "models_command"),
    "recover": ("recover", "recover_command"),
    "export": ("export", "export_group"),
    "sweep": ("sweep", "sweep_command"),
}


class _Group(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(_COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in _COMMANDS:
            return None
        module, attribute = _COMMANDS[name]
        return getattr(import_module(f"{__package__}.{module}"), attribute)

    def invoke(self, ctx: click.Context) -> object:
        if ctx.protected_args or ctx.args:  # a command will run (not just --help)
            _say_compiling_once()
        try:
            return super().invoke(ctx)
        except PafartError as exc:
            _fail(f"error: {exc}", 2)
        except click.UsageError as exc:  # one line, as for every other bad input
            command = f"{exc.ctx.command_path}: " if exc.ctx else ""
            _fail(f"error: {command}{exc.format_message()}", 2)
        except BrokenPipeError:  # `pafart info LOG | head`: the reader has all it wanted
            _quiet_exit()
        except OSError as exc:  # the system refused: disk full, permissions, a vanished file
            where = f"{exc.filename}: " if exc.filename else ""
            _fail(f"error: {where}{exc.strerror or exc}", 2)
        except KeyboardInterrupt:
            _fail("interrupted; nothing half-written was left", 130)
        except Terminated:
            _fail("terminated (SIGTERM); nothing half-written was left", 143)


def _quiet_exit() -> None:
    """Exit as a program killed by SIGPIPE would (141), without a word: nothing left to say
    can reach the reader, and Python's own flush at exit would fail again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    sys.exit(141)


def _fail(message: str, status: int) -> None:
    click.echo(f"pafart: {message}", err=True)
    sys.exit(status)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pafart")
def cli() -> None:
    """Learn maps of changing worlds with PAFARTNA and measure their quality.

    \b
    record   scenario.toml -> log.mcap   (built-in simulator)
    import   CARMEN log or ROS bag -> log.mcap
    bridge   a running robot (foxglove_bridge) -> log.mcap
    info     describe a log
    replay   log.mcap -> results bundle (map learning + metrics)
    report   bundle(s) -> HTML + PNG report
    compare  base new -> pass / fail on map quality (exit 0 / 1)
    demo     record, replay and report the paper's Experiment 2
    recover  a log cut off mid-write -> a valid log of its complete part
    export   a map (map_server YAML + PGM, boxes) or a trajectory (TUM, KITTI)
    sweep    logs x models x parameters on Dask -> bundles + sweep.csv
    """


def main() -> None:
    signal.signal(signal.SIGTERM, _terminate)
    try:
        cli()
    except KeyboardInterrupt:  # before a command started (click's own parsing)
        _fail("interrupted", 130)
    except Terminated:
        _fail("terminated (SIGTERM)", 143)
