"""`pafart recover`."""

from __future__ import annotations

from pathlib import Path

import click

from pafart_tools.logio.recover import recover_log


@click.command("recover")
@click.argument("partial", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="The recovered log to write (MCAP, indexed); PARTIAL is left as it is.")
def recover_command(partial: Path, output: Path) -> None:
    """Recover a log cut off mid-write: copy its complete, CRC-valid chunks and messages into
    a valid, indexed log (like `mcap recover`), and say how much was kept."""
    s = recover_log(partial, output)
    share = s.kept_bytes / s.input_bytes if s.input_bytes else 0.0
    click.echo(f"Wrote {output}: {s.messages} messages on {s.channels} channels, "
               f"{s.kept_bytes:,} of {s.input_bytes:,} bytes ({share:.0%}) of {partial}"
               + (f"; {s.damaged_chunks} damaged chunk(s) skipped" if s.damaged_chunks else "")
               + (f"; stopped: {s.stopped}" if s.stopped else "") + ".")
