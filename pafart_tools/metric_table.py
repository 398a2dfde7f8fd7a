"""Every metric, defined once: name, unit, direction, whether it needs ground truth, default
compare tolerance and a one-line description. Replay's columns, the bundle's summary,
``compare``'s default rules, the report's headers and plots and the table in
``docs/metrics.md`` are all read from here (``docs/metrics.md`` has the full definitions).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["EVALUATION_METRICS", "GROUND_TRUTH_METRICS", "METRICS", "PREDICTION_METRICS",
           "RUN_METRICS", "Metric", "Tolerance", "default_tolerances", "header", "markdown_table",
           "metric", "summary_keys"]


@dataclass(frozen=True)
class Tolerance:
    """How much worse a candidate may be: ``max(abs_tol, rel_tol · |baseline|)``."""

    abs_tol: float = 0.0
    rel_tol: float = 0.0


@dataclass(frozen=True)
class Metric:
    name: str
    unit: str  # "" for a pure number
    better: str | None  # "lower", "higher", or None when neither is better
    description: str
    # "map" (the map's own size), "ground_truth" (needs the simulator's), "prediction" (scored
    # on the next scan): each a timeseries.csv column, in summary.json as its final value and
    # its _mean; "run": a number of the whole replay, in summary.json only
    kind: str = "run"
    gate: Tolerance | None = None  # compare's default rule for the final value
    gate_mean: Tolerance | None = None  # ... and for the whole-log mean
    shown: bool = True  # printed by `pafart replay`
    group: str = ""  # the report's column group; from kind and unit when not given

    @property
    def table_group(self) -> str:
        """``map quality``, ``compactness``, ``speed`` or ``run``: how tables group columns."""
        if self.group:
            return self.group
        if self.kind in ("ground_truth", "prediction"):
            return "map quality"
        return "compactness" if self.kind == "map" else "run"

    @property
    def per_evaluation(self) -> bool:
        return self.kind != "run"

    @property
    def ground_truth(self) -> bool:
        return self.kind == "ground_truth"


_SHARE = "fraction"
METRICS: tuple[Metric, ...] = (
    Metric("n_categories", "count", "lower", "categories of the map: FARs, or occupied grid cells",
           kind="map", gate=Tolerance(rel_tol=0.25)),
    Metric("false_occupied_area", "m²", "lower",
           "free space the planner, growing the map by the gap, believes blocked",
           kind="ground_truth", gate=Tolerance(0.02, 0.10)),
    Metric("false_occupied_area_raw", "m²", "lower", "free space inside the map, no gap",
           kind="ground_truth", gate=Tolerance(0.02, 0.10)),
    Metric("phantom_fars", "count", "lower", "boxes farther than tol from every obstacle and wall",
           kind="ground_truth", gate=Tolerance(1)),
    Metric("preservation", _SHARE, "higher",
           "observed surface of obstacles still there that the map covers",
           kind="ground_truth", gate=Tolerance(0.01)),
    Metric("rejection", _SHARE, "higher",
           "observed surface of removed obstacles that the map no longer covers",
           kind="ground_truth", gate=Tolerance(0.02)),
    Metric("map_f1", _SHARE, "higher", "harmonic mean of preservation and rejection",
           kind="ground_truth", gate=Tolerance(0.02)),
    Metric("beam_contradiction", _SHARE, "lower",
           "next scan's beams whose free part crosses the map", kind="prediction",
           gate=Tolerance(0.02), gate_mean=Tolerance(0.02)),
    Metric("hit_coverage", _SHARE, "higher", "next scan's returns within tol of the map",
           kind="prediction", gate=Tolerance(0.02), gate_mean=Tolerance(0.02)),
    Metric("free_intrusion", _SHARE, "lower", "share of the next scan's free beam length inside "
           "the map", kind="prediction", gate=Tolerance(0.01), gate_mean=Tolerance(0.01)),
    Metric("scans", "count", None, "scans replayed", shown=False),
    Metric("points", "count", None, "points learned (or returns fed, for a model that does not "
           "count them)", shown=False),
    Metric("points_dropped", "count", None, "points outside the model's space", shown=False),
    Metric("model_bytes", "bytes", "lower", "memory the map needs",
           gate=Tolerance(rel_tol=0.25), group="compactness"),
    Metric("grid_bytes_same_area", "bytes", None, "a float32 grid of 0.05 m cells over the "
           "world, for scale", shown=False, group="compactness"),
    *(Metric(event, "count", None, f"map events: FARs {event}", shown=event != "created")
      for event in ("created", "pruned", "shrunk", "split")),
    Metric("us_per_point", "µs", "lower", "mapping time per learned point (not gated: the "
           "machine's)", group="speed"),
    Metric("us_per_scan", "µs", "lower", "mapping time per scan (not gated)", group="speed"),
    Metric("replay_seconds", "s", "lower", "wall time of the whole replay (not gated)",
           shown=False, group="speed"),
    Metric("realtime_factor", "×", "higher", "log seconds replayed per wall second (not gated)",
           group="speed"),
    Metric("peak_rss_mb", "MB", "lower", "peak memory of the replaying process (not gated)",
           shown=False, group="speed"),
)

_BY_NAME = {m.name: m for m in METRICS}
EVALUATION_METRICS = [m.name for m in METRICS if m.per_evaluation]
GROUND_TRUTH_METRICS = [m.name for m in METRICS if m.ground_truth]
PREDICTION_METRICS = [m.name for m in METRICS if m.kind == "prediction"]
RUN_METRICS = [m.name for m in METRICS if not m.per_evaluation]


def summary_keys() -> list[str]:
    """The keys of summary.json, in order: each evaluation metric and its mean, then the run's."""
    return [k for name in EVALUATION_METRICS for k in (name, f"{name}_mean")] + RUN_METRICS


def metric(key: str) -> Metric | None:
    """The metric a summary key names (``free_intrusion_mean`` is ``free_intrusion``'s mean)."""
    if key in _BY_NAME:
        return _BY_NAME[key]
    if key.endswith("_mean"):
        base = _BY_NAME.get(key[: -len("_mean")])
        if base is not None and base.per_evaluation:
            return base
    return None


def header(key: str) -> str:
    """``false_occupied_area (m²)``: a summary key with its unit, for tables and axes."""
    m = metric(key)
    return key if m is None or m.unit in ("", "count", _SHARE) else f"{key} ({m.unit})"


def default_tolerances() -> dict[str, tuple[str, Tolerance]]:
    """compare's default rules: summary key -> (better, tolerance)."""
    rules = {}
    for m in METRICS:
        if m.gate is not None:
            rules[m.name] = (m.better, m.gate)
        if m.gate_mean is not None:
            rules[f"{m.name}_mean"] = (m.better, m.gate_mean)
    return rules


def markdown_table() -> str:
    """The table of docs/metrics.md's "All metrics" section."""
    def tol(t: Tolerance | None) -> str:
        if t is None:
            return "–"
        parts = ([f"{t.abs_tol:g}"] if t.abs_tol else []) + \
            ([f"{t.rel_tol:.0%}"] if t.rel_tol else [])
        return " or ".join(parts)

    lines = ["| metric | unit | better | kind | compare tolerance (final; mean) | what it says |",
             "| --- | --- | --- | --- | --- | --- |"]
    for m in METRICS:
        gate = tol(m.gate) if m.gate_mean is None else f"{tol(m.gate)}; {tol(m.gate_mean)}"
        lines.append(f"| `{m.name}` | {m.unit or '–'} | {m.better or '–'} | "
                     f"{m.kind.replace('_', ' ')} | {gate} | {m.description} |")
    return "\n".join(lines) + "\n"
