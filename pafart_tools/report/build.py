"""`report`: one self-contained HTML file (figures embedded) and the same figures as PNGs."""

from __future__ import annotations

import base64
import csv
import html
import io
import math
import os
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..atomic import is_special, temp_dir, temp_file
from ..bundle import Bundle, BundleError, read_bundle
from ..errors import ConfigError
from ..metric_table import header, metric
from .scene import load_scenes

__all__ = ["TRIAL_TABLE_COLUMNS", "ReportResult", "build_report", "comparison_table", "save_table",
           "trials_table"]


@dataclass
class ReportResult:
    html: Path
    figures: list[Path]
    table: list[dict]


def comparison_table(bundles: Sequence[Bundle]) -> tuple[list[str], list[dict], dict[str, int]]:
    """Columns (every summary metric), one row per bundle, and the best row per column."""
    columns: list[str] = []
    for b in bundles:
        columns += [k for k in b.summary if k not in columns]
    rows = [{"bundle": b.label, **b.summary} for b in bundles]
    best: dict[str, int] = {}
    for col in columns:
        m = metric(col)
        values = [(i, r.get(col)) for i, r in enumerate(rows)]
        values = [(i, v) for i, v in values if isinstance(v, int | float) and not math.isnan(v)]
        if m is None or m.better is None or len(values) < 2:
            continue
        pick = min if m.better == "lower" else max
        best[col] = pick(values, key=lambda iv: iv[1])[0]
    return columns, rows, best


TRIAL_TABLE_COLUMNS = ["trial", "success", "reason", "path_length", "optimal_length", "ratio",
                       "elapsed_time", "real_aims", "predictive_aims", "stuck_count", "splits",
                       "merges", "plan_length", "plan_collision_free"]


def trials_table(bundles: Sequence[Bundle]) -> tuple[list[str], list[dict]]:
    """One row per bundle and trial: the navigation metrics of trials.csv."""
    rows = [{"bundle": b.label, **{c: t.get(c) for c in TRIAL_TABLE_COLUMNS}}
            for b in bundles for t in b.trials]
    columns = [c for c in TRIAL_TABLE_COLUMNS
               if any(r[c] is not None and r[c] != "" for r in rows)]
    return columns, rows


def _fmt(value) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        return f"{value:.6g}"
    return str(value)


def save_table(path: Path, columns: list[str], rows: list[dict], best: dict[str, int]) -> None:
    """CSV, Markdown or LaTeX, by the file's suffix; the best value per column marked."""
    suffix = _table_suffix(path)
    names = ["bundle", *columns]  # CSV: the bare keys, for programs; else with units
    headers = ["bundle", *(header(c) for c in columns)]

    def cells(i: int, row: dict, mark: Callable[[str], str]) -> list[str]:
        out = [str(row["bundle"])]
        for col in columns:
            text = _fmt(_or_nan(row.get(col)))
            out.append(mark(text) if best.get(col) == i else text)
        return out

    buffer = io.StringIO()
    if suffix == ".csv":
        writer = csv.writer(buffer)
        writer.writerow(names)
        for row in rows:
            writer.writerow([row["bundle"], *[row.get(c, "") for c in columns]])
    elif suffix == ".md":
        buffer.write("| " + " | ".join(headers) + " |\n")
        buffer.write("|" + "---|" * len(headers) + "\n")
        for i, row in enumerate(rows):
            buffer.write("| " + " | ".join(cells(i, row, lambda t: f"**{t}**")) + " |\n")
    else:
        esc = {"_": r"\_", "%": r"\%", "&": r"\&", "#": r"\#"}

        def tex(text: str) -> str:
            return "".join(esc.get(ch, ch) for ch in text)

        buffer.write("\\begin{tabular}{l" + "r" * len(columns) + "}\n")
        buffer.write(" & ".join(tex(h) for h in headers) + " \\\\\n\\hline\n")
        for i, row in enumerate(rows):
            line = cells(i, row, lambda t: "\\textbf{" + t + "}")
            buffer.write(" & ".join(tex(c) if not c.startswith("\\textbf") else
                                    "\\textbf{" + tex(c[8:-1]) + "}" for c in line) + " \\\\\n")
        buffer.write("\\end{tabular}\n")
    _atomic_write(path, buffer.getvalue())


def _table_suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".md", ".tex"):
        raise ConfigError(f"{path}: a table is written as .csv, .md or .tex")
    return suffix


def _or_nan(value):
    return float("nan") if value is None or value == "" else value


def _atomic_write(path: Path, text: str) -> None:
    if is_special(path):  # /dev/stdout, a FIFO: written through, never replaced
        with open(path, "w") as f:
            f.write(text)
        return
    fd, tmp = temp_file(path)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90, bbox_inches="tight")
    return buffer.getvalue()


