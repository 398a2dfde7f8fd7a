"""`compare`: a candidate's bundles against a baseline's, metric by metric, with tolerances.

A metric regresses when the candidate is worse than the baseline by more than
``max(abs_tol, rel_tol · |baseline|)`` in the rule's direction; CI fails on any regression.
Default rules: each metric's tolerance in ``metric_table`` (docs/metrics.md lists them); a
``--rules`` TOML file replaces them.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from .bundle import Bundle, BundleError, read_bundle
from .errors import ConfigError
from .inputs import regular_file
from .metric_table import default_tolerances

__all__ = ["Comparison", "Rule", "compare_bundles", "find_bundles", "load_rules"]


@dataclass(frozen=True)
class Rule:
    better: str  # "lower" or "higher"
    abs_tol: float = 0.0
    rel_tol: float = 0.0


@dataclass(frozen=True)
class Comparison:
    bundle: str
    metric: str
    base: float
    new: float
    verdict: str  # same | better | worse | missing

    @property
    def delta(self) -> float:
        return self.new - self.base


def _parse_rules(data: dict, source: str) -> dict[str, Rule]:
    rules = {}
    table = data.get("metrics")
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: needs a [metrics.NAME] table per metric")
    for name, spec in table.items():
        if not isinstance(spec, dict) or spec.get("better") not in ("lower", "higher"):
            raise ConfigError(f"{source}: metrics.{name}.better must be \"lower\" or \"higher\"")
        unknown = set(spec) - {"better", "abs_tol", "rel_tol"}
        if unknown:
            raise ConfigError(f"{source}: metrics.{name}: unknown key {sorted(unknown)[0]!r}")
        try:
            rules[name] = Rule(spec["better"], float(spec.get("abs_tol", 0.0)),
                               float(spec.get("rel_tol", 0.0)))
        except (TypeError, ValueError):
            raise ConfigError(f"{source}: metrics.{name}: tolerances must be numbers") from None
    return rules


@cache
def _default_rules() -> dict[str, Rule]:
    return {name: Rule(better, tol.abs_tol, tol.rel_tol)
            for name, (better, tol) in default_tolerances().items()}


def load_rules(path: str | Path | None = None) -> dict[str, Rule]:
    if path is None:
        return _default_rules()
    path = Path(path)
    try:
        return _parse_rules(tomllib.loads(regular_file(path, ConfigError).read_text()),
                            str(path))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: is not valid TOML: {exc}") from None


def find_bundles(path: str | Path) -> dict[str, Bundle]:
    """A bundle, or every bundle directly inside a directory, keyed by "model:log"."""
    path = Path(path)
    if (path / "summary.json").exists():
        bundle = read_bundle(path)
        return {bundle.label: bundle}
    if not path.is_dir():
        raise BundleError(f"{path}: not a bundle or a directory of bundles")
    found = {}
    for child in sorted(path.iterdir()):
        if child.is_dir() and (child / "summary.json").exists():
            bundle = read_bundle(child)
            if bundle.label in found:
                raise BundleError(f"{path}: two bundles for {bundle.label}")
            found[bundle.label] = bundle
    if not found:
        raise BundleError(f"{path}: holds no bundles")
    return found


def _verdict(rule: Rule, base: float, new: float) -> str:
    if math.isnan(base) and math.isnan(new):
        return "same"
    if math.isnan(new) or math.isnan(base):
        return "missing"
    tol = max(rule.abs_tol, rule.rel_tol * abs(base))
    gain = (base - new) if rule.better == "lower" else (new - base)
    if gain < -tol:
        return "worse"
    if gain > tol:
        return "better"
    return "same"


def compare_bundles(base: str | Path, new: str | Path,
                    rules: dict[str, Rule] | None = None) -> list[Comparison]:
    """Every rule's metric for every baseline bundle. A baseline bundle without a candidate,
    or a metric the candidate lacks, is refused (``BundleError``)."""
    rules = rules if rules is not None else load_rules()
    base_bundles, new_bundles = find_bundles(base), find_bundles(new)
    single = len(base_bundles) == len(new_bundles) == 1
    out = []
    for label, b in base_bundles.items():
        n = next(iter(new_bundles.values())) if single else new_bundles.get(label)
        if n is None:
            raise BundleError(f"{new}: no bundle for {label} (the baseline has one)")
        compared = [m for m in rules if m in b.summary]
        if not compared:
            raise BundleError(f"{b.path}: summary.json has none of the compared metrics "
                              f"({', '.join(rules)}); a baseline must hold what it guards")
        for metric, rule in rules.items():
            if metric not in b.summary:
                continue
            if metric not in n.summary:
                raise BundleError(f"{n.path}: summary.json has no metric {metric!r}")
            out.append(Comparison(label, metric, float(b.summary[metric]),
                                  float(n.summary[metric]),
                                  _verdict(rule, float(b.summary[metric]),
                                           float(n.summary[metric]))))
    return out
