"""``--set name=value``: change fields of a parameter dataclass by name, with one clear error
(naming the parameter, not the option: ``sweep --grid`` values and a notebook's settings come
through here too)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import fields, replace
from typing import Any, TypeVar

from .errors import ConfigError

__all__ = ["apply_settings", "check_ranges", "split_settings"]

P = TypeVar("P")

_TRUE, _FALSE = ("true", "1", "yes"), ("false", "0", "no")


def split_settings(items: Iterable[str]) -> dict[str, str]:
    """``["name=value", ...]`` as a mapping; the last of a repeated name wins."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep:
            raise ConfigError(f"--set {item!r}: expected name=value")
        out[name.strip()] = text.strip()
    return out


def apply_settings(base: P, settings: Iterable[str] | Mapping[str, Any]) -> P:
    """``base`` with the settings applied: ``name=value`` strings, or a mapping whose values
    are text (parsed as the field's current type) or already of that type. Unknown names are
    refused with the valid ones; values are checked by the dataclass."""
    if not isinstance(settings, Mapping):
        settings = split_settings(settings)
    known = [f.name for f in fields(base)]
    changes: dict[str, Any] = {}
    for name, value in settings.items():
        if name not in known:
            raise ConfigError(f"--set {name}: unknown parameter; valid: {', '.join(known)}")
        kind = type(getattr(base, name))
        changes[name] = _parse(name, value, kind)
    return replace(base, **changes)


def _parse(name: str, value: Any, kind: type) -> Any:
    if not isinstance(value, str):
        if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, kind):
            return value
        raise ConfigError(f"parameter {name} = {value!r}: not a valid {kind.__name__}")
    try:
        if kind is bool:
            if value.lower() not in _TRUE + _FALSE:
                raise ValueError
            return value.lower() in _TRUE
        return kind(value)
    except ValueError:
        raise ConfigError(f"parameter {name} = {value!r}: not a valid {kind.__name__}"
                          ) from None


def check_ranges(params: object, ranges: Mapping[str, tuple[float, float, str]]) -> None:
    """Refuse a field outside its range: name -> (lowest, highest, the range as the error
    states it), where "(" / ")" in the text exclude that bound."""
    for name, (lo, hi, text) in ranges.items():
        value = getattr(params, name)
        if not (math.isfinite(value) and lo <= value <= hi) or \
                (text.startswith("(") and value == lo) or (text.endswith(")") and value == hi):
            raise ConfigError(f"parameter {name} = {value!r} is out of range: {text}")
