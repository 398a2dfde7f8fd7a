"""The simulator: exact sensors, motion, changes at their times, determinism."""

from __future__ import annotations

import dataclasses
import math
from unittest import mock

import numpy as np
import pytest
from conftest import GOAL, SCENARIOS
from hypothesis import given, settings
from hypothesis import strategies as st
from test_geometry import brute_force_range

from pafart_tools.sim import load_scenario, simulate
from pafart_tools.sim.simulator import SimSummary, _Simulation
from pafart_tools.types import Event, Step, WorldUpdate


def _noiseless(name: str):
    sc = load_scenario(SCENARIOS[name])
    return dataclasses.replace(sc, laser=dataclasses.replace(sc.laser, noise_std=0.0),
                               ir=dataclasses.replace(sc.ir, noise_std=0.0))


@pytest.mark.parametrize("name", ["smoke", "exp2-object-removed"])
def test_every_beam_equals_brute_force(name: str) -> None:
    sc = _noiseless(name)
    present = {}
    checked = 0
    for k, item in enumerate(simulate(sc)):
        if isinstance(item, WorldUpdate):
            for oid in item.removed:
                del present[oid]
            present.update(item.added)
        if not isinstance(item, Step) or k % 3:
            continue
        boxes = list(present.values())
        x, y, th = item.truth
        mx, my, myaw = sc.laser.mount
        ox = x + math.cos(th) * mx - math.sin(th) * my
        oy = y + math.sin(th) * mx + math.cos(th) * my
        for scan, (sx, sy), yaw in ((item.laser, (ox, oy), th + myaw), (item.ir, (x, y), th)):
            for angle, r in zip(scan.angles_rad, scan.ranges_m, strict=True):
                expected = brute_force_range(sx, sy, yaw + angle, boxes, sc.bounds, scan.range_max)
                assert (math.isinf(r) and math.isinf(expected)) or abs(r - expected) <= 1e-9
                checked += 1
    assert checked > 1000


def test_robot_stays_clear_and_odometry_is_exact_without_noise() -> None:
    sc = _noiseless("smoke")
    boxes = {}
    for item in simulate(sc):
        if isinstance(item, WorldUpdate):
            for oid in item.removed:
                del boxes[oid]
            boxes.update(item.added)
        if isinstance(item, Step):
            x, y, _ = item.truth
            assert sc.bounds[0] + sc.robot.radius <= x <= sc.bounds[2] - sc.robot.radius
            for x0, y0, x1, y1 in boxes.values():
                assert math.hypot(max(x0 - x, 0, x - x1), max(y0 - y, 0, y - y1)) >= \
                    sc.robot.radius - 1e-9
            assert np.allclose(item.odom[:2], item.truth[:2], atol=1e-9)
            dtheta = item.odom.theta - item.truth.theta
            assert abs(math.atan2(math.sin(dtheta), math.cos(dtheta))) <= 1e-9


def test_stop_on_detection_is_logged() -> None:
    sc = load_scenario(SCENARIOS["smoke"])
    trial = dataclasses.replace(sc.trials[0], waypoints=((2.9, 0.5),))  # into the east wall
    summary = SimSummary()
    items = list(simulate(dataclasses.replace(sc, trials=(trial,)), summary=summary))
    stuck = [i for i in items if isinstance(i, Event) and i.kind == "stuck"]
    assert summary.stuck == len(stuck) == 1
    x = stuck[0].data["pose"][0]
    assert x == pytest.approx(3.0 - sc.robot.radius - sc.robot.stop_distance, abs=1e-9)


def test_changes_happen_at_their_times() -> None:
    sc = load_scenario(SCENARIOS["exp1-sim-central-changes"])
    items = list(simulate(sc))
    starts = [i.stamp_ns for i in items if isinstance(i, Event) and i.kind == "trial_start"]
    updates = [i for i in items if isinstance(i, WorldUpdate)]
    assert updates[0].stamp_ns == 0 and set(updates[0].added) == {o.id for o in sc.obstacles}
    change = sc.trials[1].changes[0]
    assert updates[1].stamp_ns == starts[1] + round(change.at * 1e9)
    assert set(updates[1].removed) == set(change.remove)
    assert updates[1].added == {o.id: o.rect for o in change.add}
    # steps before the change see the old world, steps after see the new one
    stamps = [i.stamp_ns for i in items if isinstance(i, Step)]
    assert any(starts[1] <= s < updates[1].stamp_ns for s in stamps)


