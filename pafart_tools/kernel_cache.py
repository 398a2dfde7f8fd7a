"""Where numba's compiled kernels are cached, and a hook for when they compile.

numba's default (``cache=True`` without ``NUMBA_CACHE_DIR``) writes ``.nbi``/``.nbc`` files into
``__pycache__`` beside the sources: inside ``site-packages`` for a regular install. pip does not
list them, so uninstalling leaves ``site-packages/pafart_tools/__pycache__`` behind, and that
left-over folder then shadows a later editable install as a namespace package (issue 11). So the
kernels go to a per-user cache directory instead; a ``NUMBA_CACHE_DIR`` the user set still wins.

``configure()`` runs when ``pafart_tools`` is imported, before any module of it imports numba
(numba picks a function's cache locator when the function is decorated).
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = ["cache_dir", "configure", "on_compile"]

_ENV = "NUMBA_CACHE_DIR"


def _user_cache_root() -> Path:
    if sys.platform == "win32":
        return Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def cache_dir() -> Path:
    """The directory numba caches this package's kernels in."""
    given = os.environ.get(_ENV)
    if given:
        return Path(given)
    path = _user_cache_root() / "pafart-tools" / "numba"
    if _writable(path):
        return path
    owner = os.getuid() if hasattr(os, "getuid") else "user"
    path = Path(tempfile.gettempdir()) / f"pafart-tools-numba-{owner}"
    _writable(path)
    return path


def configure() -> Path:
    """Point numba's cache at ``cache_dir()`` unless the user chose one; return it."""
    if os.environ.get(_ENV):
        return Path(os.environ[_ENV])
    path = cache_dir()
    os.environ[_ENV] = str(path)
    numba = sys.modules.get("numba")
    if numba is not None:  # imported before us: its config has already read the environment
        numba.config.CACHE_DIR = str(path)
    return path


def on_compile(callback: Callable[[str], None]) -> None:
    """Call ``callback(qualified_name)`` whenever one of this package's kernels is compiled
    (not when it is loaded from the cache): the CLI says so, once, on a first run."""
    from numba.core import event

    class _Listener(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            function = getattr(ev.data.get("dispatcher"), "py_func", None)
            module = getattr(function, "__module__", "") or ""
            if module.split(".")[0] == __name__.split(".")[0]:
                callback(f"{module}.{function.__qualname__}")

        def on_end(self, ev: event.Event) -> None:
            pass

    event.register("numba:compile", _Listener())