def build_report(
    bundle_paths: Sequence[str | Path],
    output: str | Path,
    save_table_to: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    save_trials_to: str | Path | None = None,
    logs: Sequence[str | Path] = (),
) -> ReportResult:
    """Write ``output`` (HTML) and its figures as PNGs in ``<stem>_figures/`` beside it;
    optionally the comparison table and the per-trial table as .csv, .md or .tex.

    Each bundle's log is found where ``info.json`` says, beside the bundle, or among ``logs``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import draw_scene, draw_timeseries, timeseries_panels

    if not bundle_paths:
        raise BundleError("no bundles given")
    for table in (save_table_to, save_trials_to):
        if table is not None:
            _table_suffix(Path(table))  # refused before anything is drawn
    output = Path(output)
    if is_special(output) or output.is_dir():
        raise ConfigError(f"{output}: the report is an HTML file with a figures folder beside "
                          "it; give a file name")
    bundles = [read_bundle(p) for p in bundle_paths]
    figures_dir = output.with_name(f"{output.stem}_figures")
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        tmp_dir = temp_dir(figures_dir)
    except OSError as exc:
        raise ConfigError(f"{output}: cannot write here: {exc.strerror or exc}") from None
    figures: list[tuple[str, str, bytes]] = []  # (section, caption, png)
    try:
        by_log: dict[str, list[Bundle]] = {}
        for b in bundles:
            by_log.setdefault(b.info.get("log_name", b.path.name), []).append(b)
        scenes = {b.path: load_scenes(b, logs) for b in bundles}
        total = sum(len(s) for s in scenes.values()) + len(by_log)
        done = 0
        for log_name, group in by_log.items():
            panels = len(timeseries_panels(group))
            fig, axes = plt.subplots(panels, 1, figsize=(8, 2 * panels), sharex=True,
                                     squeeze=False)
            draw_timeseries(axes[:, 0], group)
            fig.suptitle(f"{log_name}: map quality over time", fontsize=10)
            figures.append((log_name, f"{log_name} — metrics over time", _png(fig)))
            plt.close(fig)
            done += 1
            for b in group:
                bounds = b.info.get("world_bounds") or [0, 0, 1, 1]
                gap = float(b.info.get("gap", 0.0))
                for scene in scenes[b.path]:
                    fig, ax = plt.subplots(figsize=(5, 5))
                    caption = (f"{b.label} — trial {scene.trial} "
                               f"({scene.t_start:.0f}–{scene.t_end:.0f} s), "
                               f"{len(scene.fars)} FARs at trial end")
                    draw_scene(ax, scene, bounds, gap, caption)
                    figures.append((log_name, caption, _png(fig)))
                    plt.close(fig)
                    done += 1
                    if progress is not None:
                        progress(done, total)
        columns, rows, best = comparison_table(bundles)
        trial_columns, trial_rows = trials_table(bundles)
        names = []
        for k, (_, _, png) in enumerate(figures):
            name = f"figure-{k:03d}.png"
            (tmp_dir / name).write_bytes(png)
            names.append(name)
        page = _html(columns, rows, best, figures, trial_columns, trial_rows)
        if figures_dir.exists():
            shutil.rmtree(figures_dir)
        tmp_dir.rename(figures_dir)
        _atomic_write(output, page)
    except BaseException:
        shutil.rmtree(tmp_dir, ignore_errors=True)
        raise
    if save_table_to is not None:
        save_table(Path(save_table_to), columns, rows, best)
    if save_trials_to is not None:
        save_table(Path(save_trials_to), trial_columns, trial_rows, {})
    return ReportResult(output, [figures_dir / n for n in names], rows)


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em; color: #222; }
table { border-collapse: collapse; font-size: 0.8em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
td.best { font-weight: bold; background: #e6f4e6; }
figure { display: inline-block; margin: 0.5em; vertical-align: top; }
figcaption { font-size: 0.75em; max-width: 460px; }
img.scene { width: 460px; } img.series { width: 720px; }
"""


def _html(columns, rows, best, figures, trial_columns, trial_rows) -> str:
    out = ["<!DOCTYPE html>", "<html lang=\"en\"><head><meta charset=\"utf-8\">",
           "<title>pafart-tools report</title>", f"<style>{_STYLE}</style></head><body>",
           "<h1>pafart-tools report</h1>", "<h2>Summary metrics</h2>",
           "<p>One row per bundle (model:log); the best value of each column is marked.</p>",
           "<table id=\"comparison\"><thead><tr><th>bundle</th>"]
    out += [f"<th>{html.escape(header(c))}</th>" for c in columns]
    out.append("</tr></thead><tbody>")
    for i, row in enumerate(rows):
        out.append(f"<tr><td>{html.escape(str(row['bundle']))}</td>")
        for col in columns:
            cls = " class=\"best\"" if best.get(col) == i else ""
            out.append(f"<td{cls}>{html.escape(_fmt(row.get(col, float('nan'))))}</td>")
        out.append("</tr>")
    out.append("</tbody></table>")
    if trial_rows and trial_columns:
        out += ["<h2>Trials</h2>", "<table id=\"trials\"><thead><tr><th>bundle</th>"]
        out += [f"<th>{html.escape(c)}</th>" for c in trial_columns]
        out.append("</tr></thead><tbody>")
        for row in trial_rows:
            out.append(f"<tr><td>{html.escape(str(row['bundle']))}</td>")
            out += [f"<td>{html.escape(_fmt(_or_nan(row.get(c))))}</td>" for c in trial_columns]
            out.append("</tr>")
        out.append("</tbody></table>")
    section = None
    for log_name, caption, png in figures:
        if log_name != section:
            section = log_name
            out.append(f"<h2>{html.escape(log_name)}</h2>")
        kind = "series" if "over time" in caption else "scene"
        data = base64.b64encode(png).decode()
        out.append(f"<figure><img class=\"{kind}\" alt=\"{html.escape(caption)}\" "
                   f"src=\"data:image/png;base64,{data}\"><figcaption>"
                   f"{html.escape(caption)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)
