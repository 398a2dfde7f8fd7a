"""numba's compiled kernels are cached outside the installed package (issue 11: a left-over
``__pycache__`` in site-packages shadowed a later editable install), and a first run says that
it compiles."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from conftest import PAFART

import pafart_tools

PACKAGE = Path(pafart_tools.__file__).parent
LEARN = ("import numpy as np; from pafart_tools import PAFARTNA; "
         "PAFARTNA(rho=0.9).learn_many(np.random.default_rng(0).random((50, 2)))")


def _run(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    return subprocess.run(args, env={**base, **env}, cwd=cwd, capture_output=True, text=True,
                          timeout=300, check=True)


def _new_cache_files(tree: Path, since: float) -> list[Path]:
    return [p for p in tree.rglob("*.nb[ic]") if p.stat().st_mtime >= since]


def test_kernels_are_cached_in_the_user_cache_not_in_the_package(tmp_path: Path) -> None:
    since = time.time() - 1
    _run([sys.executable, "-c", LEARN], {"XDG_CACHE_HOME": str(tmp_path / "xdg")}, tmp_path)
    assert _new_cache_files(tmp_path / "xdg" / "pafart-tools" / "numba", since)
    assert _new_cache_files(PACKAGE, since) == []


def test_a_users_numba_cache_dir_wins(tmp_path: Path) -> None:
    since = time.time() - 1
    mine = tmp_path / "mine"
    _run([sys.executable, "-c", LEARN], {"NUMBA_CACHE_DIR": str(mine),
                                         "XDG_CACHE_HOME": str(tmp_path / "xdg")}, tmp_path)
    assert _new_cache_files(mine, since)
    assert not (tmp_path / "xdg").exists()
    assert _new_cache_files(PACKAGE, since) == []


def test_numba_imported_first_still_caches_outside_the_package(tmp_path: Path) -> None:
    code = ("import numba; import pafart_tools; print(numba.config.CACHE_DIR)")
    out = _run([sys.executable, "-c", code], {"XDG_CACHE_HOME": str(tmp_path)}, tmp_path)
    assert out.stdout.strip() == str(tmp_path / "pafart-tools" / "numba")


def test_first_run_says_it_compiles_once(tmp_path: Path) -> None:
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    command = [*PAFART, "record", "smoke", "-o", "s.mcap"]
    first = _run(command, env, tmp_path)
    assert first.stderr.count("compiling numba kernels") == 1, first.stderr
    second = _run(command, env, tmp_path)
    assert "compiling" not in second.stderr, second.stderr
