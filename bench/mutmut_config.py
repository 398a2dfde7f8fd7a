"""Per-mutant test selection for mutmut 2 (copied into the mutation tree by bench/mutation.sh).

A mutant's tests ran the module's whole test list, ~35 s a mutant on this VM: 18 CPU-hours for
the four modules. Only the tests that execute the mutated statement can kill it, so:

    python mutmut_config.py build COVERAGE JUNIT SOURCE OUT

turns a coverage run of the module's tests with one context per test (taken with numba's JIT
off, so kernel lines count as executed) into OUT: for each line of SOURCE, the tests whose run
reached its statement, fastest first (JUNIT's times). mutmut then calls ``pre_mutation`` for
each mutant; when the mutated line has tests there, the runner ``PAFART_MUTATION_SELECTED_RUNNER``
runs only them (pytest ``@file``, ``-x``); a test that never executes the mutated statement
cannot tell the mutant from the original. Lines no test's context reached (import-time code:
constants, decorators, defaults, which run at collection) are reached by every test that
imports the module: they get the whole list, fastest first, through the same two stages
below. mutation.sh rebuilds OUT whenever the module or its tests change, so a new test
is never left out.

The selected tests run in two stages. First the fastest of them (up to ``PYTHON_BUDGET``
seconds as measured) with numba's JIT off (``PAFART_MUTATION_PYTHON_ARGS``): a mutated module's
kernels take ~10 s to compile on this VM, more than most kills need, and the kernels are Python
whose meaning numba keeps. Only tests that pass with the JIT off on the unmutated tree (the
coverage run's report) are taken, so none fails for being Python (a test that compares a
kernel with its compiled self cannot pass so). A failure there is a kill. Then the rest of
them compiled (``PAFART_MUTATION_COMPILED_ARGS``; all of them if the first stage did not end).
When the first stage took them all (every test of minimax's lines and of most of metrics'
is fast as Python), a mutant that survives it runs them again compiled: a kernel's meaning
under numba is not all Python's (a helper's @njit removed breaks the kernel calling it; a
variable typed None, then bool; an index past the end, under NUMBA_BOUNDSCHECK), and a
mutant no compiled test ever ran could not be called a survivor. A mutant that survives both
is a survivor: counted conservatively where both stages ran, as a test that passed as Python
is not run again compiled.

One kind of mutant is skipped, not run: ``cache=True`` → ``cache=False`` in a numba decorator.
numba's on-disk cache changes when a kernel is compiled, not what it computes (equivalent by
construction), and without it every test process compiles the module afresh: the slowest
mutants of the run, to learn nothing.
"""

from __future__ import annotations

import ast
import json
import math
import os
import sys
import xml.etree.ElementTree as ET
from fractions import Fraction
from functools import cache
from pathlib import Path


def _statement_lines(source: str) -> dict[int, int]:
    """Each line of ``source`` → the first line of the innermost statement holding it: the line
    coverage records for that statement (a call spread over lines is recorded at its first)."""
    first: dict[int, int] = {}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.stmt):
            body_start = min((child.lineno for field in ("body", "orelse", "finalbody",
                                                         "handlers")
                              for child in getattr(node, field, ()) or ()),
                             default=node.end_lineno + 1)
            for line in range(node.lineno, min(node.end_lineno, body_start - 1) + 1):
                # ast.walk goes outer to inner, so the innermost statement is written last.
                first[line] = node.lineno
    return first


PYTHON_BUDGET = 60.0  # s of the coverage run's (JIT off) test time per mutant's Python stage
PYTHON_LIMIT, PYTHON_SLACK = 90.0, 15.0  # s: the Python stage's limit, at most 90 s


def _durations(junit: Path) -> tuple[dict[str, float], set[str]]:
    """Each test's time, and the tests that failed or erred (with the JIT off)."""
    times, failed = {}, set()
    for case in ET.parse(junit).iter("testcase"):
        path = case.get("classname", "").replace(".", "/")
        test = f"{path}.py::{case.get('name')}"
        times[test] = float(case.get("time", 0.0))
        if case.find("failure") is not None or case.find("error") is not None:
            failed.add(test)
    return times, failed


