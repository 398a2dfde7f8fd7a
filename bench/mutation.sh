#!/usr/bin/env bash
# Mutation testing of the core with mutmut (slow, not in CI).
#
#   bash bench/mutation.sh [fart|perception|metrics|minimax ...]   (default: all four)
#   bash bench/mutation.sh --results                              (the table and the survivors)
#   bash bench/mutation.sh --export                               (the results to reports/mutation)
#
# Why mutmut 2 and not 3: mutmut 3 skips every decorated function, and the kernels that matter
# here are @njit; mutmut 2 rewrites the whole file, so numba compiles the mutant like any source.
# The work happens in a copy of the committed tree under $PAFART_MUTATION_DIR (default
# ~/.cache/pafart-tools/mutation) with its own venv; the working tree is never touched. A run
# that is stopped resumes where it was; after a new commit the copy is made again and keeps
# what its cache knew (below). Do not run `mutmut show`/`results` in the copy while a run goes
# on: they rewrite the cache's line table, and the run then fails ("Attribute Mutant.line is
# required") and hangs; `--results` here reads the cache without mutmut.
#
# Each mutant runs only the tests that reach its line (a line none reaches, the module's whole
# list): the fastest of them as Python first, then the rest compiled (when the Python stage
# took them all, them again, compiled). bench/mutmut_config.py says why; it also skips
# `cache=True` → `cache=False` in numba decorators (equivalent: caching only).
set -euo pipefail

repo=$(cd "$(dirname "$0")/.." && pwd)
work=${PAFART_MUTATION_DIR:-$HOME/.cache/pafart-tools/mutation}
tree=$work/tree
venv=$work/venv

declare -A source=(
    [fart]=pafart_tools/fart.py
    [perception]=pafart_tools/perception.py
    [metrics]=pafart_tools/metrics.py
    [minimax]=pafart_tools/planning/minimax.py
)
# The tests that exercise each module; -x stops at the first failure, which is all mutmut needs.
# Seconds one mutant's tests may take: about 10× an unmutated run with compiling.
declare -A limit=([fart]=300 [perception]=400 [metrics]=400 [minimax]=150)
declare -A tests=(
    [fart]="tests/test_fart.py"
    [perception]="tests/test_perception.py tests/test_perception_near_walls.py tests/test_clockwise_scans.py tests/test_prediction_metrics.py tests/test_model_plugins.py::test_docs_list_every_builtin_parameter_with_its_default"
    [metrics]="tests/test_metrics.py tests/test_prediction_metrics.py tests/test_clockwise_scans.py tests/test_replay.py::test_sweep_area_equals_shapely"
    [minimax]="tests/test_planning.py"
)

summary() {
    "$venv/bin/python" - "$tree/.mutmut-cache" <<'EOF'
import sqlite3, sys
import pandas as pd
db = sqlite3.connect(sys.argv[1])
rows = pd.read_sql_query(
    "select SourceFile.filename as file, Line.line_number + 1 as line, Mutant.status as status "
    "from Mutant join Line on Mutant.line = Line.id join SourceFile on Line.sourcefile = SourceFile.id",
    db)
table = rows.pivot_table(index="file", columns="status", values="line", aggfunc="count", fill_value=0)
print(table.to_string())
EOF
}

if [[ ${1:-} == --results ]]; then
    summary
    # each survivor as mutated, with its answer from reports/mutation/answers.csv
    results=$(mktemp -d)
    trap 'rm -rf "$results"' EXIT
    "$venv/bin/python" "$repo/bench/mutation_results.py" export "$tree/.mutmut-cache" "$repo" \
        "$(cat "$work/commit")" "$results" >/dev/null
    "$venv/bin/python" "$repo/bench/mutation_results.py" survivors "$results" "$repo" \
        "$repo/reports/mutation/answers.csv"
    exit 0
fi
if [[ ${1:-} == --export ]]; then
    # What the copy learned, into the repository (bench/mutation_results.py): commit it, and
    # the next copy, on any machine, starts from it.
    "$venv/bin/python" "$repo/bench/mutation_results.py" export "$tree/.mutmut-cache" "$repo" \
        "$(cat "$work/commit")" "$repo/reports/mutation"
    exit 0
fi