def test_same_seed_same_records_and_other_seed_other_noise() -> None:
    sc = load_scenario(SCENARIOS["smoke"])

    def laser(seed):
        return np.array([i.laser.ranges_m for i in simulate(sc, seed) if isinstance(i, Step)])

    a, b, c = laser(5), laser(5), laser(6)
    assert np.array_equal(a, b)
    finite = np.isfinite(a) & np.isfinite(c)
    assert not np.array_equal(a[finite], c[finite])


@pytest.mark.parametrize("model", ["pafartna", "fartna"])
def test_goal_mode_reaches_the_goal_and_learns(model: str) -> None:
    """Goal mode: parti-game with POTF on the online map; the partition and outcomes persist,
    so a later trial in the same world needs no new splits."""
    sc = load_scenario(SCENARIOS["smoke-goal"])
    sc = dataclasses.replace(sc, navigation=dataclasses.replace(sc.navigation, model=model))
    summary = SimSummary()
    items = list(simulate(sc, summary=summary))
    trials = summary.trials
    assert all(t["success"] for t in trials)
    assert trials[0]["splits"] > 0 and trials[1]["splits"] == 0
    assert all(t["real_aims"] > 0 and t["predictive_aims"] >= t["real_aims"] for t in trials)
    goal = sc.trials[0].goal
    ends = [i for i in items if isinstance(i, Event) and i.kind == "trial_end"]
    steps = [i for i in items if isinstance(i, Step)]
    for end in ends:  # the robot stands in the goal region when its trial ends
        last = max((s for s in steps if s.stamp_ns <= end.stamp_ns), key=lambda s: s.stamp_ns)
        assert goal[0] <= last.odom.x <= goal[2] and goal[1] <= last.odom.y <= goal[3]
    again = SimSummary()
    list(simulate(sc, summary=again))
    assert again.trials == trials  # deterministic


@pytest.mark.parametrize("name", GOAL)
def test_paper_experiments_run_in_goal_mode(name: str) -> None:
    """The robot is told only the goal; every trial of the four experiments reaches it."""
    sc = load_scenario(SCENARIOS[name])
    assert all(t.waypoints is None for t in sc.trials)
    summary = SimSummary()
    for _ in simulate(sc, summary=summary):
        pass
    assert len(summary.trials) == len(sc.trials)
    assert all(t["success"] for t in summary.trials), summary.trials


@pytest.mark.parametrize("name", ["smoke-goal", "exp4-path-opened-goal"])
def test_no_real_aim_before_a_predictive_arrival(name: str) -> None:
    """POTF: each real aim follows a predictive run that arrived (its path is on /pafart/plan)."""
    from pafart_tools.types import Plan

    summary, plans, per_trial = SimSummary(), 0, []
    for item in simulate(load_scenario(SCENARIOS[name]), summary=summary):
        if isinstance(item, Plan):
            assert len(item.path) >= 2
            plans += 1
        elif isinstance(item, Event) and item.kind == "trial_end":
            per_trial.append(plans)
            plans = 0
    assert per_trial == [t["real_aims"] for t in summary.trials]


