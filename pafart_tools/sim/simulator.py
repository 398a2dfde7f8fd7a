"""Closed-loop 2-D simulation: a disc robot with a planar laser and an IR ring (Section VII).

Motion is turn-on-the-spot, then straight at ``max_speed``; a straight move stops when it would
come closer than ``stop_distance`` to an obstacle ahead (the robot detects, it does not avoid).
Sensors are sampled every ``dt``, at the same stamp as the true and odometry poses, and are cast
exactly against the world present at that stamp.

Odometry integrates each straight step with random-walk noise: after d metres of straight travel
the translation and heading errors have standard deviations ``trans_noise``·√d m and
``rot_noise``·√d rad (the scenario's "per m travelled" values at d = 1 m). Turns on the spot are
exact. Encoders are reset to the true start pose at every trial start.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..geometry import cast_rays, disc_clearance
from ..planning.navigator import Controller, Navigator
from ..types import Event, PartitionCells, Plan, Scan, Step, StepBatch, WorldUpdate
from .scenario import Scenario, Trial
from .world import World

__all__ = ["SimSummary", "simulate", "simulate_batches"]

_BATCH = 512
_EPS = 1e-9
# Ticks from which a turn or straight stretch is integrated in one kernel call: shorter ones
# cost more in array set-up than their ticks one by one (bench/bench_record.py).
_RUN_TICKS = 4


@dataclass
class SimSummary:
    """What a simulation did, filled in as it runs."""

    duration_s: float = 0.0
    scans: int = 0
    changes: int = 0
    stuck: int = 0
    trials: list[dict] = field(default_factory=list)


class _Robot:
    def __init__(self, start: tuple[float, float, float]) -> None:
        self.x, self.y, self.theta = start
        self.ox, self.oy, self.otheta = start
        self.travelled = 0.0


def _exit_distance(x: float, y: float, heading: float, box) -> float:
    """How far along ``heading`` the point (x, y) stays inside ``box``."""
    dx, dy = math.cos(heading), math.sin(heading)
    out = math.inf
    if dx > 0:
        out = min(out, (box[2] - x) / dx)
    elif dx < 0:
        out = min(out, (box[0] - x) / dx)
    if dy > 0:
        out = min(out, (box[3] - y) / dy)
    elif dy < 0:
        out = min(out, (box[1] - y) / dy)
    return max(out, 0.0)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


_wrap_compiled = njit(cache=True)(_wrap)  # numba's float % is Python's (sign of the divisor)


# The kernels below are ``_straight``, ``_turn`` and ``_move`` for many ticks at once, the same
# arithmetic in the same order (tests/test_sim.py holds a log recorded either way equal, bit for
# bit). The per-tick methods stay Python: called for one tick (goal mode, short runs), a
# kernel's call and arrays cost more than the arithmetic (goal-mode recordings ~1.3x slower).


@njit(cache=True)
def _straight_lengths(remaining: float, allowed: float, step_len: float,
                      ticks: int) -> tuple[np.ndarray, bool]:
    """The lengths of up to ``ticks`` straight steps as ``_drive_to`` takes them one by one
    (``_straight``: stop short of what is allowed), ending at the waypoint or at a block."""
    lengths = np.empty(ticks)
    for i in range(ticks):
        s = min(step_len, remaining)
        blocked = s > allowed
        if blocked:
            s = 0.0 if allowed < 0.0 else allowed  # max(allowed, 0.0) as _straight takes it
        lengths[i] = s
        allowed = allowed - s
        remaining -= s
        if blocked:
            return lengths[:i + 1], True
        if not remaining > _EPS:
            return lengths[:i + 1], False
    return lengths, False


@njit(cache=True)
def _turn_headings(theta: float, otheta: float, turn: float, max_turn: float, snap_to: float,
                   snap: bool, ticks: int) -> tuple[np.ndarray, float]:
    """(true, odometry) headings after each of up to ``ticks`` steps of ``_turn``, and the
    turn left when they end."""
    out = np.empty((ticks, 2))
    for i in range(ticks):
        if not abs(turn) > _EPS:
            return out[:i], turn
        delta = math.copysign(min(abs(turn), max_turn), turn)
        theta = _wrap_compiled(theta + delta)
        otheta = _wrap_compiled(otheta + delta)
        turn -= delta
        if snap and abs(turn) <= _EPS:
            theta = snap_to
        out[i, 0], out[i, 1] = theta, otheta
    return out, turn


@njit(cache=True)
def _integrate(pose: np.ndarray, lengths: np.ndarray, trans_noise: float, rot_noise: float,
               normals: np.ndarray) -> np.ndarray:
    """Poses (x, y, theta, ox, oy, otheta, travelled) after each straight step of ``lengths``,
    as ``_move`` makes them step by step; ``normals`` are the standard normal draws its calls
    of ``Generator.normal(0, scale)`` (which returns 0 + scale·z) would make, in their order."""
    x, y, theta, ox, oy, otheta, travelled = pose
    out = np.empty((len(lengths), 7))
    c, s_ = math.cos(theta), math.sin(theta)
    j = 0
    for i in range(len(lengths)):
        s = lengths[i]
        if s > 0:
            x += s * c
            y += s * s_
            travelled += s
            ds = s
            if trans_noise > 0:
                ds += 0.0 + trans_noise * math.sqrt(s) * normals[j]
                j += 1
            if rot_noise > 0:
                otheta = _wrap_compiled(otheta + (0.0 + rot_noise * math.sqrt(s) * normals[j]))
                j += 1
            ox += ds * math.cos(otheta)
            oy += ds * math.sin(otheta)
        out[i] = (x, y, theta, ox, oy, otheta, travelled)
    return out


def simulate(
    scenario: Scenario, seed: int | None = None, summary: SimSummary | None = None,
    brain: Controller | None = None,
) -> Iterator[Step | Event | WorldUpdate]:
    """Yield the log's records in time order: steps, world updates and events."""
    for item in simulate_batches(scenario, seed, summary, brain):
        if isinstance(item, StepBatch):
            yield from item.steps()
        else:
            yield item


