"""Scenario files, format 1 (``docs/scenario-format.md``): load, validate, default.

Every refusal is one ``ScenarioError`` line naming the file, the key path and what is wrong, e.g.
``exp2.toml: trials[1].changes[0].remove: unknown obstacle 'box-x'``. Angles in the file are
degrees; the dataclasses hold radians.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError, ScenarioError
from ..inputs import regular_file
from ..logio.validate import MIN_BEAM_SPACING, beam_spacing_taken
from ..models import available_models
from ..scenarios import builtin_scenarios, resolve_scenario

__all__ = [
    "Change",
    "IrSpec",
    "LaserSpec",
    "NavigationSpec",
    "Obstacle",
    "RobotSpec",
    "Scenario",
    "Trial",
    "load_scenario",
    "parse_scenario",
]

Rect = tuple[float, float, float, float]


@dataclass(frozen=True)
class Obstacle:
    id: str
    rect: Rect


@dataclass(frozen=True)
class Change:
    at: float
    remove: tuple[str, ...] = ()
    add: tuple[Obstacle, ...] = ()


@dataclass(frozen=True)
class Trial:
    start: tuple[float, float, float]  # x, y (m), heading (rad)
    goal: Rect | None
    time_limit: float
    waypoints: tuple[tuple[float, float], ...] | None
    changes: tuple[Change, ...]


@dataclass(frozen=True)
class RobotSpec:
    radius: float = 0.25
    max_speed: float = 0.3
    max_turn_rate: float = math.radians(90.0)
    stop_distance: float = 0.10
    dt: float = 0.1
    trans_noise: float = 0.0
    rot_noise: float = 0.0  # rad per m travelled


@dataclass(frozen=True)
class LaserSpec:
    aperture: float = math.radians(30.0)
    beams: int = 31
    max_range: float = 2.0
    noise_std: float = 0.0
    mount: tuple[float, float, float] = (0.0, 0.0, 0.0)  # x, y (m), yaw (rad)
    clockwise: bool = False  # beams in decreasing angle, as many real lidars publish them

    @property
    def angle_min(self) -> float:
        return self.aperture / 2 if self.clockwise else -self.aperture / 2

    @property
    def angle_increment(self) -> float:
        step = self.aperture / (self.beams - 1) if self.beams > 1 else 0.0
        return -step if self.clockwise else step


@dataclass(frozen=True)
class IrSpec:
    count: int = 16
    max_range: float = 0.6
    noise_std: float = 0.0

    @property
    def angle_increment(self) -> float:
        return 2 * math.pi / self.count


@dataclass(frozen=True)
class NavigationSpec:
    """Goal mode (docs/navigation.md): parti-game with POTF on the online map."""

    model: str = "pafartna"  # the online map model: any of models.available_models()
    sbg: float = 1.0  # security border gap, a fraction of the robot radius
    min_cell_size: float = 0.1  # m: cells are not split below this
    potf_max_runs: int = 3  # predictive runs per real aim (stops early on a stable path)
    unit_cost: bool = False  # parti-game cost between cells: centre distance, or 1
    max_aims: int = 2000  # real aims per trial before it is declared failed
    initial_splits: int = 0  # initial partition: every cell but the goal halved this often

    def __post_init__(self) -> None:
        if self.model not in available_models():
            raise ConfigError(f"navigation parameter model = {self.model!r}: choose one of "
                              f"{', '.join(available_models())}")
        for name in ("sbg", "min_cell_size", "potf_max_runs", "max_aims", "initial_splits"):
            value, (lo, hi) = getattr(self, name), RANGES[f"navigation.{name}"]
            if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
                raise ConfigError(f"navigation parameter {name} = {value!r} is out of range: "
                                  f"[{lo:g}, {hi:g}]")


@dataclass(frozen=True)
class Scenario:
    name: str
    bounds: Rect
    obstacles: tuple[Obstacle, ...]
    trials: tuple[Trial, ...]
    robot: RobotSpec = field(default_factory=RobotSpec)
    laser: LaserSpec = field(default_factory=LaserSpec)
    ir: IrSpec = field(default_factory=IrSpec)
    navigation: NavigationSpec = field(default_factory=NavigationSpec)
    seed: int = 0
    description: str = ""
    sha256: str = ""


# ---- validation helpers ---------------------------------------------------------------------

# The range of every number a scenario holds, by key path ("[]" for any index), on top of the
# type and sign checks where the key is read: docs/scenario-format.md lists them. Outside these
# a run is a unit error or a runaway (dt = 1e-7 s is a 10^6 times longer run).
RANGES: dict[str, tuple[float, float]] = {
    "seed": (0, 2**63 - 1),
    "world.bounds[]": (-1e4, 1e4),
    "world.obstacles[].rect[]": (-1e4, 1e4),
    "robot.radius": (0, 5), "robot.max_speed": (0, 10), "robot.max_turn_rate": (0, 3600),
    "robot.stop_distance": (0, 2), "robot.dt": (0.001, 1),
    "robot.odometry.trans_noise": (0, 1), "robot.odometry.rot_noise": (0, 90),
    "sensors.laser.aperture": (0, 360), "sensors.laser.beams": (1, 100_000),
    "sensors.laser.max_range": (0, 1000), "sensors.laser.noise_std": (0, 10),
    "sensors.laser.mount[]": (-1e4, 1e4),
    "sensors.ir.count": (0, 3600), "sensors.ir.max_range": (0, 100),
    "sensors.ir.noise_std": (0, 10),
    "navigation.sbg": (0, 10), "navigation.min_cell_size": (0.001, 1e4),
    "navigation.potf_max_runs": (1, 100), "navigation.max_aims": (1, 1_000_000),
    "navigation.initial_splits": (0, 8),
    "trials[].start[]": (-1e4, 1e4), "trials[].goal[]": (-1e4, 1e4),
    "trials[].waypoints[][]": (-1e4, 1e4), "trials[].time_limit": (0, 1e6),
    "trials[].changes[].at": (0, 1e6), "trials[].changes[].add[].rect[]": (-1e4, 1e4),
}
MAX_STEPS_PER_TRIAL = 10_000_000  # time_limit / dt


class _Checker:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {path}: {message}" if path else
                             f"{self.source}: {message}")

    def table(self, value: Any, path: str, allowed: set[str], required: set[str] = frozenset()):
        if not isinstance(value, dict):
            raise self.fail(path, f"must be a table, got {type(value).__name__}")
        for key in value:
            if key not in allowed:
                raise self.fail(_join(path, key),
                                f"unknown key (allowed: {', '.join(sorted(allowed))})")
        for key in sorted(required):
            if key not in value:
                raise self.fail(_join(path, key), "is required")
        return value

    def number(self, value: Any, path: str, *, low: float | None = None, positive=False,
               integer=False, high: float | None = None) -> float:
        kinds = (int,) if integer else (int, float)
        if isinstance(value, bool) or not isinstance(value, kinds):
            raise self.fail(path, f"must be {'an integer' if integer else 'a number'}, "
                            f"got {_show(value)}")
        if isinstance(value, int) and abs(value) > 2**63:
            raise self.fail(path, f"must be a 64-bit integer, got {str(value)[:20]}...")
        if not math.isfinite(value):
            raise self.fail(path, f"must be finite, got {value}")
        if positive and value <= 0:
            raise self.fail(path, f"must be > 0, got {value}")
        if low is not None and value < low:
            raise self.fail(path, f"must be >= {low}, got {value}")
        if high is not None and value > high:
            raise self.fail(path, f"must be <= {high}, got {value}")
        lo, hi = RANGES.get(re.sub(r"\[\d+\]", "[]", path), (-math.inf, math.inf))
        if not lo <= value <= hi:
            raise self.fail(path, f"must lie in [{lo:g}, {hi:g}], got {value:g}")
        return value

    def string(self, value: Any, path: str) -> str:
        if not isinstance(value, str):
            raise self.fail(path, f"must be a string, got {_show(value)}")
        return value

    def numbers(self, value: Any, path: str, length: int) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != length:
            raise self.fail(path, f"must be a list of {length} numbers, got {_show(value)}")
        return tuple(float(self.number(v, f"{path}[{i}]")) for i, v in enumerate(value))

    def rect(self, value: Any, path: str) -> Rect:
        x0, y0, x1, y1 = self.numbers(value, path, 4)
        if x1 <= x0 or y1 <= y0:
            raise self.fail(path, f"needs x0 < x1 and y0 < y1, got {list(value)}")
        return (x0, y0, x1, y1)

    def array(self, value: Any, path: str) -> list:
        if not isinstance(value, list):
            raise self.fail(path, f"must be an array, got {_show(value)}")
        return value


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _inside(rect: Rect, bounds: Rect) -> bool:
    return rect[0] >= bounds[0] and rect[1] >= bounds[1] and rect[2] <= bounds[2] \
        and rect[3] <= bounds[3]


def _disc_hits(x: float, y: float, r: float, rect: Rect) -> bool:
    dx = max(rect[0] - x, 0.0, x - rect[2])
    dy = max(rect[1] - y, 0.0, y - rect[3])
    return dx * dx + dy * dy < r * r


# ---- parsing --------------------------------------------------------------------------------


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file, or a built-in scenario by name (``smoke``,
    ``exp2-object-removed.toml``); raise ``ScenarioError`` with one line otherwise."""
    path = resolve_scenario(path)
    if not path.exists():
        raise ScenarioError(f"{path}: no such file and no built-in scenario of that name "
                            f"(built-in: {', '.join(builtin_scenarios())})")
    try:
        raw = regular_file(path, ScenarioError).read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror or exc}") from None
    return parse_scenario(raw, source=str(path))


