"""The robot brain is a component the simulator is handed, like any controller."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from conftest import SCENARIOS, TINY_SCENARIO

from pafart_tools.planning.navigator import Navigator
from pafart_tools.planning.partigame import Aim
from pafart_tools.sim import load_scenario, simulate
from pafart_tools.sim.scenario import parse_scenario
from pafart_tools.types import Event, Step


def _records(scenario, brain=None) -> list:
    out = []
    for r in simulate(scenario, brain=brain):
        out.append((r.stamp_ns, r.odom) if isinstance(r, Step) else r)
    return out


def test_a_navigator_handed_in_drives_as_the_default_one() -> None:
    scenario = load_scenario(SCENARIOS["smoke-goal"])
    default, handed = _records(scenario), _records(scenario, Navigator.for_scenario(scenario))
    assert len(default) == len(handed)
    assert [repr(a) for a in default] == [repr(b) for b in handed]


class _StraightToGoal:
    """The simplest controller there is: aim at the goal's centre, again and again."""

    def __init__(self) -> None:
        self.steps = 0

    def observe(self, step: Step) -> None:
        self.steps += 1

    def trial(self, goal, start, expired, on_plan):
        centre = ((goal[0] + goal[2]) / 2, (goal[1] + goal[3]) / 2)
        x, y = start
        aims = 0
        while not expired() and math.dist((x, y), centre) > 0.05 and aims < 20:
            x, y, _ = yield Aim(0, 1, (x, y), centre, (-1e9, -1e9, 1e9, 1e9))
            aims += 1
        return {"real_aims": aims, "success": math.dist((x, y), centre) <= 0.05,
                "reason": ""}


def test_the_simulator_moves_the_robot_wherever_a_controller_aims() -> None:
    text = TINY_SCENARIO.replace("waypoints = [[3.0, 0.5]]", "goal = [3.0, 0.3, 3.4, 0.7]")
    scenario = parse_scenario(text.encode(), "t.toml")
    scenario = dataclasses.replace(scenario, robot=dataclasses.replace(
        scenario.robot, trans_noise=0.0, rot_noise=0.0))
    brain = _StraightToGoal()
    records = list(simulate(scenario, brain=brain))
    end = next(r for r in records if isinstance(r, Event) and r.kind == "trial_end")
    assert end.data["success"] and end.data["real_aims"] >= 1
    assert end.data["path_length"] >= 2.7 - 0.05  # (0.5, 0.5) to (3.2, 0.5)
    last = [r for r in records if isinstance(r, Step)][-1]
    assert np.hypot(last.truth.x - 3.2, last.truth.y - 0.5) <= 0.06
    assert brain.steps > 10  # it was told what the sensors saw on the way
