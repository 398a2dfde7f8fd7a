"""The README's Python examples run as written, each from an empty directory."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"^```python\n(.*?)^```", README.read_text(), flags=re.S | re.M)


def test_the_readme_has_python_examples() -> None:
    assert len(BLOCKS) >= 2


@pytest.mark.parametrize("k", range(len(BLOCKS)))
def test_readme_python_block_runs_from_an_empty_directory(k: int, tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, "-c", BLOCKS[k]], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300, check=False)
    assert out.returncode == 0, f"README block {k + 1} failed:\n{BLOCKS[k]}\n{out.stderr}"


SHELL = [b for b in re.findall(r"^```bash\n(.*?)^```", README.read_text(), flags=re.S | re.M)[1:]
         if all(line.startswith("pafart ") for line in b.strip().splitlines())]


def test_the_readme_has_shell_examples() -> None:
    assert SHELL


@pytest.mark.parametrize("k", range(len(SHELL)))
def test_readme_shell_block_of_pafart_commands_runs(k: int, tmp_path: Path) -> None:
    """The README's shell examples that are pafart commands only (not its set-up, which .ci/run
    runs in a fresh venv, nor the benchmarks)."""
    pafart = str(Path(sys.executable).parent / "pafart")
    script = SHELL[k].replace("pafart ", f"{pafart} ")
    out = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path,
                         capture_output=True, text=True, timeout=600, check=False)
    assert out.returncode == 0, f"README shell block failed:\n{SHELL[k]}\n{out.stderr}"


@pytest.mark.parametrize("page", [README, *sorted((README.parent / "docs").glob("*.md"))],
                         ids=lambda p: p.name)
def test_links_point_at_files_in_the_repository(page: Path) -> None:
    """A clone has no shared/: the README and docs/ link only to files the repository holds."""
    text = page.read_text()
    assert "shared/" not in text
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
        if "://" not in target:
            assert (page.parent / target).exists(), f"{page.name} links to missing {target}"
