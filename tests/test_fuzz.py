"""The mutation fuzzer (tests/fuzzing.py) in CI: a few hundred cases per parser end clean (parsed,
or one PafartError), none crashes or hangs. `python bench/fuzz.py` runs it for longer."""

from __future__ import annotations

import pytest
from fuzzing import TARGETS, run

CASES = {"steps": 60}  # each a replay: 60 of them take what 300 of the others do


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_fuzzed_inputs_end_clean(name: str) -> None:
    cases = CASES.get(name, 300)
    outcome = run(name, cases=cases, seed=20261216)
    assert outcome.crashes == 0 and outcome.hangs == 0, outcome.examples
    assert outcome.clean == outcome.cases == cases
