"""Bundles are outside input too (issue 13): `compare` refuses what it cannot compare, and the
bundle readers of `compare` and `report` end every damage with one line and exit status 2."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli.main import cli
from pafart_tools.replay import replay


@pytest.fixture(scope="module")
def bundle(tmp_path_factory: pytest.TempPathFactory, smoke_log: Path) -> Path:
    return replay(smoke_log, tmp_path_factory.mktemp("b") / "pafartna", every=5.0).path


def _summary(edit: Callable[[dict], object]) -> Callable[[Path], None]:
    def damage(b: Path) -> None:
        data = json.loads((b / "summary.json").read_text())
        edit(data)
        (b / "summary.json").write_text(json.dumps(data))
    return damage


def _text(name: str, change: Callable[[str], str]) -> Callable[[Path], None]:
    def damage(b: Path) -> None:
        (b / name).write_text(change((b / name).read_text()))
    return damage


def _info(key: str, value) -> Callable[[Path], None]:
    def damage(b: Path) -> None:
        data = json.loads((b / "info.json").read_text())
        data[key] = value
        (b / "info.json").write_text(json.dumps(data))
    return damage


DAMAGE = {
    "NaN literal": (_summary(lambda d: d.update(rejection=float("nan"))), "rejection"),
    "inf number": (_summary(lambda d: d.update(rejection=float("inf"))), "rejection"),
    "huge integer": (_summary(lambda d: d.update(phantom_fars=10**400)), "phantom_fars"),
    "true as a value": (_summary(lambda d: d.update(map_f1=True)), "map_f1"),
    "empty summary": (_summary(lambda d: d.clear()), "metric"),
    "another format": (_info("bundle_format", 2), "bundle format"),
    "nested JSON": (_text("summary.json", lambda t: "[" * 100_000 + "]" * 100_000),
                    "summary.json"),
    "model not text": (_info("model", ["x"]), "model"),
    "long trials row": (_text("trials.csv", lambda t: t.replace("\n", ",1,2,3\n", 2)
                              .replace(",1,2,3\n", "\n", 1)), "more fields"),
    "short trials row": (_text("trials.csv", lambda t: t.rstrip("\n").rsplit(",", 3)[0] + "\n"),
                         "fewer fields"),
    "text in timeseries": (_text("timeseries.csv", lambda t: t.replace("\n5.", "\nabc", 1)
                                 if "\n5." in t else t.replace("\n", "\nabc", 1)), "t must be"),
}


@pytest.mark.parametrize("case", sorted(DAMAGE))
@pytest.mark.parametrize("side", ["base", "new"])
def test_compare_refuses_what_it_cannot_compare(bundle: Path, tmp_path: Path, case: str,
                                                side: str) -> None:
    damage, says = DAMAGE[case]
    bad = tmp_path / "bad"
    shutil.copytree(bundle, bad)
    damage(bad)
    pair = [str(bad), str(bundle)] if side == "base" else [str(bundle), str(bad)]
    result = CliRunner().invoke(cli, ["compare", *pair])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and says in lines[0] and "Traceback" not in result.output, lines


@pytest.mark.parametrize("case", ["damaged map", "world_bounds text", "NaN literal",
                                  "another format", "huge integer", "short trials row",
                                  "text in timeseries"])
def test_report_refuses_damaged_bundles(bundle: Path, tmp_path: Path, case: str) -> None:
    bad = tmp_path / "bad"
    shutil.copytree(bundle, bad)
    if case == "damaged map":
        data = (bad / "map.mcap").read_bytes()
        middle = len(data) // 2
        (bad / "map.mcap").write_bytes(data[:middle] + b"\xff" * 256 + data[middle + 256:])
    elif case == "world_bounds text":
        _info("world_bounds", "x")(bad)
    else:
        DAMAGE[case][0](bad)
    result = CliRunner().invoke(cli, ["report", str(bad), "-o", str(tmp_path / "r.html")])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    assert not (tmp_path / "r.html").exists()
