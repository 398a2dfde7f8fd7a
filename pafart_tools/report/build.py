"""`report`: one self-contained HTML file (figures embedded) and the same figures as files.

The page opens with an overview (the summary table, every bundle's metric curves, the final
maps side by side), then one section per log with a map per trial.
"""

from __future__ import annotations

import base64
import html
import io
import itertools
import json
import math
import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..atomic import is_special, temp_dir, write_text_atomic
from ..bundle import Bundle, BundleError, load_bundles, read_bundle
from ..errors import ConfigError
from ..tables import (
    NAVIGATION_COLUMNS,
    best_rows,
    check_table_path,
    human_frame,
    marked,
    metric_columns,
    write_table,
)
from .scene import TrialScene, load_scenes

__all__ = ["FIGURE_FORMATS", "ReportResult", "build_report"]

FIGURE_FORMATS = ("png", "svg", "pdf")
_DPI_RANGE = (30, 600)
_LOGS_PER_OVERVIEW = 4


@dataclass
class ReportResult:
    html: Path
    figures: list[Path]
    table: pd.DataFrame  # load_bundles' frame: one row per bundle


@dataclass
class _Figure:
    section: str
    caption: str
    kind: str  # "series" or "scene": how wide the page shows it
    fig: object


def _categories_at(bundle: Bundle, scene: TrialScene) -> int | None:
    """The model's own count at the scene's end: trials.csv's, else the last evaluation's at
    or before it (a log without trials)."""
    for row in bundle.trials:
        if row.get("trial") == scene.trial and isinstance(row.get("n_categories"), int):
            return row["n_categories"]
    rows = [r for r in bundle.timeseries if r.get("t", math.inf) <= scene.t_end + 1e-6
            and isinstance(r.get("n_categories"), int)]
    return rows[-1]["n_categories"] if rows else None


def _map_size(bundle: Bundle, scene: TrialScene) -> str:
    """The map's size at the scene's end: the model's own count (the grid's occupied cells),
    and the boxes drawn when the model merges them."""
    boxes = len(scene.fars)
    n = _categories_at(bundle, scene)
    return f"{boxes} FARs" if n is None or n == boxes else \
        f"{n} categories, drawn as {boxes} boxes"


def _scene_caption(bundle: Bundle, scene: TrialScene) -> str:
    return (f"{bundle.label} — trial {scene.trial} ({scene.t_start:.0f}–{scene.t_end:.0f} s), "
            f"{_map_size(bundle, scene)} at trial end")


def _by_log(bundles: Sequence[Bundle]) -> dict[str, list[Bundle]]:
    """The bundles of each log, logs and bundles in the order given."""
    by_log: dict[str, list[Bundle]] = {}
    for b in bundles:
        by_log.setdefault(b.log_name, []).append(b)
    return by_log


def _overview_series(plt, bundles: Sequence[Bundle], colours) -> Iterator[_Figure]:
    """Every bundle's metric curves: a column per log, a row per metric panel."""
    from .plots import draw_timeseries, timeseries_panels

    by_log = _by_log(bundles)
    logs = list(by_log)
    for first in range(0, len(logs), _LOGS_PER_OVERVIEW):
        chunk = logs[first:first + _LOGS_PER_OVERVIEW]
        panels = timeseries_panels([b for log in chunk for b in by_log[log]])
        if not panels:
            continue
        fig, axes = plt.subplots(len(panels), len(chunk), figsize=(4.2 * len(chunk) + 1.0,
                                 1.9 * len(panels) + 0.6), sharex="col", squeeze=False)
        for j, log in enumerate(chunk):
            draw_timeseries(axes[:, j], by_log[log], colours, panels)
            axes[0, j].set_title(log, fontsize=9)
        fig.suptitle("map quality over log time (one colour per model)", fontsize=10)
        fig.tight_layout()
        yield _Figure("Overview", f"metrics over time: {', '.join(chunk)}", "series", fig)


