"""Outputs are built under a hidden temporary name beside their target and moved into place
whole, so an error, Ctrl-C or SIGTERM leaves nothing half-written and an existing file intact.

- Permissions: ``tempfile`` creates 0600/0700; outputs get what a plain ``open()`` or
  ``mkdir()`` would (0666/0777 less the umask), since a log or report is meant to be shared.
- Names: ``.NAME.pafart-PID-XXXX.partial``. A partial whose process is gone (SIGKILL, a power
  cut) is stale: the next writer of the same target removes it.
- Special files: a target that exists and is not a regular file or directory (``/dev/null``, a
  FIFO) is never replaced by a rename; callers write through it (``is_special``).
- Directories (bundles) are swapped in with one ``renameat2(RENAME_EXCHANGE)`` where Linux has
  it, and a lock beside the target refuses a second concurrent writer.
"""

from __future__ import annotations

import ctypes
import errno
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import OutputError

__all__ = ["exchange", "is_special", "remove_stale_partials", "temp_dir", "temp_file",
           "umask", "write_text_atomic", "writer_lock"]

_TAG = "pafart"


def umask() -> int:
    """The process's umask, read without changing it where the system allows."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # elsewhere: the only portable way to read it is to set it
    os.umask(mask)
    return mask


def is_special(path: Path) -> bool:
    """An existing target that is neither a regular file nor a directory (device, FIFO,
    socket): written through, never replaced."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_partials(target: Path) -> list[Path]:
    """Remove the partials of ``target`` left by processes that no longer run."""
    removed = []
    for path in target.parent.glob(f".{target.name}.{_TAG}-*-*.partial"):
        try:
            pid = int(path.name[len(target.name) + len(_TAG) + 3:].split("-", 1)[0])
        except ValueError:
            continue
        if pid != os.getpid() and not _alive(pid):
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)
            removed.append(path)
    return removed


def _prefix(target: Path) -> str:
    return f".{target.name}.{_TAG}-{os.getpid()}-"


def temp_file(target: Path) -> tuple[int, Path]:
    """An open file descriptor and the path of a new hidden file beside ``target``."""
    remove_stale_partials(target)
    fd, tmp = tempfile.mkstemp(prefix=_prefix(target), suffix=".partial", dir=target.parent)
    try:
        os.chmod(tmp, 0o666 & ~umask())
    except BaseException:  # a full disk, or Ctrl-C right after the file appeared
        os.close(fd)
        os.unlink(tmp)
        raise
    return fd, Path(tmp)


def temp_dir(target: Path) -> Path:
    """A new hidden directory beside ``target``."""
    remove_stale_partials(target)
    tmp = Path(tempfile.mkdtemp(prefix=_prefix(target), suffix=".partial", dir=target.parent))
    try:
        tmp.chmod(0o777 & ~umask())
    except BaseException:
        tmp.rmdir()
        raise
    return tmp


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def write_text_atomic(path: Path, content: str | bytes) -> None:
    """Write a whole small file: into a hidden sibling, then renamed over ``path``; a device
    or FIFO (``/dev/stdout``) is written through, never replaced."""
    data = content.encode() if isinstance(content, str) else content
    if is_special(path):
        with open(path, "wb") as f:
            f.write(data)
        return
    fd, tmp = temp_file(path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths in one step (Linux ``renameat2``); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


@contextmanager
def writer_lock(target: Path) -> Iterator[None]:
    """Hold ``.NAME.pafart.lock`` beside ``target``; a second writer is refused at once. The
    lock file is removed on release (a writer that locked a file already unlinked notices that
    the name no longer points at its file, and is refused too)."""
    import fcntl

    lock = target.parent / f".{target.name}.{_TAG}.lock"
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~umask())
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if os.stat(lock).st_ino != os.fstat(fd).st_ino:
                raise BlockingIOError
        except (BlockingIOError, FileNotFoundError):
            raise OutputError(f"{target}: another pafart is writing it now") from None
        try:
            yield
        finally:
            lock.unlink(missing_ok=True)
    finally:
        os.close(fd)