def parse_scenario(raw: bytes | str, source: str = "<scenario>") -> Scenario:
    """Validate TOML text as a format-1 scenario."""
    data_bytes = raw.encode() if isinstance(raw, str) else raw
    check = _Checker(source)
    try:
        data = tomllib.loads(data_bytes.decode("utf-8"))
    except UnicodeDecodeError:
        raise check.fail("", "is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise check.fail("", f"is not valid TOML: {exc}") from None
    except RecursionError:
        raise check.fail("", "is nested too deeply to be a scenario") from None

    check.table(data, "", {"format", "name", "description", "seed", "world", "robot",
                           "sensors", "navigation", "trials"}, {"format", "name", "world",
                                                                "trials"})
    if data["format"] != 1 or isinstance(data["format"], bool):
        raise check.fail("format", f"unsupported format {_show(data['format'])}; this tool "
                         "reads format 1")
    name = check.string(data["name"], "name")
    if not name:
        raise check.fail("name", "must not be empty")
    description = check.string(data.get("description", ""), "description")
    seed = int(check.number(data.get("seed", 0), "seed", low=0, integer=True))

    world = check.table(data["world"], "world", {"bounds", "obstacles"}, {"bounds"})
    bounds = check.rect(world["bounds"], "world.bounds")
    obstacles: list[Obstacle] = []
    known: set[str] = set()
    for i, item in enumerate(check.array(world.get("obstacles", []), "world.obstacles")):
        obstacles.append(_obstacle(check, item, f"world.obstacles[{i}]", bounds, known))

    robot = _robot(check, data.get("robot", {}))
    navigation = _navigation(check, data.get("navigation", {}))
    laser, ir = _sensors(check, data.get("sensors", {}))

    trials_raw = check.array(data["trials"], "trials")
    if not trials_raw:
        raise check.fail("trials", "needs at least one trial")
    present = {o.id: o for o in obstacles}
    trials = [
        _trial(check, item, f"trials[{i}]", bounds, robot, present, known)
        for i, item in enumerate(trials_raw)
    ]
    return Scenario(
        name=name, bounds=bounds, obstacles=tuple(obstacles), trials=tuple(trials),
        robot=robot, laser=laser, ir=ir, navigation=navigation, seed=seed,
        description=description,
        sha256=hashlib.sha256(data_bytes).hexdigest(),
    )


def _obstacle(check: _Checker, item: Any, path: str, bounds: Rect, known: set[str]) -> Obstacle:
    check.table(item, path, {"id", "rect"}, {"id", "rect"})
    oid = check.string(item["id"], f"{path}.id")
    if not oid:
        raise check.fail(f"{path}.id", "must not be empty")
    if oid in known:
        raise check.fail(f"{path}.id", f"duplicate obstacle id {oid!r}")
    rect = check.rect(item["rect"], f"{path}.rect")
    if not _inside(rect, bounds):
        raise check.fail(f"{path}.rect", f"{list(rect)} lies outside world.bounds {list(bounds)}")
    known.add(oid)
    return Obstacle(oid, rect)


def _robot(check: _Checker, raw: Any) -> RobotSpec:
    keys = {"radius", "max_speed", "max_turn_rate", "stop_distance", "dt", "odometry"}
    check.table(raw, "robot", keys)
    d = RobotSpec()
    odo = check.table(raw.get("odometry", {}), "robot.odometry", {"trans_noise", "rot_noise"})
    return RobotSpec(
        radius=float(check.number(raw.get("radius", d.radius), "robot.radius", positive=True)),
        max_speed=float(check.number(raw.get("max_speed", d.max_speed), "robot.max_speed",
                                     positive=True)),
        max_turn_rate=math.radians(check.number(raw.get("max_turn_rate", 90.0),
                                                "robot.max_turn_rate", positive=True)),
        stop_distance=float(check.number(raw.get("stop_distance", d.stop_distance),
                                         "robot.stop_distance", low=0.0)),
        dt=float(check.number(raw.get("dt", d.dt), "robot.dt", positive=True)),
        trans_noise=float(check.number(odo.get("trans_noise", 0.0),
                                       "robot.odometry.trans_noise", low=0.0)),
        rot_noise=math.radians(check.number(odo.get("rot_noise", 0.0),
                                            "robot.odometry.rot_noise", low=0.0)),
    )


def _navigation(check: _Checker, raw: Any) -> NavigationSpec:
    d = NavigationSpec()
    check.table(raw, "navigation", {f for f in NavigationSpec.__dataclass_fields__})
    model = check.string(raw.get("model", d.model), "navigation.model")
    if model not in available_models():
        raise check.fail("navigation.model",
                         f"must be one of {', '.join(available_models())}, got {model!r}")
    unit = raw.get("unit_cost", d.unit_cost)
    if not isinstance(unit, bool):
        raise check.fail("navigation.unit_cost", f"must be true or false, got {_show(unit)}")
    return NavigationSpec(
        model=model,
        sbg=float(check.number(raw.get("sbg", d.sbg), "navigation.sbg", low=0.0)),
        min_cell_size=float(check.number(raw.get("min_cell_size", d.min_cell_size),
                                         "navigation.min_cell_size", positive=True)),
        potf_max_runs=int(check.number(raw.get("potf_max_runs", d.potf_max_runs),
                                       "navigation.potf_max_runs", integer=True, low=1)),
        unit_cost=unit,
        max_aims=int(check.number(raw.get("max_aims", d.max_aims), "navigation.max_aims",
                                  integer=True, low=1)),
        initial_splits=int(check.number(raw.get("initial_splits", d.initial_splits),
                                        "navigation.initial_splits", integer=True, low=0,
                                        high=8)),
    )


def _sensors(check: _Checker, raw: Any) -> tuple[LaserSpec, IrSpec]:
    check.table(raw, "sensors", {"laser", "ir"})
    lr = check.table(raw.get("laser", {}), "sensors.laser",
                     {"aperture", "beams", "max_range", "noise_std", "mount", "clockwise"})
    aperture = check.number(lr.get("aperture", 30.0), "sensors.laser.aperture", positive=True)
    if aperture > 360:
        raise check.fail("sensors.laser.aperture", f"must be <= 360 degrees, got {aperture}")
    beams = int(check.number(lr.get("beams", 31), "sensors.laser.beams", integer=True, low=1))
    if beams > 1 and not beam_spacing_taken(math.radians(aperture) / (beams - 1)):
        raise check.fail("sensors.laser", f"{beams} beams over {aperture:g} degrees lie closer "
                         f"than the {MIN_BEAM_SPACING:g} rad a log's scan may have")
    mount = check.numbers(lr.get("mount", [0.0, 0.0, 0.0]), "sensors.laser.mount", 3)
    clockwise = lr.get("clockwise", False)
    if not isinstance(clockwise, bool):
        raise check.fail("sensors.laser.clockwise",
                         f"must be true or false, got {_show(clockwise)}")
    laser = LaserSpec(
        aperture=math.radians(aperture), beams=beams,
        max_range=float(check.number(lr.get("max_range", 2.0), "sensors.laser.max_range",
                                     positive=True)),
        noise_std=float(check.number(lr.get("noise_std", 0.0), "sensors.laser.noise_std",
                                     low=0.0)),
        mount=(mount[0], mount[1], math.radians(mount[2])),
        clockwise=clockwise,
    )
    ir_raw = check.table(raw.get("ir", {}), "sensors.ir", {"count", "max_range", "noise_std"})
    ir = IrSpec(
        count=int(check.number(ir_raw.get("count", 16), "sensors.ir.count", integer=True,
                               low=0)),
        max_range=float(check.number(ir_raw.get("max_range", 0.6), "sensors.ir.max_range",
                                     positive=True)),
        noise_std=float(check.number(ir_raw.get("noise_std", 0.0), "sensors.ir.noise_std",
                                     low=0.0)),
    )
    return laser, ir


def _trial(check: _Checker, item: Any, path: str, bounds: Rect, robot: RobotSpec,
           present: dict[str, Obstacle], known: set[str]) -> Trial:
    check.table(item, path, {"start", "goal", "time_limit", "waypoints", "changes"}, {"start"})
    before = dict(present)
    changes: list[Change] = []
    for k, raw in enumerate(check.array(item.get("changes", []), f"{path}.changes")):
        cpath = f"{path}.changes[{k}]"
        check.table(raw, cpath, {"at", "remove", "add"}, {"at"})
        at = float(check.number(raw["at"], f"{cpath}.at", low=0.0))
        removed = []
        for m, oid in enumerate(check.array(raw.get("remove", []), f"{cpath}.remove")):
            oid = check.string(oid, f"{cpath}.remove[{m}]")
            if oid not in present:
                raise check.fail(f"{cpath}.remove[{m}]", f"no obstacle {oid!r} is present then")
            del present[oid]
            removed.append(oid)
        added = []
        for m, raw_ob in enumerate(check.array(raw.get("add", []), f"{cpath}.add")):
            ob = _obstacle(check, raw_ob, f"{cpath}.add[{m}]", bounds, known)
            present[ob.id] = ob
            added.append(ob)
        changes.append(Change(at, tuple(removed), tuple(added)))
    if any(b.at < a.at for a, b in itertools.pairwise(changes)):
        raise check.fail(f"{path}.changes", "must be listed in order of 'at'")

    x, y, heading = check.numbers(item["start"], f"{path}.start", 3)
    r = robot.radius
    if not (bounds[0] + r <= x <= bounds[2] - r and bounds[1] + r <= y <= bounds[3] - r):
        raise check.fail(f"{path}.start", f"robot (radius {r} m) at ({x}, {y}) does not fit "
                         "inside world.bounds")
    # The start must be free in the world as it is when the trial begins (after at = 0 changes).
    at_start = before
    for change in (c for c in changes if c.at == 0):
        for oid in change.remove:
            del at_start[oid]
        at_start.update((ob.id, ob) for ob in change.add)
    for ob in at_start.values():
        if _disc_hits(x, y, r, ob.rect):
            raise check.fail(f"{path}.start", f"robot at ({x}, {y}) overlaps obstacle {ob.id!r}")
    goal = check.rect(item["goal"], f"{path}.goal") if "goal" in item else None
    if goal is not None and not _inside(goal, bounds):
        raise check.fail(f"{path}.goal", f"{list(goal)} lies outside world.bounds")
    waypoints = None
    if "waypoints" in item:
        wps = check.array(item["waypoints"], f"{path}.waypoints")
        if not wps:
            raise check.fail(f"{path}.waypoints", "must not be empty (omit it for goal mode)")
        waypoints = tuple(tuple(check.numbers(w, f"{path}.waypoints[{i}]", 2))
                          for i, w in enumerate(wps))
        for i, (wx, wy) in enumerate(waypoints):
            if not (bounds[0] <= wx <= bounds[2] and bounds[1] <= wy <= bounds[3]):
                raise check.fail(f"{path}.waypoints[{i}]", f"({wx}, {wy}) lies outside "
                                 "world.bounds")
    elif goal is None:
        raise check.fail(f"{path}.goal", "is required for a trial without waypoints")
    time_limit = float(check.number(item.get("time_limit", 900.0), f"{path}.time_limit",
                                    positive=True))
    if time_limit / robot.dt > MAX_STEPS_PER_TRIAL:
        raise check.fail(f"{path}.time_limit", f"is {time_limit / robot.dt:.3g} control steps "
                         f"of robot.dt = {robot.dt} s; at most {MAX_STEPS_PER_TRIAL:.0e}")
    return Trial((x, y, math.radians(heading)), goal, time_limit, waypoints, tuple(changes))
