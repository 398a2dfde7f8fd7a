"""The package as it was at a git revision, for a benchmark's side-by-side runs."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def package_at(rev: str, where: Path) -> Path:
    """A directory holding ``pafart_tools`` as it was at ``rev``: put it on PYTHONPATH."""
    tree = where / f"tree-{rev}"
    tree.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "pafart_tools"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    return tree


def trees(rev: str | None, where: Path) -> list[tuple[str, Path | None]]:
    """The code a benchmark runs: this tree (``None``: as installed) and, with ``rev``, the
    package as it was there, each with its name for the table."""
    return [("this", None)] + ([(rev[:8], package_at(rev, where))] if rev else [])


def environment(tree: Path | None) -> dict[str, str]:
    """This process's environment, with ``tree`` (if any) first on PYTHONPATH."""
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), env.get("PYTHONPATH", "")])
    return env
