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


def environment(tree: Path | None) -> dict[str, str]:
    """This process's environment, with ``tree`` (if any) first on PYTHONPATH."""
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), env.get("PYTHONPATH", "")])
    return env