def _overview_maps(plt, bundles: Sequence[Bundle], scenes: dict[Path, list[TrialScene]]
                   ) -> Iterator[_Figure]:
    """Each bundle's final map, a row per log, a column per model."""
    from .plots import draw_scene, scene_size

    by_log = _by_log([b for b in bundles if scenes[b.path]])
    if not by_log:
        return
    cols = max(len(g) for g in by_log.values())
    width, height = scene_size(next(iter(by_log.values()))[0].info.get("world_bounds")
                               or [0, 0, 1, 1], 3.2)
    fig, axes = plt.subplots(len(by_log), cols, figsize=(width * cols, (height - 0.6)
                             * len(by_log)), squeeze=False)
    for i, group in enumerate(by_log.values()):
        for j in range(cols):
            ax = axes[i, j]
            if j >= len(group):
                ax.set_axis_off()
                continue
            b = group[j]
            last = scenes[b.path][-1]
            draw_scene(ax, last, b.info.get("world_bounds") or [0, 0, 1, 1],
                       float(b.info.get("gap", 0.0)), f"{b.label}: {_map_size(b, last)}",
                       legend=False)
    fig.suptitle("final maps (red: map boxes; grey: obstacles; black: path)", fontsize=10)
    fig.tight_layout()
    yield _Figure("Overview", "final maps side by side", "series", fig)


def _scene_figures(plt, bundles: Sequence[Bundle], scenes, progress, done: int, total: int
                   ) -> Iterator[_Figure]:
    from .plots import draw_scene, scene_size

    for b in bundles:
        bounds = b.info.get("world_bounds") or [0, 0, 1, 1]
        for scene in scenes[b.path]:
            fig, ax = plt.subplots(figsize=scene_size(bounds))
            caption = _scene_caption(b, scene)
            draw_scene(ax, scene, bounds, float(b.info.get("gap", 0.0)), caption)
            fig.tight_layout()
            yield _Figure(b.log_name, caption, "scene", fig)
            done += 1
            if progress is not None:
                progress(done, total)


def _expand(paths: Sequence[str | Path]) -> tuple[list[Path], list[pd.DataFrame]]:
    """Bundles, with each sweep directory (``pafart sweep``'s output) replaced by its runs'
    bundles; and the sweeps' tables."""
    from ..sweep import SWEEP_INFO, SWEEP_TABLE

    bundles, sweeps = [], []
    for p in map(Path, paths):
        if (p / SWEEP_INFO).is_file() and not (p / "info.json").is_file():
            try:
                table = pd.read_csv(p / SWEEP_TABLE)
                swept = json.loads((p / SWEEP_INFO).read_text()).get("swept", [])
            except (OSError, ValueError, AttributeError, pd.errors.ParserError) as exc:
                raise BundleError(f"{p}: unreadable sweep ({type(exc).__name__}: "
                                  f"{str(exc)[:80]})") from None
            if not {"status", "bundle", "log", "model"} <= set(table.columns) or \
                    not isinstance(swept, list):
                raise BundleError(f"{p / SWEEP_TABLE}: not a sweep table")
            table.attrs["swept"] = [str(name) for name in swept]
            sweeps.append(table)
            bundles += [p / Path(b).name for b in table.bundle[table.status == "ok"]]
        else:
            bundles.append(p)
    return bundles, sweeps


def _sweep_figures(plt, sweeps: list[pd.DataFrame], colours) -> Iterator[_Figure]:
    """Each swept parameter: every metric against it, one line per log and model; then map
    quality against map size, the vigilance trade-off."""
    from .plots import SWEEP_METRICS, draw_sweep

    def figure(table, x: str, metrics: list[str], title: str, caption: str) -> _Figure:
        fig, axes = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics), 3.0),
                                 squeeze=False)
        draw_sweep(axes[0], table, x, metrics, colours)
        if x == "model_bytes":
            for ax in axes[0]:
                ax.set_xscale("log")
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        return _Figure("Overview", caption, "series", fig)

    for table in sweeps:
        metrics = [m for m in SWEEP_METRICS if m in table and table[m].notna().any()]
        for parameter in table.attrs["swept"]:
            if parameter in table and metrics:
                yield figure(table, parameter, metrics, f"sweep of {parameter}",
                             f"metrics against {parameter}")
        quality = [m for m in metrics if m not in ("n_categories", "model_bytes")]
        if quality and "model_bytes" in table:
            yield figure(table, "model_bytes", quality,
                         "map quality against map size (each point a run)",
                         "map quality against map size")


