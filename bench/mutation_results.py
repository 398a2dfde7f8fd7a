"""Mutation results that outlive the machine they were measured on (bench/mutation.sh).

A full mutmut run of the core takes more CPU-hours than one machine's session has, and mutmut
keeps what it learned in a `.mutmut-cache` beside the copy it mutates. This module moves that
knowledge in and out of the repository as one CSV per module, `reports/mutation/<stem>.csv`:
a row per tested mutant (its line, 1-based, and the line's text; mutmut's index of the mutation
on that line; its status; the hash of the tests it was tested against) and the commit whose
source the line numbers belong to.

Imported into a fresh cache, the rows sit on the lines of that commit's source, and mutmut's own
`update_line_numbers` carries them onto the source of today's copy, as it does between its runs:
a mutant on a line that still reads the same keeps its status, one on a changed line is tested
again. mutmut's rules then decide what runs: a killed mutant stays killed, any other is tested
again once the tests' hash differs from the one it was tested against.

    python mutation_results.py export CACHE REPO COMMIT OUTDIR   (in the copy's venv)
    python mutation_results.py import CSVDIR REPO                (cwd: the copy's tree)
    python mutation_results.py renumber SOURCE...                (cwd: the copy's tree)
    python mutation_results.py settle ANSWERS                    (cwd: the copy's tree)
    python mutation_results.py survivors CSVDIR REPO [ANSWERS]   (each survivor, its answer)

`reports/mutation/answers.csv` holds, by hand, why each surviving mutant is equivalent (file,
function, occurrence, the line's text, mutmut's index, the answer); a survivor without one is
work left.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import pathlib
import re
import sqlite3
import subprocess
import sys

import pandas as pd

COLUMNS = ["file", "line", "index", "status", "tests_hash", "commit", "text"]
ANSWER_KEY = ["file", "function", "occurrence", "text", "index"]  # what an answer is found by


def _source_at(repo: str, commit: str, path: str) -> bytes | None:
    """``path`` at ``commit``, or None when the repository does not hold that commit (a
    shallow clone)."""
    result = subprocess.run(["git", "-C", repo, "show", f"{commit}:{path}"],
                            capture_output=True)
    return result.stdout if result.returncode == 0 else None


def _lines(source: bytes) -> list[str]:
    """The lines as mutmut's cache holds them: split at newlines only, without them."""
    lines = source.decode().split("\n")
    return lines[:-1] if lines and lines[-1] == "" else lines


def _results(csvdir: str):
    """(path, table) of each results CSV in ``csvdir`` (answers.csv is not one)."""
    for path in sorted(pathlib.Path(csvdir).glob("*.csv")):
        if path.name != "answers.csv":
            yield path, pd.read_csv(path, dtype={"tests_hash": str}, keep_default_na=False)


def _tests_hash(tests_dir: str) -> str:
    """mutmut's hash of the tests, made portable: mutmut hashes the files in `os.walk` order,
    which differs between file systems, so the same tests hash differently on another machine.
    This hashes the same files (mutmut's choice of them) sorted by path."""
    m = hashlib.sha256()
    root_dir = pathlib.Path(tests_dir)
    for path in sorted(root_dir.rglob("*.py")):
        name, root = path.name, str(path.parent)
        if name.startswith("test") or name.endswith("_tests.py") or "test" in root:
            m.update(str(path.relative_to(root_dir)).encode() + b"\0" + path.read_bytes())
    return "sorted:" + m.hexdigest()


def export(cache: str, repo: str, commit: str, outdir: str) -> list[pathlib.Path]:
    """Write the tested mutants of ``cache`` (numbered on the source at ``commit``) to
    ``outdir``, one CSV per source file; read-only on the cache, so a run may go on. A mutant
    tested against the copy's present tests gets their portable hash."""
    from mutmut.cache import hash_of_tests
    tests = str(pathlib.Path(cache).parent / "tests")
    present, portable = hash_of_tests([tests]), _tests_hash(tests)
    db = sqlite3.connect(f"file:{cache}?mode=ro", uri=True)
    rows = pd.read_sql_query(
        "select SourceFile.filename as file, Line.line_number + 1 as line, Mutant.\"index\", "
        "Mutant.status, Mutant.tested_against_hash as tests_hash, Line.line as text "
        "from Mutant join Line on Mutant.line = Line.id "
        "join SourceFile on Line.sourcefile = SourceFile.id "
        "where Mutant.status != 'untested'", db)
    written = []
    for file, group in rows.groupby("file"):
        source = _source_at(repo, commit, file)
        if source is None:
            raise SystemExit(f"mutation_results: {repo} has no commit {commit} for {file}")
        source = _lines(source)
        wrong = [int(n) for n, text in zip(group.line, group.text, strict=True)
                 if n > len(source) or source[n - 1] != text]
        if wrong:
            raise SystemExit(f"mutation_results: {cache}: lines {wrong[:5]} of {file} do not "
                             f"read as at {commit[:12]}; run the copy once to renumber them")
        table = group.assign(commit=commit, tests_hash=group.tests_hash.where(
            group.tests_hash != present, portable))[COLUMNS].sort_values(["line", "index"])
        path = pathlib.Path(outdir) / f"{pathlib.Path(file).stem}.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(path, index=False)
        written.append(path)
    return written


