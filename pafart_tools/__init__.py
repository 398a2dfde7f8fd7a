"""pafart-tools: learn maps of changing worlds with PAFARTNA (Araújo, IEEE TNN 2006).

The main entry points are re-exported lazily, so ``import pafart_tools`` stays cheap and loads
neither numba nor matplotlib until they are needed.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

from . import kernel_cache
from .errors import ConfigError, LogError, PafartError, ScenarioError

kernel_cache.configure()

__version__ = "0.1.0"

__all__ = [
    "PAFARTNA",
    "ConfigError",
    "LogError",
    "MapLearner",
    "PafartError",
    "ScenarioError",
    "__version__",
    "open_log",
]

# record() and replay() live in the modules of the same name: pafart_tools.record.record, ...
_LAZY = {"PAFARTNA": "fart", "MapLearner": "mapping", "open_log": "logio"}

if TYPE_CHECKING:
    from .fart import PAFARTNA
    from .logio import open_log
    from .mapping import MapLearner


def __getattr__(name: str) -> object:
    if name in _LAZY:
        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
