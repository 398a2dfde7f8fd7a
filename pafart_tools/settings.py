"""``--set name=value``: change fields of a parameter dataclass by name, with one clear error."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import fields, replace
from typing import Any, TypeVar

from .errors import ConfigError

__all__ = ["apply_settings"]

P = TypeVar("P")

_TRUE, _FALSE = ("true", "1", "yes"), ("false", "0", "no")


def apply_settings(base: P, settings: Iterable[str]) -> P:
    """``base`` with each ``name=value`` applied; unknown names are refused with the valid
    ones, values are parsed as the field's current type and checked by the dataclass."""
    known = [f.name for f in fields(base)]
    changes: dict[str, Any] = {}
    for item in settings:
        name, sep, text = item.partition("=")
        name, text = name.strip(), text.strip()
        if not sep:
            raise ConfigError(f"--set {item!r}: expected name=value")
        if name not in known:
            raise ConfigError(f"--set {name}: unknown parameter; valid: {', '.join(known)}")
        kind = type(getattr(base, name))
        try:
            if kind is bool:
                if text.lower() not in _TRUE + _FALSE:
                    raise ValueError
                changes[name] = text.lower() in _TRUE
            else:
                changes[name] = kind(text)
        except ValueError:
            raise ConfigError(f"--set {name}={text}: not a valid {kind.__name__}") from None
    return replace(base, **changes)