def build(coverage_file: Path, junit: Path, source: Path, out: Path) -> None:
    from coverage import CoverageData

    data = CoverageData(basename=str(coverage_file))
    data.read()
    measured = [f for f in data.measured_files() if f.endswith(str(source))]
    if len(measured) != 1:
        raise SystemExit(f"{coverage_file}: {source} measured {len(measured)} times")
    times, failed = _durations(junit)
    by_line: dict[int, set[str]] = {}
    for line, contexts in data.contexts_by_lineno(measured[0]).items():
        tests = {c.rsplit("|", 1)[0] for c in contexts if c}
        if tests:
            by_line[line] = tests
    lines = {}
    for line, statement in _statement_lines(source.read_text()).items():
        if statement in by_line:
            lines[str(line)] = sorted(by_line[statement], key=lambda t: (times.get(t, 1e9), t))
    python = {test: t for test, t in times.items() if test not in failed}
    every = sorted(times, key=lambda t: (times[t], t))
    out.write_text(json.dumps({"file": str(source), "lines": lines, "python": python,
                               "all": every}))


def _exact_fma(x: float, y: float, z: float) -> float:
    if not all(map(math.isfinite, (x, y, z))):
        return x * y + z
    return float(Fraction(x) * Fraction(y) + Fraction(z))  # rounded once, as LLVM's fma


def pytest_configure(config) -> None:
    """In the coverage run (``-p mutmut_config``, JIT off), a numba intrinsic cannot run as
    Python: geometry's fused multiply-add gets an exact twin, so the tests that simulate a
    robot (its clearance uses it) run through and count."""
    if os.environ.get("NUMBA_DISABLE_JIT") == "1":
        from pafart_tools import geometry

        geometry._fma = _exact_fma


@cache
def _table(path: str) -> dict:
    return json.loads(Path(path).read_text())


def _only_uncaches_numba(context) -> bool:
    from mutmut import Context, mutate

    probe = Context(mutation_id=context.mutation_id, filename=context.filename,
                    config=context.config)
    mutated, _ = mutate(probe)
    line = context.current_line_index
    before = context.source.split("\n")[line]
    after = mutated.split("\n")[line]
    return before.lstrip().startswith("@njit(") and before.replace(
        "cache=True", "cache=False") == after


def _python_stage(tests: list[str], python: dict[str, float]) -> list[str]:
    """The fastest of ``tests`` (already fastest first) that pass with the JIT off, up to
    PYTHON_BUDGET seconds of their measured time."""
    chosen, spent = [], 0.0
    for test in tests:
        if test not in python:
            continue
        spent += python[test]
        if spent > PYTHON_BUDGET:
            break
        chosen.append(test)
    return chosen


def pre_mutation(context) -> None:
    if _only_uncaches_numba(context):
        context.skip = True
        return
    select = os.environ.get("PAFART_MUTATION_SELECT")
    if not select or not Path(select).is_file():
        return
    table = _table(select)
    if table["file"] != context.filename:
        return
    tests = table["lines"].get(str(context.current_line_index + 1)) or table.get("all")
    if not tests:  # mutmut keeps the last mutant's command: set it back
        context.config.test_command = context.config._default_test_command
        return
    python = _python_stage(tests, table.get("python", {}))
    compiled = [test for test in tests if test not in python] or python
    for variable, chosen in (("PAFART_MUTATION_ARGS", tests),
                             ("PAFART_MUTATION_PYTHON_ARGS", python),
                             ("PAFART_MUTATION_COMPILED_ARGS", compiled)):
        Path(os.environ[variable]).write_text("".join(f"{test}\n" for test in chosen))
    # The Python stage's limit, from its tests' times with coverage on (a plain run takes
    # about half): a loop that no longer ends stops in seconds, not at the 90 s cap.
    measured = sum(table.get("python", {})[test] for test in python)
    Path(os.environ["PAFART_MUTATION_PYTHON_ARGS"] + ".limit").write_text(
        f"{min(PYTHON_LIMIT, PYTHON_SLACK + 3 * measured):.0f}\n")
    context.config.test_command = os.environ["PAFART_MUTATION_SELECTED_RUNNER"]


if __name__ == "__main__":
    if len(sys.argv) != 6 or sys.argv[1] != "build":
        raise SystemExit(__doc__)
    build(*(Path(a) for a in sys.argv[2:]))