def _bind() -> None:
    """mutmut's own schema, in the cache of the current directory (a new cache makes mutmut
    say it clears an out-of-date one: not news here)."""
    from mutmut.cache import init_db
    with contextlib.redirect_stdout(io.StringIO()):
        init_db(lambda: None)()


def import_results(csvdir: str, repo: str) -> dict[str, int]:
    """Fill the fresh cache in the current directory from ``csvdir``'s CSVs; return the rows
    taken per file. A CSV whose commit this repository lacks is left out. A mutant tested
    against the tests here (their portable hash) is marked as tested against them."""
    from mutmut.cache import Line, Mutant, SourceFile, db_session, hash_of_tests
    _bind()
    here = {_tests_hash("tests"): hash_of_tests(["tests"])}
    taken = {}
    for path, table in _results(csvdir):
        for (file, commit), group in table.groupby(["file", "commit"]):
            source = _source_at(repo, commit, file)
            if source is None:
                print(f"mutation_results: {path}: no commit {commit} here; left out",
                      file=sys.stderr)
                continue
            with db_session:
                if SourceFile.get(filename=file) is not None:
                    continue
                sourcefile = SourceFile(filename=file, hash=hashlib.sha256(source).hexdigest())
                lines = [Line(sourcefile=sourcefile, line=line, line_number=i)
                         for i, line in enumerate(_lines(source))]
                for row in group.itertuples():
                    if lines[row.line - 1].line != row.text:
                        raise SystemExit(f"mutation_results: {path}: line {row.line} of "
                                         f"{file} does not read as at {commit[:12]}")
                    Mutant(line=lines[row.line - 1], index=int(row.index), status=row.status,
                           tested_against_hash=here.get(row.tests_hash, row.tests_hash))
            renumber([file])
            taken[file] = taken.get(file, 0) + len(group)
    return taken


def renumber(files: list[str]) -> None:
    """Carry the cache's lines onto the current source of ``files`` (mutmut's diff), so its
    numbers are the tree's whenever no run is going on."""
    from mutmut.cache import update_line_numbers
    _bind()
    for file in files:
        update_line_numbers(file)


def settle(answers: str) -> int:
    """Mark each survivor of the cache in the current directory that ``answers`` calls
    equivalent as tested against today's tests, so mutmut does not run it again; return how
    many. mutmut tests a survivor again whenever any test changed, ~100 s of CPU for one of
    perception's, and an equivalent mutant is one no test can kill: re-running the 63 answered
    so was ~2 CPU-hours of each session. A mutant whose line changed is a new one (untested).
    Likewise a slow kill (a loop that never ends: a timeout, or mutmut's 'suspicious') answered
    "killed, slowly": tests added can only kill it sooner, and each re-run costs the runner's
    time limit (300 s for fart's). A survivor answered so is run again."""
    from mutmut.cache import hash_of_tests
    known = pd.read_csv(answers, keep_default_na=False)
    db = sqlite3.connect(".mutmut-cache")
    rows = pd.read_sql_query(
        "select Mutant.id, SourceFile.filename as file, Line.line_number + 1 as line, "
        "Mutant.\"index\", Line.line as text, Mutant.status from Mutant "
        "join Line on Mutant.line = Line.id join SourceFile on Line.sourcefile = SourceFile.id "
        "where Mutant.status in ('bad_survived', 'bad_timeout', 'ok_suspicious')", db)
    sources = {file: pathlib.Path(file).read_text() for file in rows.file.unique()}
    settled = _placed(rows, [sources[row.file] for row in rows.itertuples()]).merge(
        known, on=ANSWER_KEY)
    survived = settled.status == "bad_survived"
    settled = settled[(survived & settled.answer.str.startswith("equivalent")) |
                      (~survived & settled.answer.str.startswith("killed, slowly"))]
    present = hash_of_tests(["tests"])
    with db:
        db.executemany("update Mutant set tested_against_hash = ? where id = ?",
                       [(present, int(i)) for i in settled.id])
    return len(settled)