def test_with_a_perfect_map_no_real_stuck_occurs(monkeypatch) -> None:
    """POTF on a model that is the true world, grown by more than the robot's radius plus its
    stopping distance: the real robot never detects an obstacle ahead."""
    from pafart_tools.models import MapEvent
    from pafart_tools.planning.navigator import Navigator
    from pafart_tools.sim import simulator

    worlds = []

    class Watched(simulator.World):  # the simulator's world, as it changes
        def __init__(self, *args) -> None:
            super().__init__(*args)
            worlds.append(self)

    class TrueMap:
        """The world as it is; what left it is freed, as PAFARTNA frees a pruned FAR."""

        n_categories = model_bytes = 0

        def __init__(self) -> None:
            self.known: set = set()

        def update(self, step, pose) -> list:
            now = {tuple(b) for b in worlds[-1].boxes.tolist()}
            gone, self.known = self.known - now, now
            return [MapEvent("pruned", 0, box, (box,)) for box in sorted(gone)]

        def rects(self) -> np.ndarray:
            return worlds[-1].boxes

    monkeypatch.setattr(simulator, "World", Watched)
    sc = load_scenario(SCENARIOS["exp3-five-trials-goal"])
    gap = sc.robot.radius + sc.robot.stop_distance + 0.05
    sc = dataclasses.replace(sc, navigation=dataclasses.replace(
        sc.navigation, sbg=gap / sc.robot.radius))
    brain = Navigator(TrueMap(), sc.bounds, sc.navigation, sc.robot.radius,
                      sc.robot.stop_distance)
    summary = SimSummary()
    for _ in simulate(sc, summary=summary, brain=brain):
        pass
    assert all(t["success"] and t["stuck_count"] == 0 for t in summary.trials), summary.trials


def _records(sc, seed: int) -> list[tuple]:
    """The records as plain values: every number of every step, event and world update."""
    out = []
    for item in simulate(sc, seed):
        if isinstance(item, Step):
            out.append(("step", item.stamp_ns, tuple(item.truth), tuple(item.odom),
                        item.laser.ranges_m.tobytes(), item.ir.ranges_m.tobytes()))
        elif isinstance(item, Event):
            out.append(("event", item.stamp_ns, item.kind, repr(item.data)))
        else:
            out.append(("world", item.stamp_ns, sorted(item.added.items()),
                        sorted(item.removed)))
    return out


_POINT = st.tuples(st.floats(0.4, 4.6), st.floats(0.4, 4.6))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dt=st.sampled_from([0.05, 0.1, 0.25]),
       speed=st.floats(0.1, 1.0), turn_rate=st.floats(5.0, 400.0),
       trans=st.sampled_from([0.0, 0.002, 0.05]), rot=st.sampled_from([0.0, 0.05, 3.0]),
       change_at=st.floats(0.0, 30.0), limit=st.floats(5.0, 60.0), wall=st.floats(1.2, 3.5),
       heading=st.floats(-180.0, 180.0), waypoints=st.lists(_POINT, min_size=1, max_size=5))
def test_quiet_stretches_in_one_go_equal_tick_by_tick(tmp_path_factory, seed, dt, speed,
                                                      turn_rate, trans, rot, change_at, limit,
                                                      wall, heading, waypoints) -> None:
    """_drive_to's straight stretches and turns between changes and deadlines are integrated
    in one kernel call each, the odometry draws made at once: the log must be the same, to
    the bit, as driving them one tick at a time (blocks by a box, a box removed and added
    mid-run, deadlines mid-stretch, noisy and exact odometry, turns of any angle)."""
    route = ", ".join(f"[{x}, {y}]" for x, y in waypoints)
    text = f"""format = 1
name = "straight"
[world]
bounds = [0.0, 0.0, 5.0, 5.0]
[[world.obstacles]]
id = "wall"
rect = [{wall}, 0.2, {wall + 0.3}, 4.8]
[robot]
max_speed = {speed}
max_turn_rate = {turn_rate}
dt = {dt}
[robot.odometry]
trans_noise = {trans}
rot_noise = {rot}
[[trials]]
start = [0.5, 0.5, {heading}]
time_limit = {limit}
waypoints = [{route}]
[[trials.changes]]
at = {change_at}
remove = ["wall"]
[[trials.changes]]
at = {change_at + 4.0}
add = [{{ id = "late", rect = [2.0, 4.0, 2.4, 4.9] }}]
"""
    path = tmp_path_factory.mktemp("straight") / "s.toml"
    path.write_text(text)
    sc = load_scenario(path)
    batched = _records(sc, seed)
    with mock.patch.object(_Simulation, "_quiet_ticks", lambda self, deadline: 0):
        assert _records(sc, seed) == batched
