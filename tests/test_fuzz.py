"""The mutation fuzzer (tests/fuzzing.py) in CI: a few hundred cases per parser end clean (parsed,
or one PafartError), none crashes or hangs. `python bench/fuzz.py` runs it for longer."""

from __future__ import annotations

import pytest
from fuzzing import TARGETS, run


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_fuzzed_inputs_end_clean(name: str) -> None:
    outcome = run(name, cases=300, seed=20261216)
    assert outcome.crashes == 0 and outcome.hangs == 0, outcome.examples
    assert outcome.clean == outcome.cases == 300
