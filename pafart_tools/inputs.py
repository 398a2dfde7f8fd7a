"""Inputs must be regular files (or, where a format is one, directories): reading a FIFO or a
device would block forever or never end, so those are refused before anything is opened."""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path
from typing import Any

from .errors import PafartError

__all__ = ["finite_number", "is_box", "regular_file"]


def finite_number(value: Any) -> bool:
    """A JSON number a float can hold: not a bool, not NaN or infinite, not a 400-digit
    integer (on which ``math.isfinite`` itself raises)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    return abs(value) <= 2**63 if isinstance(value, int) else math.isfinite(value)


def is_box(value: Any) -> bool:
    """Four finite numbers x0, y0, x1, y1 with x0 < x1 and y0 < y1."""
    return isinstance(value, list | tuple) and len(value) == 4 \
        and all(finite_number(v) for v in value) and value[0] < value[2] and value[1] < value[3]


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
