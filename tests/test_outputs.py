"""Outputs get the permissions a plain open() or mkdir() gives (the umask applies), and a
bundle moved away from its log still reports."""

from __future__ import annotations

import os
import shutil
import stat
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli.main import cli
from pafart_tools.record import record
from pafart_tools.replay import replay
from pafart_tools.report import build_report


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("mask", [0o022, 0o077])
def test_outputs_follow_the_umask(tmp_path: Path, mask: int) -> None:
    old = os.umask(mask)
    try:
        log = tmp_path / "smoke.mcap"
        record("smoke", log)
        bundle = replay(log, tmp_path / "bundle", every=10.0).path
        report = build_report([bundle], tmp_path / "report.html", tmp_path / "table.md")
        plain = tmp_path / "plain"
        plain.write_text("")
        (tmp_path / "plain-dir").mkdir()
    finally:
        os.umask(old)
    files = [log, report.html, tmp_path / "table.md", *report.figures,
             *(p for p in bundle.iterdir())]
    assert {p.name: _mode(p) for p in files} == {p.name: 0o666 & ~mask for p in files}
    assert _mode(plain) == 0o666 & ~mask
    for directory in (bundle, report.figures[0].parent, tmp_path / "plain-dir"):
        assert _mode(directory) == 0o777 & ~mask, directory


def test_a_moved_bundle_reports_by_its_relative_path(smoke_log: Path, tmp_path: Path) -> None:
    home = tmp_path / "run"
    home.mkdir()
    shutil.copy(smoke_log, home / "leg.mcap")
    replay(home / "leg.mcap", home / "bundles" / "leg-pafartna", every=10.0)
    moved = tmp_path / "elsewhere" / "run"
    shutil.move(home, moved)  # the absolute path in info.json is gone; the relative one holds
    result = CliRunner().invoke(cli, ["report", str(moved / "bundles" / "leg-pafartna"),
                                      "-o", str(tmp_path / "r.html")])
    assert result.exit_code == 0, result.output


def test_a_bundle_without_its_log_names_it_and_takes_log(smoke_log: Path, tmp_path: Path) -> None:
    log = tmp_path / "leg.mcap"
    shutil.copy(smoke_log, log)
    bundle = replay(log, tmp_path / "b" / "leg-pafartna", every=10.0)
    sha = bundle.info["log_sha256"]
    shutil.move(bundle.path, tmp_path / "moved")
    kept = tmp_path / "archive" / "renamed.mcap"
    kept.parent.mkdir()
    log.rename(kept)
    runner = CliRunner()
    result = runner.invoke(cli, ["report", str(tmp_path / "moved"), "-o", str(tmp_path / "r.html")])
    assert result.exit_code == 2
    assert "leg" in result.output and sha in result.output and "--log" in result.output
    assert not (tmp_path / "r.html").exists()
    other = tmp_path / "other.mcap"
    record("smoke", other, seed=99)  # same name pattern, other bytes: refused by its sha256
    result = runner.invoke(cli, ["report", str(tmp_path / "moved"), "-o", str(tmp_path / "r.html"),
                                 "--log", str(other)])
    assert result.exit_code == 2
    result = runner.invoke(cli, ["report", str(tmp_path / "moved"), "-o", str(tmp_path / "r.html"),
                                 "--log", str(other), "--log", str(kept)])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "r.html").is_file()