modules=("$@")
[[ ${#modules[@]} -gt 0 ]] || modules=(perception fart minimax metrics)
for module in "${modules[@]}"; do
    [[ -n ${source[$module]:-} ]] || { echo "mutation.sh: unknown module '$module' (fart, perception, metrics, minimax)" >&2; exit 2; }
done

mkdir -p "$work"
if [[ ! -x $venv/bin/python ]]; then
    python3 -m venv "$venv"
fi
# A copy of HEAD, made again when HEAD moves. Its mutmut cache goes over to the next copy
# (mutmut carries each result onto the new source by diffing the lines, keeps a killed mutant
# killed, tests any other again when the tests changed), and so do the test selections (each
# made again when its module or tests changed); a first copy starts from the results committed
# in reports/mutation.
head=$(git -C "$repo" rev-parse HEAD)
if [[ ! -f $work/commit || $(cat "$work/commit") != "$head" || ! -d $tree ]]; then
    rm -rf "$work/carried"
    mkdir -p "$work/carried"
    if [[ -f $tree/.mutmut-cache ]]; then
        mv "$tree/.mutmut-cache" "$tree"/.mutation-select.* "$work/carried/" 2>/dev/null || true
    fi
    rm -rf "$tree"
    mkdir -p "$tree"
    git -C "$repo" archive HEAD | tar -x -C "$tree"
    "$venv/bin/pip" install -q -e "$tree[test]" 'mutmut>=2.5,<3' pytest-cov
    if [[ -f $work/carried/.mutmut-cache ]]; then
        mv "$work/carried"/.[!.]* "$tree/"
        (cd "$tree" && "$venv/bin/python" "$repo/bench/mutation_results.py" renumber "${source[@]}")
    elif compgen -G "$repo/reports/mutation/*.csv" >/dev/null; then
        (cd "$tree" && "$venv/bin/python" "$repo/bench/mutation_results.py" import \
            "$repo/reports/mutation" "$repo")
    fi
    # A survivor answered equivalent is not run again when only the tests changed
    # (bench/mutation_results.py settle says why).
    if [[ -f $tree/.mutmut-cache && -f $repo/reports/mutation/answers.csv ]]; then
        (cd "$tree" && "$venv/bin/python" "$repo/bench/mutation_results.py" settle \
            "$repo/reports/mutation/answers.csv")
    fi
    echo "$head" > "$work/commit"
fi
"$venv/bin/python" -c "import pytest_cov" 2>/dev/null || "$venv/bin/pip" install -q pytest-cov
cp "$repo/bench/mutmut_config.py" "$repo/bench/mutmut_forkserver.py" "$tree/"

cd "$tree"
export NUMBA_CACHE_DIR=$work/numba
# Bounds checked: a mutant that indexes past an array (`last + 2`, `g + 1`) raises IndexError
# instead of reading whatever lies there and surviving. The unmutated tests of all four
# modules pass so (checked when this line was added: no kernel of theirs indexes out of bounds).
export NUMBA_BOUNDSCHECK=1
# No bytecode: a .pyc is keyed by the source's size and mtime in whole seconds, so a mutant of
# the same size written in the same second ("+= 1" -> "-= 1") would run the unmutated code.
export PYTHONDONTWRITEBYTECODE=1
find "$tree" -name __pycache__ -type d -prune -exec rm -rf {} +

# Two fork servers (bench/mutmut_forkserver.py) hold the third-party imports, ~2.7 s of every
# pytest start: one with numba's JIT off, one with it on (numba reads that at import).
# Stopping this script stops mutmut first (its whole process group: mutmut leaves a worker
# that runs the queue on), then the servers (a mutant run without them would count as killed),
# and puts back a module mutmut had mutated.
servers=()
mutmut_pid=
stop() {
    [[ -z $mutmut_pid ]] || kill -- "-$mutmut_pid" 2>/dev/null || true
    [[ -z $mutmut_pid ]] || wait "$mutmut_pid" 2>/dev/null || true
    [[ ${#servers[@]} -eq 0 ]] || kill "${servers[@]}" 2>/dev/null || true
    for module in "${modules[@]}"; do
        [[ ! -f $tree/${source[$module]}.bak ]] || mv "$tree/${source[$module]}.bak" "$tree/${source[$module]}"
    done
}
trap stop EXIT
trap 'exit 143' TERM
trap 'exit 130' INT
start_server() {  # SOCKET [ENV=VALUE ...]
    local socket=$1
    shift
    rm -f "$socket"
    env "$@" "$venv/bin/python" mutmut_forkserver.py serve "$socket" &
    servers+=($!)
    for _ in $(seq 600); do [[ -S $socket ]] && return; sleep 0.1; done
    echo "mutation.sh: the fork server $socket did not start" >&2
    exit 2
}
start_server "$work/python.sock" NUMBA_DISABLE_JIT=1
start_server "$work/compiled.sock"
for module in "${modules[@]}"; do
    # Which tests reach each line (bench/mutmut_config.py): one coverage run of the module's
    # tests with numba's JIT off, made again when they or the module change (as Python, the
    # hash kernels' wrapping integer products warn).
    select=$tree/.mutation-select.$module.json
    # shellcheck disable=SC2086
    tests_hash=$(for t in ${tests[$module]} ${source[$module]}; do echo "${t%%::*}"; done |
                 sort -u | xargs cat | sha256sum | cut -c1-16)
    if [[ ! -f $select || $(cat "$select.tests" 2>/dev/null) != "$tests_hash" ]]; then
        echo "== which of ${tests[$module]} reach each line of ${source[$module]} (JIT off)"
        # shellcheck disable=SC2086
        NUMBA_DISABLE_JIT=1 COVERAGE_FILE=$tree/.coverage.$module "$venv/bin/python" -m pytest \
            -o addopts= -q -p no:cacheprovider -p mutmut_config --cov=pafart_tools --cov-context=test \
            -W 'ignore:overflow encountered:RuntimeWarning' \
            --cov-report= --junitxml="$tree/.junit.$module.xml" ${tests[$module]} >/dev/null \
            || echo "(some tests fail with the JIT off; the lines they reached still count)"
        "$venv/bin/python" mutmut_config.py build "$tree/.coverage.$module" \
            "$tree/.junit.$module.xml" "${source[$module]}" "$select"
        echo "$tests_hash" > "$select.tests"
    fi
    echo "== mutmut on ${source[$module]} (tests: ${tests[$module]})"
    # mutmut 2 counts only exit status 1 as killed: a mutant that crashes the tests (a numba
    # kernel handed garbage segfaults) or breaks their collection (2) would "survive", so the
    # runner turns every failure into 1 (pytest's 4 and 5, a selected test not found, run the
    # module's whole list by file: a stale selection passes it, a module that no longer
    # imports does not). A mutant that loops forever is stopped by `timeout` and counts as
    # killed too: mutmut's own timeout kills the shell, not the pytest under it,
    # which then ran on as an orphan holding mutmut's pipe (the run "hung"). `-o addopts=`:
    # one process, as the per-mutant times and limits were measured (addopts asks pytest-xdist
    # for one worker per core; a copy made before it had no xdist). mutmut exits non-zero
    # when mutants survive; the table below says how many.
    pytest="timeout -k 5 ${limit[$module]} $venv/bin/python mutmut_forkserver.py run $work/compiled.sock -o addopts= -x -q -p no:cacheprovider"
    # The selected tests (pre_mutation): the fastest as Python, a failure there a kill, then
    # the rest compiled (all of them if the Python stage did not end). A Python stage that
    # timed out (mostly a loop that no longer ends: `at -= 1` made `at = 1`; its limit is 15 s
    # plus 3× its tests' measured time, at most 90) runs its tests compiled first, in 150 s:
    # they took at most PYTHON_BUDGET as Python, so a second timeout is the loop again, a
    # kill, in at most 240 s where the whole list's limit took 490 (and mutmut's own limit,
    # which marks no kill, often came first). Each stage's end and seconds go to
    # $work/stages.log (to weigh PYTHON_BUDGET by).
    cat > "$work/selected.sh" <<EOF
start=\$SECONDS
# pytest's 4 and 5 (a usage error, no test found): a selected test was not found, because the
# selection is stale or because its module no longer imports (a mutant that breaks import-time
# code: \`_CELL_BITS = None\`); the module's whole list by file tells them apart.
whole() {
    $pytest ${tests[$module]} > /dev/null 2>&1
    status=\$?
    echo "$module whole \$status \$((SECONDS - start))" >> $work/stages.log
    [[ \$status == 0 ]] && exit 0
    exit 1
}
rest=$tree/.mutant-compiled-tests
if [[ -s $tree/.mutant-python-tests ]]; then
    timeout -k 5 \$(cat $tree/.mutant-python-tests.limit) $venv/bin/python mutmut_forkserver.py run $work/python.sock -o addopts= -x -q \\
        -p no:cacheprovider -p mutmut_config -W 'ignore:overflow encountered:RuntimeWarning' \\
        @$tree/.mutant-python-tests
    status=\$?
    echo "$module python \$status \$((SECONDS - start))" >> $work/stages.log
    [[ \$status == 1 ]] && exit 1
    if [[ \$status == 124 ]]; then
        timeout -k 5 150 $venv/bin/python mutmut_forkserver.py run $work/compiled.sock \\
            -o addopts= -x -q -p no:cacheprovider @$tree/.mutant-python-tests
        status=\$?
        echo "$module compiled-after-timeout \$status \$((SECONDS - start))" >> $work/stages.log
        case \$status in
            0) ! cmp -s \$rest $tree/.mutant-python-tests || exit 0 ;;  # run compiled already
            4|5) whole ;;
            *) exit 1 ;;
        esac
    elif [[ \$status != 0 ]]; then
        rest=$tree/.mutant-tests
    fi
fi
[[ -s \$rest ]] || exit 0
$pytest @\$rest
status=\$?
echo "$module compiled \$status \$((SECONDS - start))" >> $work/stages.log
case \$status in
    0) exit 0 ;;
    4|5) whole ;;
    *) exit 1 ;;
esac
EOF
    PAFART_MUTATION_SELECT=$select PAFART_MUTATION_ARGS=$tree/.mutant-tests \
    PAFART_MUTATION_PYTHON_ARGS=$tree/.mutant-python-tests \
    PAFART_MUTATION_COMPILED_ARGS=$tree/.mutant-compiled-tests \
    PAFART_MUTATION_SELECTED_RUNNER="bash $work/selected.sh" \
    setsid "$venv/bin/mutmut" run --paths-to-mutate "${source[$module]}" --tests-dir tests \
        --runner "bash -c '$pytest ${tests[$module]} || exit 1'" \
        --test-time-base 120 --no-progress &
    mutmut_pid=$!
    wait "$mutmut_pid" || true
    mutmut_pid=
done
summary
