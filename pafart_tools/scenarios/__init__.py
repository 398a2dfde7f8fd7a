"""Built-in scenarios (``datasets/scenarios`` in the repository points here)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["builtin_scenarios", "resolve_scenario"]

_HERE = Path(__file__).parent


def builtin_scenarios() -> dict[str, Path]:
    """Name (file stem) -> path of every scenario shipped with the package."""
    return {p.stem: p for p in sorted(_HERE.glob("*.toml"))}


def resolve_scenario(name_or_path: str | Path) -> Path:
    """A path as given when it exists, else the built-in scenario of that name (with or
    without ``.toml``), else the path as given (reading it then fails, naming it)."""
    path = Path(name_or_path)
    if path.exists() or path.parent != Path("."):
        return path
    name = path.stem if path.suffix == ".toml" else path.name
    return builtin_scenarios().get(name, path)
