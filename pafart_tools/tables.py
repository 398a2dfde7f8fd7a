"""Tables of bundles, written with pandas: one layout, one missing-value convention.

Machine formats (``.csv``, ``.json``, ``.parquet``) hold the tidy frame of
``bundle.load_bundles`` as it is: bare column names, full precision. Human formats (``.md``,
``.tex`` and the report's HTML) show a label column and the metric columns with their units,
grouped (map quality / compactness / speed / run) where the format can group, the best value
of each column in bold. A missing value is NaN in the frame, ``null`` in JSON and an empty cell
in every text table.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from .atomic import write_text_atomic
from .bundle import json_safe
from .errors import ConfigError
from .metric_table import header, metric, summary_keys

__all__ = ["GROUPS", "NAVIGATION_COLUMNS", "TABLE_FORMATS", "best_rows", "check_table_path",
           "human_frame", "marked", "metric_columns", "table_text", "write_table"]

TABLE_FORMATS = (".csv", ".md", ".tex", ".json", ".parquet")
# The navigation columns of trials.csv a per-trial table shows, in this order.
NAVIGATION_COLUMNS = ["trial", "success", "reason", "path_length", "optimal_length", "ratio",
                 "elapsed_time", "real_aims", "predictive_aims", "stuck_count", "splits",
                 "merges", "plan_length", "plan_collision_free"]


def check_table_path(path: str | Path) -> str:
    """The table format ``path`` names by its suffix; refused before any work is done."""
    suffix = Path(path).suffix.lower()
    if suffix not in TABLE_FORMATS:
        raise ConfigError(f"{path}: a table is written as {', '.join(TABLE_FORMATS)}")
    if suffix == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ConfigError(f"{path}: writing parquet needs pyarrow "
                              "(pip install pyarrow)") from None
    return suffix


GROUPS = ("map quality", "compactness", "speed", "run")


def metric_columns(frame: pd.DataFrame) -> list[str]:
    """The frame's metric columns by group (``GROUPS``), in summary.json's order within one."""
    order = {k: i for i, k in enumerate(summary_keys())}
    found = [c for c in frame.columns if metric(c) is not None]
    return sorted(found, key=lambda c: (GROUPS.index(metric(c).table_group),
                                        order.get(c, len(order))))


def best_rows(frame: pd.DataFrame, columns: Sequence[str]) -> dict[str, list[int]]:
    """Per metric column with a direction and two or more values, the positions of the best
    (every row that ties with it)."""
    best = {}
    for col in columns:
        m = metric(col)
        values = pd.to_numeric(frame[col], errors="coerce").reset_index(drop=True)
        if m is None or m.better is None or values.notna().sum() < 2:
            continue
        top = values.min() if m.better == "lower" else values.max()
        best[col] = [int(i) for i in values.index[values == top]]
    return best


def _cell(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def human_frame(frame: pd.DataFrame, columns: Sequence[str], grouped: bool = True
                ) -> pd.DataFrame:
    """``label`` and ``columns`` as text cells, headers with units; with ``grouped`` the
    columns are a (group, header) MultiIndex, the label's group empty."""
    out = pd.DataFrame({"label": frame["label"].astype(str).to_numpy()})
    for col in columns:
        out[header(col)] = [_cell(v) for v in frame[col].tolist()]
    if grouped:
        groups = [""] + [(metric(c).table_group if metric(c) else "") for c in columns]
        out.columns = pd.MultiIndex.from_arrays([groups, list(out.columns)])
    return out


def marked(text: pd.DataFrame, best: dict[str, list[int]], columns: Sequence[str], mark
            ) -> pd.DataFrame:
    """``text`` with ``mark(cell)`` on each best cell (``mark`` may also name a CSS class)."""
    out = text.copy()
    for col, rows in best.items():
        j = 1 + list(columns).index(col)
        for row in rows:
            out.iat[row, j] = mark(text.iat[row, j])
    return out


_TEX = {"_": r"\_", "%": r"\%", "&": r"\&", "#": r"\#", "$": r"\$", "{": r"\{", "}": r"\}",
        "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "\\": r"\textbackslash{}",
        "²": r"\textsuperscript{2}", "µ": r"\textmu{}", "×": r"$\times$"}


def _tex(text: str) -> str:
    """A header for LaTeX: special characters escaped, the units' symbols as commands."""
    return "".join(_TEX.get(ch, ch) for ch in str(text))


def table_text(frame: pd.DataFrame, suffix: str, columns: Sequence[str] | None = None,
               mark_best: bool = True) -> str | bytes:
    """The table as the format of ``suffix`` (``check_table_path``); ``columns``: the columns a
    human format shows (default: the metric columns)."""
    if suffix == ".csv":
        return frame.to_csv(index=False)
    if suffix == ".json":  # not to_json: it rounds to 15 digits, a float needs 17
        return json.dumps(json_safe(frame.to_dict("records")), indent=2,
                          ensure_ascii=False) + "\n"
    if suffix == ".parquet":
        buffer = io.BytesIO()
        frame.astype({c: str for c in frame.columns if frame[c].dtype == object}) \
            .to_parquet(buffer, index=False)
        return buffer.getvalue()
    columns = list(metric_columns(frame) if columns is None else columns)
    best = best_rows(frame, columns) if mark_best else {}
    if suffix == ".md":
        text = marked(human_frame(frame, columns, grouped=False), best, columns,
                       lambda t: f"**{t}**")
        return text.to_markdown(index=False, disable_numparse=True, colalign=(
            "left", *["right"] * len(columns))) + "\n"
    text = human_frame(frame, columns, grouped=any(metric(c) for c in columns))
    bold = marked(text.map(lambda _: ""), best, columns, lambda _: "textbf: --rwrap;")
    styler = text.style.hide(axis="index").format(escape="latex") \
        .format_index(_tex, axis=1).apply(lambda _: bold, axis=None)
    return styler.to_latex(hrules=True, multicol_align="c",
                           column_format="l" + "r" * len(columns))


def write_table(frame: pd.DataFrame, path: str | Path, columns: Sequence[str] | None = None,
                mark_best: bool = True) -> Path:
    """Write ``frame`` to ``path`` in the format its suffix names, atomically (a device or FIFO
    is written through)."""
    path = Path(path)
    write_text_atomic(path, table_text(frame, check_table_path(path), columns, mark_best))
    return path
