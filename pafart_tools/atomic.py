"""Outputs are built under a hidden temporary name beside their target and moved into place
whole. ``tempfile`` creates them 0600/0700; they are given the permissions a plain ``open()``
or ``mkdir()`` would have (0666/0777 less the umask), since a log or report is meant to be
shared like any other file the user writes."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["temp_dir", "temp_file", "umask"]


def umask() -> int:
    """The process's umask, read without changing it where the system allows."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # elsewhere: the only portable way to read it is to set it
    os.umask(mask)
    return mask


def _sibling(target: Path) -> tuple[Path, str]:
    return (target.parent if str(target.parent) else Path(".")), f".{target.name}."


def temp_file(target: Path) -> tuple[int, Path]:
    """An open file descriptor and the path of a new hidden file beside ``target``."""
    directory, prefix = _sibling(target)
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=".partial", dir=directory)
    try:
        os.chmod(tmp, 0o666 & ~umask())
    except OSError:
        os.close(fd)
        os.unlink(tmp)
        raise
    return fd, Path(tmp)


def temp_dir(target: Path) -> Path:
    """A new hidden directory beside ``target``."""
    directory, prefix = _sibling(target)
    tmp = Path(tempfile.mkdtemp(prefix=prefix, suffix=".partial", dir=directory))
    tmp.chmod(0o777 & ~umask())
    return tmp
