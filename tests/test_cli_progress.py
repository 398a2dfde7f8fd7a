"""Long commands show click's progress bar on a terminal and say nothing when stderr is not
one (issue 11: `pafart import` ran silently)."""

from __future__ import annotations

import io
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

import cli.progress as progress_module
from cli.main import cli

REAL = Path(__file__).resolve().parents[1] / "datasets" / "real"
INTEL = REAL / "intel-lab-gfs-corrected" / "intel-corrected.log.gz"
PEOPLE = REAL / "leg-tracker-stationary-people-bag" / "demo_stationary_simple_environment.bag"


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _commands(tmp: Path, smoke_log: Path) -> dict[str, list[str]]:
    return {
        "recording": ["record", "smoke", "-o", str(tmp / "s.mcap")],
        "importing intel": ["import", "carmen", str(INTEL), "-o", str(tmp / "i.mcap")],
        "importing demo": ["import", "rosbag", str(PEOPLE), "-o", str(tmp / "p.mcap"),
                           "--static-pose", "0,0,0"],
        "replaying": ["replay", str(smoke_log), "-o", str(tmp / "b")],
    }


@pytest.mark.parametrize("label", ["recording", "importing intel", "importing demo", "replaying"])
def test_progress_on_a_terminal_only(label: str, smoke_log: Path, tmp_path: Path,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    args = _commands(tmp_path, smoke_log)[label]
    quiet = CliRunner().invoke(cli, args)
    assert quiet.exit_code == 0, quiet.output
    lines = [ln for ln in quiet.stderr.splitlines() if "compiling numba kernels" not in ln]
    assert lines == []

    terminal = _Terminal()
    monkeypatch.setattr(progress_module.click, "get_text_stream", lambda name: terminal)
    shown = CliRunner().invoke(cli, args)
    assert shown.exit_code == 0, shown.output
    drawn = terminal.getvalue()
    assert drawn.startswith(f"\r{label}") and re.search(r"\[#+\]", drawn), drawn  # ends full
