"""Faults at the output side (issue 13): special files, full disks, signals, concurrent and
replacing writers. Nothing half-written is left, nothing that existed is destroyed."""

from __future__ import annotations

import errno
import os
import signal
import stat
import subprocess
import threading
import time
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import PAFART, error_lines, one_error_line

from cli.main import cli
from pafart_tools.atomic import exchange, remove_stale_partials, writer_lock
from pafart_tools.logio import writer as writer_module


def _partials(directory: Path) -> list[Path]:
    return [p for p in directory.iterdir() if p.name.endswith(".partial")]




def test_dev_null_is_written_through_not_replaced() -> None:
    before = os.stat("/dev/null")
    result = CliRunner().invoke(cli, ["record", "smoke", "-o", "/dev/null"])
    assert result.exit_code == 0, result.output
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev
    assert not [p for p in Path("/dev").glob(".null.*")]


def test_a_fifo_output_is_written_through(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_bytes()), daemon=True)
    reader.start()
    result = CliRunner().invoke(cli, ["record", "smoke", "-o", str(fifo)])
    reader.join(timeout=60)
    assert result.exit_code == 0, result.output
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert received and received[0][:8] == b"\x89MCAP0\r\n"


def test_a_directory_that_is_no_bundle_is_never_replaced(smoke_log: Path, tmp_path: Path):
    mine = tmp_path / "my-files"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    result = CliRunner().invoke(cli, ["replay", str(smoke_log), "-o", str(mine)])
    assert result.exit_code == 2 and "holds no bundle" in one_error_line(result)
    assert (mine / "thesis.tex").read_text() == "precious"
    result = CliRunner().invoke(cli, ["record", "smoke", "-o", str(mine)])
    assert result.exit_code == 2 and "is a directory" in one_error_line(result)


class _FullDisk:
    """A file that takes ``room`` bytes and then fails as a full disk does."""

    def __init__(self, f, room: int) -> None:
        self._f, self._room = f, room

    def write(self, data) -> int:
        self._room -= len(data)
        if self._room < 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return self._f.write(data)

    def __getattr__(self, name):
        return getattr(self._f, name)


@pytest.mark.parametrize("room", [0, 5_000, 200_000])
def test_a_full_disk_keeps_the_old_file_and_leaves_nothing(tmp_path: Path, room: int,
                                                           monkeypatch: pytest.MonkeyPatch):
    target = tmp_path / "log.mcap"
    target.write_bytes(b"the old log")
    real = writer_module.os.fdopen
    monkeypatch.setattr(writer_module.os, "fdopen", lambda fd, mode: _FullDisk(real(fd, mode),
                                                                               room))
    result = CliRunner().invoke(cli, ["record", "exp2-object-removed", "-o", str(target)])
    assert result.exit_code == 2
    assert "No space left on device" in one_error_line(result)
    assert target.read_bytes() == b"the old log" and not _partials(tmp_path)


def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    # SIGINT back to its default in the child: a test run started in the background of a
    # non-interactive shell ignores SIGINT, the child would inherit that and never see Ctrl-C
    return subprocess.Popen(PAFART + args, cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for_partial(directory: Path, process: subprocess.Popen, limit: float = 60) -> None:
    end = time.monotonic() + limit
    while not _partials(directory) and process.poll() is None and time.monotonic() < end:
        time.sleep(0.02)
    assert _partials(directory), "the writer never started"


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signals_clean_up_and_say_so(tmp_path: Path, signum: int, status: int) -> None:
    process = _start(["record", "exp3-five-trials", "-o", "log.mcap"], tmp_path)
    _wait_for_partial(tmp_path, process)
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == status, err
    assert len(error_lines(err)) == 1 and "Traceback" not in err, err
    assert not _partials(tmp_path) and not (tmp_path / "log.mcap").exists()


def test_a_killed_writers_partial_is_removed_by_the_next_one(tmp_path: Path) -> None:
    process = _start(["record", "exp3-five-trials", "-o", "log.mcap"], tmp_path)
    _wait_for_partial(tmp_path, process)
    process.kill()
    process.communicate(timeout=30)
    assert _partials(tmp_path)  # SIGKILL cannot be cleaned up after...
    assert remove_stale_partials(tmp_path / "log.mcap")  # ...but the next writer does it
    assert not _partials(tmp_path)


def test_a_second_concurrent_writer_is_refused(smoke_log: Path, tmp_path: Path) -> None:
    target = tmp_path / "bundle"
    with writer_lock(target):
        result = CliRunner().invoke(cli, ["replay", str(smoke_log), "-o", str(target)])
    assert result.exit_code == 2 and "another pafart is writing" in one_error_line(result)
    assert not target.exists() and not _partials(tmp_path)
    assert CliRunner().invoke(cli, ["replay", str(smoke_log), "-o", str(target)]).exit_code == 0


def test_replacing_a_bundle_swaps_it_whole(smoke_log: Path, tmp_path: Path) -> None:
    target = tmp_path / "bundle"
    runner = CliRunner()
    assert runner.invoke(cli, ["replay", str(smoke_log), "-o", str(target)]).exit_code == 0
    first = (target / "info.json").stat().st_ino
    assert runner.invoke(cli, ["replay", str(smoke_log), "-o", str(target), "--every", "5"]
                         ).exit_code == 0
    assert (target / "info.json").stat().st_ino != first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle"]  # no .old, no lock


def test_exchange_swaps_two_directories(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x").write_text("a")
    (b / "x").write_text("b")
    if not exchange(a, b):
        pytest.skip("renameat2(RENAME_EXCHANGE) is not available here")
    assert (a / "x").read_text() == "b" and (b / "x").read_text() == "a"


def test_a_reader_that_stops_early_gets_no_error(smoke_log: Path) -> None:
    """`pafart info LOG | head -1`: a closed pipe on stdout ends the command quietly, as
    SIGPIPE ends a C tool (141), not with an error line or a traceback."""
    process = subprocess.Popen([*PAFART, "info", str(smoke_log)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    process.stdout.close()  # before the command has started writing
    with process.stderr:
        stderr = process.stderr.read()
    assert process.wait(timeout=60) == 141 and not error_lines(stderr), stderr
