"""Figures: each function draws into an axis it is given (evo's ``plot.traj(ax, ...)`` style)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PatchCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from ..bundle import Bundle
from ..metric_table import header
from .scene import TrialScene

__all__ = ["SWEEP_METRICS", "draw_scene", "draw_sweep", "draw_timeseries", "model_colours",
           "scene_size", "timeseries_panels"]

# The panels, each one or two metrics (solid, dashed): ground truth first, then predictions.
PANELS = [("false_occupied_area",), ("phantom_fars",), ("preservation", "rejection"),
          ("free_intrusion",), ("beam_contradiction", "hit_coverage"), ("n_categories",)]


def _label(keys: tuple[str, ...]) -> str:
    """The axis label, units from the metric table."""
    names = [header(k).replace("_", " ") for k in keys]
    return names[0] if len(names) == 1 else f"{names[0]} (—) /\n{names[1]} (--)"


TIMESERIES = [(keys, _label(keys)) for keys in PANELS]


def timeseries_panels(bundles: Sequence[Bundle]) -> list[tuple[tuple[str, ...], str]]:
    """The panels of TIMESERIES that some bundle has a value for: a log without ground truth
    gets no empty ground-truth panels."""
    def present(key: str) -> bool:
        return any(math.isfinite(_num(row.get(key))) for b in bundles for row in b.timeseries)

    return [(keys, label) for keys, label in TIMESERIES if any(present(k) for k in keys)]


def model_colours(bundles: Sequence[Bundle]) -> dict[str, str]:
    """One colour per model, the same in every figure of a report."""
    colours: dict[str, str] = {}
    for b in bundles:
        colours.setdefault(str(b.info.get("model", "?")), f"C{len(colours) % 10}")
    return colours


def _box(ax: Axes, rect, **style) -> None:
    x0, y0, x1, y1 = rect
    ax.add_patch(Rectangle((x0, y0), max(x1 - x0, 1e-3), max(y1 - y0, 1e-3), **style))


def _boxes(rects: np.ndarray, **style) -> PatchCollection:
    """Many boxes as one collection: thousands of grid cells draw in a blink."""
    patches = [Rectangle((x0, y0), max(x1 - x0, 1e-3), max(y1 - y0, 1e-3))
               for x0, y0, x1, y1 in rects.tolist()]
    return PatchCollection(patches, **style)


_FAR = {"fc": "tab:red", "ec": "tab:red", "alpha": 0.55, "lw": 0.6}
_GAP = {"fc": "none", "ec": "tab:red", "lw": 0.5, "ls": ":", "alpha": 0.8}
_PRESENT = {"fc": "0.75", "ec": "0.35", "lw": 0.8}
_REMOVED = {"fill": False, "ec": "0.35", "lw": 1.0, "ls": "--"}
_GOAL = {"fc": "tab:green", "alpha": 0.25, "ec": "tab:green"}


def scene_size(bounds, width: float | None = None) -> tuple[float, float]:
    """A figure size in inches that follows the world's shape and, unless ``width`` is given,
    its size: 6 in for a room, up to 14 in for a building (legend below included)."""
    x0, y0, x1, y1 = bounds
    aspect = (y1 - y0) / max(x1 - x0, 1e-9)
    if width is None:
        width = float(np.clip(5.0 + max(x1 - x0, y1 - y0) / 6.0, 6.0, 14.0))
    return width, float(np.clip(width * aspect, 0.4 * width, 2.0 * width)) + 1.0


def draw_scene(ax: Axes, scene: TrialScene, bounds, gap: float, title: str = "",
               legend: bool = True) -> None:
    """World (removed obstacles dashed), FARs with their security border gap, points, path;
    in goal mode also the partition cells and the POTF paths (purple). Axes in metres, with a
    legend of what is drawn."""
    x0, y0, x1, y1 = bounds
    handles = []
    _box(ax, bounds, fill=False, ec="0.2", lw=1.5)
    for rect in scene.present.values():
        _box(ax, rect, **_PRESENT)
    if scene.present:
        handles.append(Patch(**_PRESENT, label="obstacle"))
    for rect in scene.removed.values():
        _box(ax, rect, **_REMOVED)
    if scene.removed:
        handles.append(Patch(**_REMOVED, label="removed obstacle"))
    fars = np.asarray(scene.fars, dtype=np.float64).reshape(-1, 4)
    ax.add_collection(_boxes(fars, **_FAR))
    handles.append(Patch(**_FAR, label="FAR (map box)"))
    if gap > 0 and len(fars):
        ax.add_collection(_boxes(fars + np.array([-gap, -gap, gap, gap]), **_GAP))
        handles.append(Patch(**_GAP, label=f"security border gap {gap:g} m"))
    if len(scene.points):
        ax.plot(scene.points[:, 0], scene.points[:, 1], ".", ms=0.8, color="tab:blue",
                alpha=0.5, rasterized=True)
        handles.append(Line2D([], [], ls="", marker=".", color="tab:blue", label="scan points"))
    if len(scene.cells):
        ax.add_collection(_boxes(np.asarray(scene.cells), fc="none", ec="0.6", lw=0.4))
        handles.append(Patch(fc="none", ec="0.6", label="partition cells"))
    for plan in scene.plans:
        ax.plot(plan[:, 0], plan[:, 1], "-", lw=0.5, color="tab:purple", alpha=0.4)
    if scene.plans:
        handles.append(Line2D([], [], color="tab:purple", lw=0.8, label="planned paths"))
    if len(scene.path):
        ax.plot(scene.path[:, 0], scene.path[:, 1], "-", lw=1.0, color="black")
        handles.append(Line2D([], [], color="black", lw=1.0, label="robot path"))
    if scene.start is not None:
        ax.plot(scene.start[0], scene.start[1], "o", color="tab:green", ms=6)
        handles.append(Line2D([], [], ls="", marker="o", color="tab:green", label="start"))
    if scene.goal is not None:
        _box(ax, scene.goal, **_GOAL)
        handles.append(Patch(**_GOAL, label="goal"))
    pad = 0.02 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("y (m)", fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)
    if legend:
        ax.legend(handles=handles, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12),
                  ncol=min(4, len(handles)), frameon=False)


def draw_timeseries(axes: Sequence[Axes], bundles: Sequence[Bundle],
                    colours: dict[str, str] | None = None,
                    panels: list[tuple[tuple[str, ...], str]] | None = None) -> None:
    """The metric curves of several bundles of one log: one colour per model (``colours``),
    one line style per metric of a panel, a legend in each panel, world changes marked;
    ``axes`` one per panel (default ``timeseries_panels(bundles)``)."""
    colours = colours or model_colours(bundles)
    panels = timeseries_panels(bundles) if panels is None else panels
    for ax, (keys, label) in zip(axes, panels, strict=True):
        for bundle in bundles:
            model = str(bundle.info.get("model", "?"))
            t = np.array([row["t"] for row in bundle.timeseries], dtype=float)
            for k, style in zip(keys, ("-", "--"), strict=False):
                y = np.array([_num(row.get(k)) for row in bundle.timeseries], dtype=float)
                finite = np.isfinite(y)
                ax.plot(t[finite], y[finite], style, lw=1.2, color=colours[model],
                        label=model + (f" {k}" if len(keys) > 1 else ""))
        changes = [row["t"] for row in bundles[0].timeseries if row.get("event") ==
                   "world_change"] if bundles else []
        for t in changes:
            ax.axvline(t, color="0.4", lw=0.8, ls=":")
        ax.set_ylabel(label, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=6, loc="best", ncol=2 if len(keys) > 1 else 1)
    axes[-1].set_xlabel("log time (s); dotted: world changes", fontsize=8)


# What a sweep's figure draws against each swept parameter: quality, then the map's size.
SWEEP_METRICS = ("false_occupied_area", "free_intrusion_mean", "hit_coverage_mean",
                 "n_categories", "model_bytes")


def draw_sweep(axes: Sequence[Axes], table, parameter: str, metrics: Sequence[str],
               colours: dict[str, str]) -> None:
    """Each metric against ``parameter``: one line per log and model (colour per model,
    marker per log), over the sweep table's successful runs."""
    rows = table[(table.status == "ok") & table[parameter].notna()]
    markers = "osD^vP*X"
    logs = sorted(rows.log.unique())
    for ax, key in zip(axes, metrics, strict=True):
        for (log, model), group in rows.groupby(["log", "model"], sort=False):
            group = group.sort_values(parameter)
            ax.plot(group[parameter], group[key], "-", marker=markers[logs.index(log) % 8],
                    ms=4, lw=1.2, color=colours.get(model, "C0"), label=f"{model} · {log}")
        ax.set_xlabel(header(parameter).replace("_", " "), fontsize=8)
        ax.set_ylabel(header(key).replace("_", " "), fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=6, loc="best")


def _num(value) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        return math.nan
    return out
