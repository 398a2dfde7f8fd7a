"""One metric table: what replay computes, the bundle holds, compare gates and the docs list
are the same names, read from pafart_tools.metric_table."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pafart_tools import metric_table
from pafart_tools import replay as replay_module
from pafart_tools.compare import load_rules
from pafart_tools.metric_table import EVALUATION_METRICS, METRICS, header, summary_keys
from pafart_tools.replay import TIMESERIES_COLUMNS, replay

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("model", ["pafartna", "grid"])
def test_every_computed_metric_is_in_the_table_and_the_reverse(smoke_log: Path, tmp_path: Path,
                                                               model: str) -> None:
    result = replay(smoke_log, tmp_path / "b", model=model, every=2.0)
    summary = json.loads((result.path / "summary.json").read_text())
    assert sorted(summary) == sorted(summary_keys())
    for row in result.timeseries:
        assert set(EVALUATION_METRICS) <= set(row) <= set(TIMESERIES_COLUMNS)
    header_line = (result.path / "timeseries.csv").read_text().splitlines()[0]
    assert header_line.split(",") == TIMESERIES_COLUMNS


def test_a_metric_the_table_does_not_know_is_not_dropped(smoke_log: Path, tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    computed = replay_module.map_metrics
    monkeypatch.setattr(replay_module, "map_metrics",
                        lambda *a: {**computed(*a), "sneaky_metric": 1.0})
    with pytest.raises(ValueError, match="sneaky_metric"):
        replay(smoke_log, tmp_path / "b", every=2.0)
    assert not (tmp_path / "b").exists()


def test_compare_gates_what_the_table_says() -> None:
    rules = load_rules()
    for name, rule in rules.items():
        m = metric_table.metric(name)
        assert m is not None and rule.better == m.better
    assert {m.name for m in METRICS if m.gate is not None} <= set(rules)
    assert set(rules) <= set(summary_keys())


def test_docs_list_the_table() -> None:
    docs = (ROOT / "docs" / "metrics.md").read_text()
    assert metric_table.markdown_table() in docs, (
        "docs/metrics.md's table is stale: paste the output of python -c 'from "
        "pafart_tools.metric_table import markdown_table; print(markdown_table())'")


def test_headers_carry_units() -> None:
    assert header("false_occupied_area") == "false_occupied_area (m²)"
    assert header("us_per_scan") == "us_per_scan (µs)"
    assert header("free_intrusion_mean") == "free_intrusion_mean"  # a fraction: no unit
    assert header("not_a_metric") == "not_a_metric"
