"""Map models: one interface, one registry, third-party models by entry point.

A model learns occupied space from sensor steps. Everything that compares models (``replay``,
goal-mode ``record``, the report) talks to it only through :class:`MapModel`, and finds it by
name in the registry. The built-in ``pafartna``, ``fartna`` and ``grid`` are registered like
any other model: as entry points of the group ``pafart.models`` (``name = "module:factory"``)
in this distribution's ``pyproject.toml``. See ``docs/extending.md``.

A factory is called as ``factory(bounds, settings, laser_mount)``: ``bounds`` the world box
(x0, y0, x1, y1), ``settings`` the ``--set`` values meant for the model (name -> text, or a
value of the parameter's type), ``laser_mount`` the laser's pose on the robot (the beams are
in the laser frame, IR scans in ``base_link``). A factory that declares ``parameters`` (a
mapping name -> default) has unknown names refused here, with its own names listed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, is_dataclass
from functools import cache
from importlib.metadata import entry_points
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from .errors import ConfigError
from .types import Pose2D, Step

__all__ = ["BUILTIN_MODELS", "ENTRY_POINT_GROUP", "MapEvent", "MapModel", "ModelSpec",
           "available_models", "create_model", "model_parameters", "model_spec",
           "parameters_markdown", "register_model"]

ENTRY_POINT_GROUP = "pafart.models"
BUILTIN_MODELS = ("pafartna", "fartna", "grid")  # what pafart demo compares


class MapEvent(NamedTuple):
    """created | grown | shrunk | split | pruned, with the FAR's stable id and world box.

    ``rect`` is the FAR's box after the event (for ``pruned``, the box that went). ``freed``
    is the region the laser showed free and the map gave up: the whole box for ``pruned``; for
    ``shrunk`` the old box less what remains of it (the kept box and, with a split, the new
    piece, whose own ``split`` event frees nothing). Planning forgets what it learned there.
    """

    kind: str
    far_id: int
    rect: tuple[float, float, float, float]
    freed: tuple[tuple[float, float, float, float], ...] = ()


@runtime_checkable
class MapModel(Protocol):
    """What the toolkit needs of a map model.

    Optional attributes, read when present: ``points_learned`` and ``points_dropped`` (ints, the
    summary's ``points``), ``params`` (a dataclass or mapping, written to info.json),
    ``vigilance`` (info.json) and ``perceptual_range`` (m, the prediction metrics' reach).
    """

    @property
    def n_categories(self) -> int:
        """How many boxes (categories, cells) the map holds."""

    @property
    def model_bytes(self) -> int:
        """Memory the map needs, for the compactness metrics."""

    def update(self, step: Step, pose: Pose2D) -> list[MapEvent]:
        """Learn one step seen from the robot pose ``pose``; say what changed."""

    def rects(self) -> np.ndarray:
        """(N, 4) world boxes x0, y0, x1, y1 of what the model marks occupied."""


Factory = Callable[[tuple[float, float, float, float], Mapping[str, Any], Pose2D], MapModel]


@dataclass(frozen=True)
class ModelSpec:
    """A registered model: its name, where it comes from, and how to make one."""

    name: str
    origin: str  # the distribution that registers it, or "register_model"
    target: str  # "module:factory", or the factory's qualified name
    load: Callable[[], Factory]

    @property
    def factory(self) -> Factory:
        try:
            return self.load()
        except Exception as exc:  # a broken plugin must not take the toolkit down with it
            raise ConfigError(f"model {self.name!r} ({self.target}, from {self.origin}) "
                              f"cannot be loaded: {type(exc).__name__}: {exc}") from exc

    @property
    def parameters(self) -> Mapping[str, Any] | None:
        return getattr(self.factory, "parameters", None)

    @property
    def description(self) -> str:
        doc = (getattr(self.factory, "__doc__", None) or "").strip()
        return doc.splitlines()[0] if doc else ""


_registered: dict[str, ModelSpec] = {}


def register_model(name: str, factory: Factory) -> None:
    """Register a model in this process (a notebook's own model); installed models use the
    ``pafart.models`` entry-point group instead, which every process sees."""
    if not name or not name.replace("-", "_").isidentifier():
        raise ConfigError(f"model name {name!r}: use letters, digits, '_' or '-'")
    _registered[name] = ModelSpec(name, "register_model", getattr(factory, "__qualname__", "?"),
                                  lambda: factory)


@cache
def _installed() -> dict[str, ModelSpec]:
    specs: dict[str, ModelSpec] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        origin = ep.dist.name if ep.dist is not None else "?"
        if ep.name in specs and specs[ep.name].target != ep.value:
            other = specs[ep.name]
            specs[ep.name] = ModelSpec(ep.name, f"{other.origin} and {origin}", other.target,
                                       _ambiguous(ep.name, other.origin, origin))
            continue
        specs[ep.name] = ModelSpec(ep.name, origin, ep.value, ep.load)
    return specs


def _ambiguous(name: str, first: str, second: str) -> Callable[[], Factory]:
    def load() -> Factory:
        raise LookupError(f"two distributions register it ({first}, {second}); uninstall one")
    return load


def available_models() -> list[str]:
    """Every model name this process can replay: built-in, installed, registered."""
    names = {**_installed(), **_registered}
    builtin = [n for n in BUILTIN_MODELS if n in names]
    return builtin + sorted(n for n in names if n not in builtin)


def model_spec(name: str) -> ModelSpec:
    spec = _registered.get(name) or _installed().get(name)
    if spec is None:
        known = ", ".join(available_models()) or "none (is pafart-tools installed?)"
        raise ConfigError(f"unknown model {name!r}; choose one of {known}")
    return spec


def create_model(name: str, bounds, settings: Mapping[str, Any] | None = None,
                 laser_mount: Pose2D = Pose2D(0.0, 0.0, 0.0)) -> MapModel:  # noqa: B008
    """A new model ``name`` over the world ``bounds`` with ``settings`` applied."""
    spec = model_spec(name)
    settings = dict(settings or {})
    factory = spec.factory
    parameters = spec.parameters
    if parameters is not None:
        unknown = [k for k in settings if k not in parameters]
        if unknown:
            raise ConfigError(f"--set {unknown[0]}: not a parameter of model {name}; its "
                              f"parameters: {', '.join(parameters) or 'none'}")
    box = tuple(float(v) for v in bounds)
    try:
        model = factory(box, settings, laser_mount)
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"model {name} refused its settings: {exc}") from exc
    missing = [a for a in ("update", "rects", "n_categories", "model_bytes")
               if not hasattr(model, a)]
    if missing:
        raise ConfigError(f"model {name} ({spec.target}) is not a MapModel: it has no "
                          f"{', '.join(missing)}")
    return model


def model_parameters(model: MapModel, settings: Mapping[str, Any] | None = None
                     ) -> dict[str, Any]:
    """Every parameter a model runs with, as info.json records it: its own ``params``
    (dataclass or mapping), else the settings it was given."""
    params = getattr(model, "params", None)
    if is_dataclass(params) and not isinstance(params, type):
        return asdict(params)
    if isinstance(params, Mapping):
        return dict(params)
    return dict(settings or {})


def parameters_markdown(names: list[str] | None = None) -> str:
    """docs/parameters.md's tables: each model's parameters, defaults and allowed ranges (a
    factory may declare ``ranges``: name -> the range as its errors state it)."""
    out = []
    for name in names or list(BUILTIN_MODELS):
        factory = model_spec(name).factory
        ranges = getattr(factory, "ranges", {})
        out += [f"### `{name}`", "", "| parameter | default | allowed |", "| --- | --- | --- |"]
        out += [f"| `{k}` | {str(v).lower() if isinstance(v, bool) else v} | "
                f"{ranges.get(k, 'true or false' if isinstance(v, bool) else '–')} |"
                for k, v in (getattr(factory, "parameters", None) or {}).items()]
        out.append("")
    return "\n".join(out)