def _mutated_line(source: str, file: str, text: str, index: int, line: int) -> str:
    """The line as mutant ``index`` of it reads (mutmut's own mutation, made in memory)."""
    from mutmut import Context, RelativeMutationID, mutate
    context = Context(source=source, filename=file,
                      mutation_id=RelativeMutationID(text, index, line - 1))
    with contextlib.redirect_stdout(io.StringIO()):
        mutated, _ = mutate(context)
    mutated_lines = mutated.split("\n")
    if len(mutated_lines) < len(source.split("\n")):
        return "(the line removed)"
    return mutated_lines[line - 1].strip()


def function_at(source: str, line: int) -> tuple[str, int]:
    """Where line ``line`` (1-based) is, in words that outlive renumbering: the function it
    belongs to (for a decorator the one it decorates, for module-level code ""), and which of
    that function's lines reading the same it is (1 for the first): a ``continue`` or a
    ``break`` reads the same in many places that mean different things."""
    lines = source.split("\n")
    text = lines[line - 1]
    if text.lstrip().startswith("@"):
        for after in lines[line:]:
            if match := re.match(r"\s*def (\w+)", after):
                return match.group(1), 1
        return "", 1
    indent = len(text) - len(text.lstrip())
    for begin in range(line - 1, 0, -1):
        match = re.match(r"(\s*)def (\w+)", lines[begin - 1])
        if match and len(match.group(1)) < indent:
            return match.group(2), lines[begin - 1 : line].count(text)
    return "", lines[:line].count(text)


def _placed(rows: pd.DataFrame, sources: list[str]) -> pd.DataFrame:
    """``rows`` (a line and its text each) with where each line is (:func:`function_at` in
    its row's source): the columns an answer is matched on."""
    where = [function_at(source, line) for source, line in zip(sources, rows.line, strict=True)]
    return rows.assign(function=[function for function, _ in where],
                       occurrence=[occurrence for _, occurrence in where])


def survivors(results: pd.DataFrame, repo: str, answers: str) -> pd.DataFrame:
    """The mutants of ``results`` (rows as :func:`export` writes them) that no test killed,
    each with its line as mutated and the answer given for it in ``answers`` (file, function,
    occurrence, text, index, answer: why it is equivalent), matched by where the line is
    (:func:`function_at`) and its text so it outlives renumbering."""
    left = results[results.status.isin(["bad_survived", "bad_timeout", "ok_suspicious"])].copy()
    known = (pd.read_csv(answers, keep_default_na=False) if pathlib.Path(answers).exists()
             else pd.DataFrame(columns=[*ANSWER_KEY, "answer"]))
    sources = {(f, c): (_source_at(repo, c, f) or b"").decode()
               for f, c in left[["file", "commit"]].drop_duplicates().itertuples(index=False)}
    left["mutated"] = [_mutated_line(sources[row.file, row.commit], row.file, row.text,
                                     row.index, row.line) for row in left.itertuples()]
    left = _placed(left, [sources[row.file, row.commit] for row in left.itertuples()])
    return left.merge(known, on=ANSWER_KEY, how="left").fillna({"answer": ""})


def main(argv: list[str]) -> None:
    match argv:
        case ["export", cache, repo, commit, outdir]:
            for path in export(cache, repo, commit, outdir):
                print(f"wrote {path}")
        case ["import", csvdir, repo]:
            for file, count in import_results(csvdir, repo).items():
                print(f"{file}: {count} mutants' results from {csvdir}")
        case ["survivors", csvdir, repo, *rest] if len(rest) <= 1:
            answers = rest[0] if rest else str(pathlib.Path(csvdir) / "answers.csv")
            results = pd.concat([table for _, table in _results(csvdir)])
            table = survivors(results, repo, answers)
            for row in table.itertuples():
                print(f"{row.file}:{row.line} ({row.function or 'module'}) #{row.index} "
                      f"{row.status}: {row.text.strip()}\n"
                      f"    -> {row.mutated}\n    {row.answer or 'UNANSWERED'}")
            print(f"{len(table)} survivors, {int((table.answer == '').sum())} unanswered")
        case ["renumber", *files] if files:
            renumber(files)
        case ["settle", answers]:
            print(f"{settle(answers)} survivors answered equivalent (or slow kills answered "
                  "so) are not run again")
        case _:
            raise SystemExit(__doc__)


if __name__ == "__main__":
    main(sys.argv[1:])
