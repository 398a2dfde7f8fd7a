"""Progress bars for long work: click's bar on a terminal, nothing when stderr is not one."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

import click

_STEPS = 1000


@contextmanager
def progress_bar(label: str, length: int = _STEPS, show_pos: bool = False
                 ) -> Iterator[Callable[[int, int | None], None]]:
    """Yield ``advance(done, total=None)``: move the bar to ``done`` (of ``total``, if given).
    The bar is full once the block ends without an error, whatever the hook last said."""
    stream = click.get_text_stream("stderr")
    if not stream.isatty():
        yield lambda done, total=None: None
        return
    with click.progressbar(length=max(length, 1), label=label, file=stream,
                           show_pos=show_pos) as bar:
        def advance(done: int, total: int | None = None) -> None:
            if total is not None:
                bar.length = max(total, 1)
            bar.update(done - bar.pos)

        yield advance
        bar.update(bar.length - bar.pos)


@contextmanager
def fraction_bar(label: str) -> Iterator[Callable[[float], None]]:
    """``progress_bar`` for library hooks that report a fraction of the work done."""
    with progress_bar(label) as advance:
        yield lambda fraction: advance(int(min(max(fraction, 0.0), 1.0) * _STEPS))