def _render(fig, fmt: str, dpi: int) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=dpi, bbox_inches="tight")
    return buffer.getvalue()


def build_report(
    bundle_paths: Sequence[str | Path],
    output: str | Path,
    save_table_to: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    save_trials_to: str | Path | None = None,
    logs: Sequence[str | Path] = (),
    dpi: int = 150,
    figure_format: str = "png",
) -> ReportResult:
    """Write ``output`` (HTML) and its figures in ``<stem>_figures/`` beside it, as
    ``figure_format`` (png, svg or pdf) at ``dpi``; optionally the summary table and the
    per-trial table (``tables.write_table``'s formats).

    Each bundle's log is found where ``info.json`` says, beside the bundle, or among ``logs``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import model_colours

    if not bundle_paths:
        raise BundleError("no bundles given")
    for table in (save_table_to, save_trials_to):
        if table is not None:
            check_table_path(table)  # refused before anything is drawn
    if figure_format not in FIGURE_FORMATS:
        raise ConfigError(f"figure format {figure_format!r}: one of {', '.join(FIGURE_FORMATS)}")
    if not _DPI_RANGE[0] <= dpi <= _DPI_RANGE[1]:
        raise ConfigError(f"dpi {dpi}: must be in [{_DPI_RANGE[0]}, {_DPI_RANGE[1]}]")
    output = Path(output)
    if is_special(output) or output.is_dir():
        raise ConfigError(f"{output}: the report is an HTML file with a figures folder beside "
                          "it; give a file name")
    paths, sweeps = _expand(bundle_paths)
    if not paths:
        raise BundleError(f"{bundle_paths[0]}: the sweep has no successful run to report")
    bundles = [read_bundle(p) for p in paths]
    summary = load_bundles(bundles)
    trials = load_bundles(bundles, per="trial")
    figures_dir = output.with_name(f"{output.stem}_figures")
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        tmp_dir = temp_dir(figures_dir)
    except OSError as exc:
        raise ConfigError(f"{output}: cannot write here: {exc.strerror or exc}") from None
    names: list[str] = []
    try:
        scenes = {b.path: load_scenes(b, logs) for b in bundles}
        total = sum(len(s) for s in scenes.values()) + 2
        colours = model_colours(bundles)
        # drawn, rendered and closed one at a time: a report of many trials never holds more
        # than one open figure
        figures = itertools.chain(_sweep_figures(plt, sweeps, colours),
                                  _overview_series(plt, bundles, colours),
                                  _overview_maps(plt, bundles, scenes),
                                  _scene_figures(plt, bundles, scenes, progress, 2, total))
        if progress is not None:
            progress(2, total)
        shown = []
        for k, figure in enumerate(figures):
            name = f"figure-{k:03d}.{figure_format}"
            data = _render(figure.fig, figure_format, dpi)
            (tmp_dir / name).write_bytes(data)
            names.append(name)
            if figure_format == "pdf":  # a browser does not show PDF in <img>: embed a PNG
                data = _render(figure.fig, "png", dpi)
            plt.close(figure.fig)
            figure.fig = None  # the page needs its caption and bytes only
            mime = "image/svg+xml" if figure_format == "svg" else "image/png"
            shown.append((figure, mime, data, f"{figures_dir.name}/{name}"))
        page = _html(summary, trials, shown)
        if figures_dir.exists():
            shutil.rmtree(figures_dir)
        tmp_dir.rename(figures_dir)
        write_text_atomic(output, page)
    except BaseException:
        shutil.rmtree(tmp_dir, ignore_errors=True)
        raise
    finally:
        plt.close("all")
    if save_table_to is not None:
        write_table(summary, save_table_to)
    if save_trials_to is not None:
        write_table(trials, save_trials_to, trial_columns(trials), mark_best=False)
    return ReportResult(output, [figures_dir / n for n in names], summary)


def trial_columns(trials: pd.DataFrame) -> list[str]:
    """The navigation columns of a per-trial frame that hold a value somewhere."""
    return [c for c in NAVIGATION_COLUMNS if c in trials and trials[c].notna().any()
            and (trials[c].astype(str) != "").any()]


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em; color: #222; max-width: 1800px; }
.scroll { overflow-x: auto; max-width: 100%; border: 1px solid #ddd; }
table { border-collapse: collapse; font-size: 0.78em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.45em; text-align: right; white-space: nowrap; }
th { white-space: normal; min-width: 4.5em; max-width: 9em; vertical-align: bottom; }
th.col_heading.level0 { background: #f0f0f0; text-align: left; max-width: none; }
td.col0, th.col0 { text-align: left; position: sticky; left: 0; background: #fff; }
td.best { font-weight: bold; background: #e6f4e6; }
figure { display: inline-block; margin: 0.5em; vertical-align: top; max-width: 100%; }
figcaption { font-size: 0.75em; max-width: 640px; }
img { max-width: 100%; height: auto; }
img.scene { width: 620px; }
"""


