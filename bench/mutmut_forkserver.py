"""A fork server for mutation runs: pytest on a mutant without paying for the imports.

A killed mutant costs a pytest start: ~4.3 s on this VM for a test that runs in 0.01 s, of which
~2.7 s import numpy, pandas, numba, matplotlib, hypothesis and pytest. The server imports them
once; each run forks, forgets the project's own modules (so the child reads the mutated source
from disk) and calls ``pytest.main`` in the fork.

    python mutmut_forkserver.py serve SOCKET      (in the tree; env: as the runs need it)
    python mutmut_forkserver.py run SOCKET ARGS   (pytest's exit status; closing it stops the run)

The client imports nothing heavy, so it starts in ~30 ms; killing it (``timeout``) kills the
fork. A client that finds no server stops the mutmut it runs under rather than fail (a failure
would count as a kill). Numba reads its settings at import: one server serves one setting
(JIT off or on).
"""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import subprocess
import sys
from pathlib import Path

OWN = ("pafart_tools", "tests", "cli", "mutmut_config", "conftest")
PROBE = """
import importlib, pkgutil, sys
import hypothesis, pytest, pafart_tools
for module in pkgutil.walk_packages(pafart_tools.__path__, "pafart_tools."):
    importlib.import_module(module.name)
print("\\n".join(sorted(sys.modules)))
"""


def _own(name: str) -> bool:
    return any(name == own or name.startswith(own + ".") for own in OWN)


def _preload() -> None:
    """Import every third-party module a run of the project imports (found in a probe)."""
    import contextlib
    import importlib

    names = subprocess.run([sys.executable, "-c", PROBE], check=True, capture_output=True,
                           text=True).stdout.split()
    for name in names:
        if not _own(name) and not name.startswith("__"):
            # a module the probe imported lazily may not import alone: it is not needed
            with contextlib.suppress(Exception):
                importlib.import_module(name)


def _child(request: dict, conn: socket.socket) -> None:
    for name in [n for n in sys.modules if _own(n)]:
        del sys.modules[name]
    os.chdir(request["cwd"])
    sys.path[:0] = [request["cwd"]]
    sink = os.open(os.devnull, os.O_WRONLY)
    os.dup2(sink, 1)
    os.dup2(sink, 2)
    import pytest

    try:
        # hypothesis, a pytest plugin, is imported already: its code cannot be rewritten
        status = int(pytest.main([*request["args"], "-W",
                                  "ignore::pytest.PytestAssertRewriteWarning"]))
    except BaseException:  # any end the mutant causes is a failing run
        status = 1
    conn.sendall(f"{status}\n".encode())
    os._exit(0)


def serve(path: str) -> None:
    _preload()
    if os.path.exists(path):
        os.unlink(path)
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(path)
    server.listen(1)
    while True:
        conn, _ = server.accept()
        with conn:
            request = json.loads(conn.makefile().readline())
            pid = os.fork()
            if pid == 0:
                server.close()
                _child(request, conn)
            while True:  # the fork's end, or the client gone (timed out): then stop the fork
                done, _ = os.waitpid(pid, os.WNOHANG)
                if done:
                    break
                readable, _, _ = select.select([conn], [], [], 0.05)
                if readable and not conn.recv(1, socket.MSG_PEEK):
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                    break


def _stop_mutmut() -> None:
    """Without its server a run cannot judge a mutant, and any failure counts as a kill: stop
    the mutmut session this client runs in (mutation.sh starts mutmut with setsid)."""
    leader = os.getsid(0)
    try:
        command = Path(f"/proc/{leader}/cmdline").read_bytes()
    except OSError:
        return
    if b"mutmut" in command:
        os.killpg(leader, signal.SIGTERM)


def run(path: str, args: list[str]) -> int:
    client = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        client.connect(path)
    except OSError as error:
        print(f"mutmut_forkserver: {path}: {error}; stopping mutmut", file=sys.stderr)
        _stop_mutmut()
        return 4
    client.sendall((json.dumps({"cwd": os.getcwd(), "args": args}) + "\n").encode())
    reply = client.makefile().readline().strip()
    return int(reply) if reply else 1


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "serve":
        serve(sys.argv[2])
    elif len(sys.argv) >= 3 and sys.argv[1] == "run":
        sys.exit(run(sys.argv[2], sys.argv[3:]))
    else:
        raise SystemExit(__doc__)