def simulate_batches(
    scenario: Scenario, seed: int | None = None, summary: SimSummary | None = None,
    brain: Controller | None = None,
) -> Iterator[StepBatch | Event | WorldUpdate]:
    """As ``simulate``, with consecutive steps grouped into ``StepBatch`` arrays.

    A trial with waypoints drives them; a trial without navigates to its goal (goal mode),
    steered by ``brain`` (by default ``Navigator.for_scenario``: parti-game with POTF on the
    map the ``[navigation]`` model learns from the robot's own sensors, kept from trial to
    trial); the simulator only moves the robot where the brain aims and senses the world.
    """
    if brain is None and any(t.waypoints is None for t in scenario.trials):
        brain = Navigator.for_scenario(scenario)
    sim = _Simulation(scenario, scenario.seed if seed is None else seed,
                      summary if summary is not None else SimSummary(), brain)
    yield from sim.run()


class _Simulation:
    def __init__(self, scenario: Scenario, seed: int, summary: SimSummary,
                 brain: Controller | None) -> None:
        self.sc = scenario
        self.summary = summary
        laser_ss, ir_ss, odom_ss = np.random.SeedSequence(seed).spawn(3)
        self.laser_rng = np.random.default_rng(laser_ss)
        self.ir_rng = np.random.default_rng(ir_ss)
        self.odom_rng = np.random.default_rng(odom_ss)
        self.world = World(scenario.bounds, scenario.obstacles)
        self.step_ns = round(scenario.robot.dt * 1e9)
        lz = scenario.laser
        self.laser_angles = lz.angle_min + lz.angle_increment * np.arange(lz.beams)
        self.ir_angles = scenario.ir.angle_increment * np.arange(scenario.ir.count)
        self.stamp_ns = 0
        self.brain = brain
        self._pending: list[tuple] = []
        empty = np.empty(0)
        self._laser_template = Scan(0, empty, lz.angle_min, lz.angle_increment, 0.0,
                                    lz.max_range, "laser")
        irs = scenario.ir
        self._ir_template = Scan(0, empty, 0.0, irs.angle_increment, 0.0, irs.max_range,
                                 "base_link") if irs.count else None
        self._queue: list = []

    # ---- output ----------------------------------------------------------------------------

    def _emit(self, item) -> None:
        self._flush()
        self._queue.append(item)

    def _sample(self, robot: _Robot) -> None:
        self._pending.append((self.stamp_ns, robot.x, robot.y, robot.theta,
                              robot.ox, robot.oy, robot.otheta))
        if len(self._pending) >= _BATCH:
            self._flush()

    def _flush(self) -> None:
        """Cast every pending pose's beams in one vectorised call against the current world."""
        if not self._pending:
            return
        rows = np.array(self._pending)
        truth, odom = rows[:, 1:4], rows[:, 4:7]
        self._queue.append(StepBatch(
            rows[:, 0].astype(np.int64), truth, odom,
            self._cast_laser(truth), self._cast_ir(truth), self._laser_template,
            self._ir_template,
        ))
        self.summary.scans += len(rows)
        self._pending.clear()

    def _cast_laser(self, truth: np.ndarray) -> np.ndarray:
        lz = self.sc.laser
        mx, my, myaw = lz.mount
        c, s = np.cos(truth[:, 2]), np.sin(truth[:, 2])
        origin = np.stack([truth[:, 0] + c * mx - s * my, truth[:, 1] + s * mx + c * my], 1)
        angles = truth[:, 2:3] + myaw + self.laser_angles[None, :]
        ranges = cast_rays(origin, angles, self.world.boxes, self.sc.bounds,
                           lz.max_range)
        return self._noisy(ranges, lz.noise_std, lz.max_range, self.laser_rng)

    def _cast_ir(self, truth: np.ndarray) -> np.ndarray:
        irs = self.sc.ir
        if not irs.count:
            return np.empty((len(truth), 0))
        angles = truth[:, 2:3] + self.ir_angles[None, :]
        ranges = cast_rays(truth[:, :2], angles, self.world.boxes, self.sc.bounds,
                           irs.max_range)
        return self._noisy(ranges, irs.noise_std, irs.max_range, self.ir_rng)

    @staticmethod
    def _noisy(ranges: np.ndarray, std: float, max_range: float, rng) -> np.ndarray:
        if std <= 0:
            return ranges
        noisy = np.maximum(ranges + rng.normal(0.0, std, ranges.shape), 0.0)
        return np.where(np.isfinite(ranges) & (noisy <= max_range), noisy, np.inf)

    # ---- the run ---------------------------------------------------------------------------

    def run(self) -> Iterator[StepBatch | Event | WorldUpdate]:
        self._emit(WorldUpdate(0, self.world.present, ()))
        for index, trial in enumerate(self.sc.trials):
            if index:
                self.stamp_ns += self.step_ns
            self._trial(index, trial)
            yield from self._drain()
        self.summary.duration_s = self.stamp_ns / 1e9
        self._flush()
        yield from self._drain()

    def _drain(self):
        self._flush()
        queue, self._queue = self._queue, []
        yield from queue

    def _trial(self, index: int, trial: Trial) -> None:
        t0 = self.stamp_ns
        deadline = t0 + round(trial.time_limit * 1e9)
        schedule = [(t0 + round(c.at * 1e9), c) for c in trial.changes]
        self._emit(Event(t0, "trial_start", {
            "trial": index, "start": [trial.start[0], trial.start[1], trial.start[2]],
            "goal": list(trial.goal) if trial.goal else None,
            "waypoints": [list(w) for w in trial.waypoints or ()],
        }))
        self._due = schedule
        self._apply_due()
        robot = _Robot(trial.start)
        self._sample(robot)
        if trial.waypoints is None:
            result = self._navigate(index, trial, robot, deadline)
            while self._due:
                self.stamp_ns = max(self.stamp_ns, self._due[0][0])
                self._apply_due()
            self.summary.stuck += result["stuck_count"]
            result.update({"trial": index, "t_start": t0 / 1e9, "t_end": self.stamp_ns / 1e9,
                           "path_length": robot.travelled})
            self.summary.trials.append(result)
            self._emit(Event(self.stamp_ns, "trial_end", result))
            return
        stuck = 0
        timed_out = False
        for wx, wy in trial.waypoints or ():
            outcome = self._drive_to(robot, wx, wy, deadline)
            if outcome == "timeout":
                timed_out = True
                break
            if outcome == "stuck":
                stuck += 1
                self._emit(Event(self.stamp_ns, "stuck", {
                    "trial": index, "pose": [robot.x, robot.y, robot.theta],
                    "waypoint": [wx, wy]}))
        while self._due:  # changes scheduled after the route ends still happen, in order
            self.stamp_ns = max(self.stamp_ns, self._due[0][0])
            self._apply_due()
        self.summary.stuck += stuck
        result = {"trial": index, "t_start": t0 / 1e9, "t_end": self.stamp_ns / 1e9,
                  "path_length": robot.travelled, "stuck_count": stuck,
                  "success": not timed_out, "timed_out": timed_out}
        self.summary.trials.append(result)
        self._emit(Event(self.stamp_ns, "trial_end", result))

    def _apply_due(self) -> bool:
        changed = False
        while self._due and self._due[0][0] <= self.stamp_ns:
            _, change = self._due.pop(0)
            self._flush()  # steps before this stamp saw the old world
            added, removed = self.world.apply(change)
            self._queue.append(WorldUpdate(self.stamp_ns, added, removed))
            self._queue.append(Event(self.stamp_ns, "world_change", {
                "added": {k: list(v) for k, v in added.items()}, "removed": list(removed)}))
            self.summary.changes += 1
            changed = True
        return changed

    def _tick(self, robot: _Robot, deadline: int) -> bool:
        """Advance the clock one dt, apply due changes and sample; False past the deadline."""
        self.stamp_ns += self.step_ns
        changed = self._apply_due()
        self._sample(robot)
        self._world_changed = self._world_changed or changed
        return self.stamp_ns < deadline

    def _turn(self, robot: _Robot, turn: float, deadline: int, snap_to: float | None = None,
              learn: bool = False) -> bool:
        """Turn on the spot by ``turn`` rad at the maximum rate, one dt at a time (odometry
        turns exactly); False past the deadline. ``snap_to`` sets the final true heading
        exactly, against the rounding of the increments."""
        max_turn = self.sc.robot.max_turn_rate * self.sc.robot.dt
        while abs(turn) > _EPS:
            quiet = self._quiet_ticks(deadline)
            if min(quiet, abs(turn) / max_turn) >= _RUN_TICKS and not learn:
                headings, turn = _turn_headings(robot.theta, robot.otheta, turn, max_turn,
                                                0.0 if snap_to is None else snap_to,
                                                snap_to is not None, quiet)
                robot.theta, robot.otheta = headings[-1].tolist()
                poses = np.empty((len(headings), 6))
                poses[:] = (robot.x, robot.y, 0.0, robot.ox, robot.oy, 0.0)
                poses[:, 2], poses[:, 5] = headings[:, 0], headings[:, 1]
                self._sample_run(poses)
                continue
            delta = math.copysign(min(abs(turn), max_turn), turn)
            robot.theta = _wrap(robot.theta + delta)
            robot.otheta = _wrap(robot.otheta + delta)
            turn -= delta
            if snap_to is not None and abs(turn) <= _EPS:
                robot.theta = snap_to
            if not self._tick(robot, deadline):
                return False
            if learn:
                self._learn_last(robot)
        return True

    def _drive_to(self, robot: _Robot, wx: float, wy: float, deadline: int) -> str:
        spec = self.sc.robot
        self._world_changed = False
        dist = math.hypot(wx - robot.x, wy - robot.y)
        if dist < _EPS:
            return "reached"
        heading = math.atan2(wy - robot.y, wx - robot.x)
        if not self._turn(robot, _wrap(heading - robot.theta), deadline, snap_to=heading):
            return "timeout"
        remaining = dist
        allowed = self._allowed(robot)
        step_len = spec.max_speed * spec.dt
        while remaining > _EPS:
            quiet = self._quiet_ticks(deadline)
            if min(quiet, remaining / step_len) >= _RUN_TICKS and not self._world_changed:
                remaining, allowed, blocked = self._straight_run(robot, remaining, allowed,
                                                                 step_len, quiet)
                if blocked:
                    return "stuck"
                continue
            s, allowed, blocked = self._straight(robot, min(step_len, remaining), allowed)
            remaining -= s
            if not self._tick(robot, deadline):
                return "timeout"
            if blocked:
                return "stuck"
        return "reached"

    # ---- goal mode ---------------------------------------------------------------------------

    def _learn_last(self, robot: _Robot) -> None:
        """Tell the brain what the sensors saw at the step just sampled."""
        self._flush()
        self.brain.observe(self._queue[-1].steps()[-1])

    def _navigate(self, index: int, trial: Trial, robot: _Robot, deadline: int) -> dict:
        """Drive the brain's aims with the simulated robot until it stops the trial."""
        self._learn_last(robot)
        run = self.brain.trial(trial.goal, (robot.ox, robot.oy),
                               lambda: self.stamp_ns >= deadline, self._log_plan)
        stuck = 0
        try:
            aim = next(run)
            while True:
                outcome = self._aim(robot, aim.target, aim.cell_box, deadline)
                if outcome == "stuck":
                    stuck += 1
                    self._emit(Event(self.stamp_ns, "stuck", {
                        "trial": index, "pose": [robot.x, robot.y, robot.theta],
                        "aim": [aim.cell, aim.neighbour]}))
                aim = run.send((robot.ox, robot.oy, outcome == "stuck"))
        except StopIteration as done:
            result = dict(done.value)
        result.setdefault("stuck_count", stuck)
        return result

    def _log_plan(self, path: np.ndarray, cells: np.ndarray | None) -> None:
        self._emit(Plan(self.stamp_ns, path))
        if cells is not None:
            self._emit(PartitionCells(self.stamp_ns, cells))

    def _aim(self, robot: _Robot, target, cell_box, deadline: int) -> str:
        """A real aim: turn toward the target, drive straight until the robot (by its
        odometry) leaves ``cell_box`` or reaches the target, or until it detects an obstacle."""
        spec = self.sc.robot
        self._world_changed = False
        tx, ty = target
        dist = math.hypot(tx - robot.ox, ty - robot.oy)
        if dist < _EPS:
            return "reached"
        heading = math.atan2(ty - robot.oy, tx - robot.ox)
        if not self._turn(robot, _wrap(heading - robot.otheta), deadline, learn=True):
            return "timeout"
        allowed = self._allowed(robot)
        step_len = spec.max_speed * spec.dt
        overshoot = 1e-6
        while True:
            remaining = math.hypot(tx - robot.ox, ty - robot.oy)
            exit_at = _exit_distance(robot.ox, robot.oy, robot.otheta, cell_box) + overshoot
            s, allowed, blocked = self._straight(robot, min(step_len, remaining, exit_at),
                                                 allowed)
            if not self._tick(robot, deadline):
                return "timeout"
            self._learn_last(robot)
            if blocked:
                return "stuck"
            if s >= remaining - _EPS:
                return "reached"
            if s >= exit_at - 1e-9:
                x0, y0, x1, y1 = cell_box
                if not (x0 <= robot.ox < x1 and y0 <= robot.oy < y1):
                    return "left"
                # Odometry noise fell short of the edge: drive on until the robot believes it
                # has left (else the aim would be recorded as staying in its own cell).
                overshoot = 1e-3

    def _quiet_ticks(self, deadline: int) -> int:
        """How many ticks from now end before the deadline and before the next change."""
        limit = min(deadline, self._due[0][0]) if self._due else deadline
        return max((limit - 1 - self.stamp_ns) // self.step_ns, 0)

    def _straight_run(self, robot: _Robot, remaining: float, allowed: float, step_len: float,
                      ticks: int) -> tuple[float, float, bool]:
        """Up to ``ticks`` straight steps of ``_drive_to`` in two kernels: the same poses,
        draws and samples as a ``_straight`` and a ``_tick`` each, since no change falls due
        and no deadline passes in them. The step lengths do not depend on the odometry, so
        the draws are counted before they are made (one call: a Python call of
        ``Generator.normal`` per step and sensor was most of the simulation's time)."""
        spec = self.sc.robot
        lengths, blocked = _straight_lengths(remaining, allowed, step_len, ticks)
        moves = int(np.count_nonzero(lengths > 0))
        normals = self.odom_rng.standard_normal(
            moves * ((spec.trans_noise > 0) + (spec.rot_noise > 0)))
        start = np.array([robot.x, robot.y, robot.theta, robot.ox, robot.oy, robot.otheta,
                          robot.travelled])
        poses = _integrate(start, lengths, spec.trans_noise, spec.rot_noise, normals)
        robot.x, robot.y, robot.theta, robot.ox, robot.oy, robot.otheta, robot.travelled = (
            poses[-1].tolist())
        for length in lengths.tolist():
            remaining -= length
            allowed = allowed - length
        self._sample_run(poses[:, :6])
        return remaining, allowed, blocked

    def _sample_run(self, poses: np.ndarray) -> None:
        """``_tick``'s clock and ``_sample`` for each of ``poses`` (x, y, theta, ox, oy,
        otheta), ticks in which no change falls due: the same samples and flushes."""
        stamps = self.stamp_ns + self.step_ns * np.arange(1, len(poses) + 1)
        self.stamp_ns = int(stamps[-1])
        rows = np.column_stack([stamps, poses]).tolist()
        while rows:
            room = _BATCH - len(self._pending)
            self._pending.extend(rows[:room])
            del rows[:room]
            if len(self._pending) >= _BATCH:
                self._flush()

    def _straight(self, robot: _Robot, s: float, allowed: float) -> tuple[float, float, bool]:
        """Drive straight ``s`` m, less if the robot would come closer than its stop distance
        to an obstacle ahead (``allowed``: how far it may go, refreshed if the world changed).
        Returns the distance driven, what is still allowed after it, and whether it stopped."""
        if self._world_changed:
            allowed = self._allowed(robot)
            self._world_changed = False
        blocked = s > allowed
        if blocked:
            s = max(allowed, 0.0)
        self._move(robot, s)
        return s, allowed - s, blocked

    def _allowed(self, robot: _Robot) -> float:
        spec = self.sc.robot
        clearance = disc_clearance((robot.x, robot.y), robot.theta, spec.radius,
                                   self.world.boxes, self.sc.bounds)
        return clearance - spec.stop_distance

    def _move(self, robot: _Robot, s: float) -> None:
        if s <= 0:
            return
        spec = self.sc.robot
        robot.x += s * math.cos(robot.theta)
        robot.y += s * math.sin(robot.theta)
        robot.travelled += s
        ds = s
        if spec.trans_noise > 0:  # a random walk: std trans_noise after 1 m
            ds += self.odom_rng.normal(0.0, spec.trans_noise * math.sqrt(s))
        if spec.rot_noise > 0:
            robot.otheta = _wrap(robot.otheta
                                 + self.odom_rng.normal(0.0, spec.rot_noise * math.sqrt(s)))
        robot.ox += ds * math.cos(robot.otheta)
        robot.oy += ds * math.sin(robot.otheta)
