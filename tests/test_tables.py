"""Tables through pandas: ``load_bundles`` and every written format agree with the bundle files,
read back by parsers of their own; one missing-value convention; best values marked right."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
from pathlib import Path

import pytest

from pafart_tools.bundle import load_bundles
from pafart_tools.metric_table import header, metric
from pafart_tools.replay import replay
from pafart_tools.tables import TABLE_FORMATS, metric_columns, write_table


@pytest.fixture(scope="module")
def bundles(tmp_path_factory: pytest.TempPathFactory, smoke_log: Path) -> list[Path]:
    out = tmp_path_factory.mktemp("tables")
    made = [replay(smoke_log, out / m, model=m).path for m in ("pafartna", "grid")]
    # a third with a missing value, as a bundle of a log without some metric would have
    holey = out / "holey"
    shutil.copytree(made[0], holey)
    summary = json.loads((holey / "summary.json").read_text())
    summary["rejection"] = None
    (holey / "summary.json").write_text(json.dumps(summary))
    return [*made, holey]


def _summaries(bundles: list[Path]) -> list[dict]:
    return [json.loads((b / "summary.json").read_text()) for b in bundles]


def _csv_rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _same(cell, value) -> bool:
    if value is None:
        return cell in ("", None) or (isinstance(cell, float) and math.isnan(cell))
    return float(cell) == float(value)


def test_load_bundles_per_run_equals_summary_json(bundles: list[Path]) -> None:
    frame = load_bundles(bundles)
    assert len(frame) == len(bundles)
    for (_, row), summary, path in zip(frame.iterrows(), _summaries(bundles), bundles,
                                       strict=True):
        info = json.loads((path / "info.json").read_text())
        assert row["bundle"] == str(path) and row["model"] == info["model"]
        assert row["log"] == info["log_name"] and row["log_sha256"] == info["log_sha256"]
        for name, value in info["params"].items():
            assert row[name] == value, name
        for key, value in summary.items():
            assert _same(row[key], value), key


@pytest.mark.parametrize(("per", "file"), [("trial", "trials.csv"),
                                            ("evaluation", "timeseries.csv")])
def test_load_bundles_per_trial_and_evaluation_equal_the_csv(bundles: list[Path], per: str,
                                                              file: str) -> None:
    frame = load_bundles(bundles, per=per)
    expected = [(str(b), r) for b in bundles for r in _csv_rows(b / file)]
    assert len(frame) == len(expected)
    for (_, row), (bundle, raw) in zip(frame.iterrows(), expected, strict=True):
        assert row["bundle"] == bundle
        for key, text in raw.items():
            got = row[key]
            if text == "":
                assert got is None or (isinstance(got, float) and math.isnan(got)), key
            elif re.fullmatch(r"-?[0-9.e+-]+|nan|inf", text):
                assert float(got) == float(text), key
            else:
                assert str(got) == text, key


def test_load_bundles_refuses_an_unknown_level(bundles: list[Path]) -> None:
    with pytest.raises(ValueError, match="per must be one of"):
        load_bundles(bundles, per="scan")


def _markdown(path: Path) -> tuple[list[str], list[list[str]]]:
    lines = [line.strip() for line in path.read_text().splitlines() if line.strip()]
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in lines]
    return cells[0], cells[2:]


def _latex(path: Path) -> tuple[list[str], list[list[str]]]:
    text = path.read_text()
    assert "\\toprule" in text and "\\midrule" in text and "\\bottomrule" in text
    assert "\\hline" not in text
    body = text.split("\\midrule")[1].split("\\bottomrule")[0]
    head = text.split("\\toprule")[1].split("\\midrule")[0].strip().splitlines()[-1]
    def split(line: str) -> list[str]:
        return [c.strip() for c in line.strip().removesuffix("\\\\").split("&")]
    return split(head), [split(line) for line in body.strip().splitlines()]


def _plain(cell: str, fmt: str) -> tuple[str, bool]:
    """A human cell without its best-value mark, and whether it had one."""
    bold = {".md": r"\*\*(.*)\*\*", ".tex": r"\\textbf\{(.*)\}"}[fmt]
    m = re.fullmatch(bold, cell)
    return (m.group(1), True) if m else (cell, False)


@pytest.mark.parametrize("fmt", TABLE_FORMATS)
def test_every_format_equals_summary_json(bundles: list[Path], tmp_path: Path, fmt: str) -> None:
    if fmt == ".parquet":
        pytest.importorskip("pyarrow")
    frame = load_bundles(bundles)
    path = write_table(frame, tmp_path / f"table{fmt}")
    summaries = _summaries(bundles)
    keys = metric_columns(frame)
    if fmt in (".csv", ".json", ".parquet"):
        if fmt == ".csv":
            rows = _csv_rows(path)
        elif fmt == ".json":
            rows = json.loads(path.read_text())
        else:
            import pandas as pd
            rows = pd.read_parquet(path).to_dict("records")
        assert len(rows) == len(summaries)
        for row, summary in zip(rows, summaries, strict=True):
            for key, value in summary.items():
                assert _same(row[key], value), key
        if fmt == ".json":  # the missing value is JSON's null, not NaN or a string
            assert rows[2]["rejection"] is None
        return
    head, body = (_markdown if fmt == ".md" else _latex)(path)
    unit = {".md": header, ".tex": lambda k: header(k).replace("_", "\\_").replace(
        "²", "\\textsuperscript{2}").replace("µ", "\\textmu{}").replace("×", "$\\times$")}[fmt]
    assert head == ["label", *(unit(k) for k in keys)]
    marks: dict[str, list[int]] = {}
    for i, (cells, summary) in enumerate(zip(body, summaries, strict=True)):
        for key, cell in zip(keys, cells[1:], strict=True):
            text, bold = _plain(cell, fmt)
            value = summary[key]
            assert text == ("" if value is None else f"{value:.6g}"), (key, cell)
            if bold:
                marks.setdefault(key, []).append(i)
    for key in keys:  # the marks: exactly the rows that hold the best value
        m = metric(key)
        values = [s[key] for s in summaries if s[key] is not None]
        if m.better is None or len(values) < 2:
            assert key not in marks, key
            continue
        top = min(values) if m.better == "lower" else max(values)
        assert marks.get(key) == [i for i, s in enumerate(summaries) if s[key] == top], key


def test_a_table_format_is_refused_before_writing(bundles: list[Path], tmp_path: Path) -> None:
    from pafart_tools.errors import ConfigError

    with pytest.raises(ConfigError, match=r"table\.xlsx: a table is written as"):
        write_table(load_bundles(bundles), tmp_path / "table.xlsx")
    assert not list(tmp_path.iterdir())


def test_legend_colours_match_lines_one_colour_per_model(bundles: list[Path]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgba

    from pafart_tools.bundle import read_bundle
    from pafart_tools.report.plots import draw_timeseries, timeseries_panels

    read = [read_bundle(b) for b in bundles[:2]]
    panels = timeseries_panels(read)
    fig, axes = plt.subplots(len(panels), 1)
    draw_timeseries(list(axes), read)
    colour_of: dict[str, tuple] = {}
    for ax, (keys, _) in zip(axes, panels, strict=True):
        lines = {line.get_label(): line for line in ax.get_lines()
                 if not line.get_label().startswith("_")}
        legend = ax.get_legend()
        assert legend is not None, keys
        shown = {t.get_text(): h for t, h in zip(legend.get_texts(), legend.legend_handles,
                                                  strict=True)}
        assert set(shown) == set(lines), keys
        for label, handle in shown.items():
            assert to_rgba(handle.get_color()) == to_rgba(lines[label].get_color()), label
            assert handle.get_linestyle() == lines[label].get_linestyle(), label
            model = label.split()[0]
            colour_of.setdefault(model, to_rgba(lines[label].get_color()))
            assert colour_of[model] == to_rgba(lines[label].get_color()), (model, keys)
    assert len(set(colour_of.values())) == len(colour_of) == 2
    plt.close(fig)


def test_a_bundle_without_trials_gives_an_empty_table_in_every_format(bundles: list[Path],
                                                                      tmp_path: Path) -> None:
    empty = tmp_path / "no-trials"
    shutil.copytree(bundles[0], empty)
    header_line = (empty / "trials.csv").read_text().splitlines()[0]
    (empty / "trials.csv").write_text(header_line + "\n")  # a log without trial events
    trials = load_bundles([empty], per="trial")
    assert len(trials) == 0 and {"bundle", "label", "model", "log"} <= set(trials.columns)
    for fmt in TABLE_FORMATS:
        if fmt == ".parquet":
            pytest.importorskip("pyarrow")
        assert write_table(trials, tmp_path / f"t{fmt}").is_file()
    out = tmp_path / "r.html"
    from click.testing import CliRunner

    from cli.main import cli
    result = CliRunner().invoke(cli, ["report", str(empty), "-o", str(out), "--save-trials",
                                      str(tmp_path / "trials.md")])
    assert result.exit_code == 0, result.output