def _breakable(name: object) -> object:
    """A header that may wrap after its underscores (a zero-width space), not mid-word."""
    return name.replace("_", "_\u200b") if isinstance(name, str) else name


def _styled_table(text: pd.DataFrame, uuid: str, classes: pd.DataFrame | None = None) -> str:
    text = text.copy()
    if classes is not None:
        classes = classes.copy()
        classes.columns = classes.columns.map(lambda c: tuple(map(_breakable, c))
                                              if isinstance(c, tuple) else _breakable(c))
    text.columns = text.columns.map(lambda c: tuple(map(_breakable, c)) if isinstance(c, tuple)
                                    else _breakable(c))
    styler = text.style.hide(axis="index").set_uuid(uuid).format(escape="html") \
        .format_index(escape="html", axis=1)
    if classes is not None:
        styler = styler.set_td_classes(classes)
    return f"<div class=\"scroll\">{styler.to_html()}</div>"


def _html(summary: pd.DataFrame, trials: pd.DataFrame, figures) -> str:
    columns = metric_columns(summary)
    text = human_frame(summary, columns, grouped=True)
    classes = marked(text.map(lambda _: ""), best_rows(summary, columns), columns,
                     lambda _: "best")
    out = ["<!DOCTYPE html>", "<html lang=\"en\"><head><meta charset=\"utf-8\">",
           "<title>pafart-tools report</title>", f"<style>{_STYLE}</style></head><body>",
           "<h1>pafart-tools report</h1>", "<h2>Overview</h2>",
           "<p>One row per bundle (model:log), columns grouped; the best value of each column "
           "is marked; an empty cell has no value. Definitions: docs/metrics.md.</p>",
           _styled_table(text, "comparison", classes)]
    columns = trial_columns(trials)
    if len(trials) and columns:
        out += ["<h2>Trials</h2>",
                _styled_table(human_frame(trials, columns, grouped=False), "trials")]
    section = None
    for figure, mime, data, link in figures:
        if figure.section != section:
            section = figure.section
            if section != "Overview":
                out.append(f"<h2>{html.escape(section)}</h2>")
        encoded = base64.b64encode(data).decode()
        caption = html.escape(figure.caption)
        out.append(f"<figure><img class=\"{figure.kind}\" alt=\"{caption}\" "
                   f"src=\"data:{mime};base64,{encoded}\"><figcaption>{caption} "
                   f"(<a href=\"{html.escape(link)}\">file</a>)</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)
