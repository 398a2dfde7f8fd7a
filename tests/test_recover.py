"""`pafart recover` (issue 13): a log cut off at any byte becomes a valid, indexed log of its
complete part, which info and replay read; `pafart info` on the cut file points at recover."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from cli.main import cli
from pafart_tools.errors import LogError
from pafart_tools.logio import open_log
from pafart_tools.logio.recover import recover_log
from pafart_tools.record import record
from pafart_tools.replay import replay


@pytest.fixture(scope="module")
def full(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    path = tmp_path_factory.mktemp("full") / "exp2.mcap"
    record("exp2-object-removed", path)
    return path.read_bytes()


def _messages(path: Path) -> int:
    with open(path, "rb") as f:
        return make_reader(f).get_summary().statistics.message_count


def test_a_complete_log_is_recovered_whole(full: bytes, tmp_path: Path) -> None:
    (tmp_path / "full.mcap").write_bytes(full)
    s = recover_log(tmp_path / "full.mcap", tmp_path / "copy.mcap")
    assert not s.stopped and s.dropped == 0
    assert s.messages == _messages(tmp_path / "full.mcap") == _messages(tmp_path / "copy.mcap")


@settings(max_examples=12, deadline=None)
@given(fraction=st.floats(0.0, 1.0))
def test_a_log_cut_at_any_byte_recovers_to_a_readable_log(full: bytes, tmp_path_factory,
                                                          fraction: float) -> None:
    work = tmp_path_factory.mktemp("cut")
    cut = work / "cut.mcap"
    cut.write_bytes(full[: int(fraction * len(full))])
    try:
        s = recover_log(cut, work / "recovered.mcap")
    except LogError as exc:  # nothing complete before the cut: said, and nothing written
        assert "no complete message" in str(exc) or "not an MCAP file" in str(exc)
        assert not (work / "recovered.mcap").exists()
        return
    assert s.kept_bytes <= len(cut.read_bytes())
    with open_log(work / "recovered.mcap") as log:
        steps = [step for step in log.steps() if step.laser is not None]
    if steps:  # every kept step is whole: replay reads it to the end
        assert all(step.odom is not None for step in steps)
        replay(work / "recovered.mcap", work / "bundle", every=5.0)


def test_info_on_a_cut_log_names_recover_and_recover_reports(full: bytes, tmp_path: Path):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full[: len(full) * 2 // 3])
    runner = CliRunner()
    info = runner.invoke(cli, ["info", str(cut)])
    assert info.exit_code == 2 and "pafart recover" in info.stderr
    result = runner.invoke(cli, ["recover", str(cut), "-o", str(tmp_path / "ok.mcap")])
    assert result.exit_code == 0 and "messages" in result.output and "%" in result.output
    assert runner.invoke(cli, ["info", str(tmp_path / "ok.mcap")]).exit_code == 0


@pytest.mark.parametrize("content", [b"", b"not a log", b"\x89MCAP0\r\n"])
def test_nothing_to_recover_is_one_line(tmp_path: Path, content: bytes) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    result = CliRunner().invoke(cli, ["recover", str(bad), "-o", str(tmp_path / "o.mcap")])
    assert result.exit_code == 2 and result.stderr.count("\n") == 1 and "bad.mcap" in result.stderr
    assert not (tmp_path / "o.mcap").exists()
    result = CliRunner().invoke(cli, ["recover", str(bad), "-o", str(bad)])
    assert result.exit_code == 2 and bad.read_bytes() == content
