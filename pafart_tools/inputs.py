"""Inputs must be regular files (or, where a format is one, directories): reading a FIFO or a
device would block forever or never end, so those are refused before anything is opened."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import PafartError

__all__ = ["regular_file"]


def regular_file(path: str | Path, error: type[PafartError], directory_ok: bool = False
                 ) -> Path:
    """``path`` if it is a regular file (or a directory, with ``directory_ok``); otherwise
    ``error`` naming it and what it is. A missing path raises ``FileNotFoundError``."""
    path = Path(path)
    mode = os.stat(path).st_mode
    if stat.S_ISREG(mode) or (directory_ok and stat.S_ISDIR(mode)):
        return path
    kind = ("a directory" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
            else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a regular file")
    raise error(f"{path}: is {kind}; give a regular file")
