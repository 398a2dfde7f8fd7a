"""The paper's navigation claims (Section VII), measured on its experiments in goal mode."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from conftest import GOAL, SCENARIOS

from pafart_tools.planning.partigame import PartiGame
from pafart_tools.record import record
from pafart_tools.replay import replay
from pafart_tools.sim import load_scenario, simulate
from pafart_tools.sim.simulator import SimSummary

# The trial in which a Class 2 change opens a shorter way (Section VII).
OPENED = {"exp1-sim-central-changes-goal": 1, "exp2-object-removed-goal": 1,
          "exp4-path-opened-goal": 1}


def _boxes_meet(a, b) -> bool:
    return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]


@pytest.fixture(scope="module")
def runs() -> dict:
    """Every goal-mode experiment with each online model; pafartna's merges as (cell, regions)."""
    out: dict = {}
    merges: list = []
    original = PartiGame.merge_free

    def recording(game, blocked, regions=None):
        cells = original(game, blocked, regions)
        merges.extend((game.partition.box(c), list(regions or [])) for c in cells
                      if c in game.partition)  # not merged again in the same call
        return cells

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(PartiGame, "merge_free", recording)
        for name in GOAL:
            scenario = load_scenario(SCENARIOS[name])
            for model in ("pafartna", "fartna"):
                merges.clear()
                sc = dataclasses.replace(scenario, navigation=dataclasses.replace(
                    scenario.navigation, model=model))
                summary = SimSummary()
                for _ in simulate(sc, summary=summary):
                    pass
                out[name, model] = (summary.trials, list(merges))
    return out


@pytest.mark.parametrize("name", sorted(OPENED))
def test_pafartna_takes_the_opened_way_and_fartna_does_not(runs, name: str) -> None:
    """After the Class 2 change the PAFARTNA robot's trial is shorter than the one before it;
    the FARTNA robot, whose FARs still block that way, drives a longer path."""
    k = OPENED[name]
    pa, _ = runs[name, "pafartna"]
    fa, _ = runs[name, "fartna"]
    assert all(t["success"] for t in pa + fa)
    assert pa[k]["path_length"] < 0.95 * pa[k - 1]["path_length"]
    assert fa[k]["path_length"] > 1.05 * pa[k]["path_length"]


def test_fartna_is_blocked_in_a_closed_chain_of_fars_from_trial_2(runs) -> None:
    """Experiment 3 (the paper): "if only FARTNA were used, the motion planning process would
    have become permanently blocked inside a closed chain of FARs as early as in Trial 2". Trial
    2 closes the way trial 1 took and removes the gate (mapped in trial 1) of another."""
    pa, _ = runs["exp3-five-trials-goal", "pafartna"]
    fa, _ = runs["exp3-five-trials-goal", "fartna"]
    assert all(t["success"] for t in pa)
    assert fa[0]["success"] and fa[0]["path_length"] == pa[0]["path_length"]
    assert not any(t["success"] for t in fa[1:])
    assert {t["reason"] for t in fa[1:]} <= {"no predictive arrival", "nothing to split",
                                             "no action"}  # the model blocks, not the clock


@pytest.mark.parametrize("name", sorted(OPENED))
def test_cells_merge_where_fars_were_removed(runs, name: str) -> None:
    pa, pa_merges = runs[name, "pafartna"]
    fa, fa_merges = runs[name, "fartna"]
    assert sum(t["merges"] for t in pa) > 0 and pa_merges
    assert all(any(_boxes_meet(box, r) for r in regions) for box, regions in pa_merges)
    assert sum(t["merges"] for t in fa) == 0 and not fa_merges  # FARTNA never removes a FAR


def test_unchanged_trials_are_near_optimal(tmp_path: Path) -> None:
    """Trials in which the world does not change (the first, from an empty model, included):
    path <= 1.5 x the shortest collision-free path (replay's optimal_length)."""
    checked = 0
    for name in GOAL:
        scenario = load_scenario(SCENARIOS[name])
        unchanged = [k for k, trial in enumerate(scenario.trials) if not trial.changes]
        if not unchanged:
            continue
        log = tmp_path / f"{name}.mcap"
        record(scenario, log)
        trials = replay(log, tmp_path / name).trials
        for k in unchanged:
            assert trials[k]["success"] and trials[k]["ratio"] <= 1.5, trials[k]
            checked += 1
    assert checked >= len(GOAL)
