"""Scenario files: loading and validation (the file format is in docs/scenario.md)."""

from __future__ import annotations

import hashlib
import math
import os
import re
import stat
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planners.registry import (
    PERCEPTIONS,
    PLANNER_CHOICES,
    PLANNERS,
    PlannerError,
    is_plugin,
)
from planners.registry import resolve as resolve_planner
from psomfb.params import PlannerParams
from world.motion import MOTIONS, WAYPOINT_MODES, Obstacle, ObstacleMotion
from world.realism import CONTACT_RULES, PROFILES, Realism, resolve

__all__ = ["MOTIONS", "Obstacle", "ObstacleMotion", "Scenario", "ScenarioError",
           "load_scenario", "parse_scenario"]
SENSING_MODES = ("rangefinder", "geometric")
#: Limits beyond which the testbed cannot honour a value (bad input, exit 2).
COORDINATE_LIMIT = 1e4
MAX_OBSTACLES = 200
#: The most points in one obstacle's ``waypoints`` or ``goals``.
MAX_POINTS = 1000
#: Laws that need ``[arena] bounds``: the walls they reflect off or walk between.
ARENA_MOTIONS = ("bounce", "random-walk", "pedestrian")
PLANNER_INT_LIMITS = {"iterations": 100, "particles": 100, "bats": 100, "mfb_iterations": 100,
                      "max_repairs": 20, "ompl_iterations": 1_000_000, "restarts": 1000,
                      "samples": 100_000}
PLANNER_FLOAT_LIMITS = {"search_radius": 100.0, "budget": 60.0, "escape_radius": 10.0,
                        "f_max": 1e3, "f_min": 1e3, "sigma": 100.0, "replan_period": 60.0,
                        "escape_after": 1e3, "margin": 1.0, "safety_distance": 1.0,
                        "oda_margin": 1.0, "c1": 10.0, "c2": 10.0, "rho": 10.0, "delta": 10.0,
                        "loudness0": 10.0, "gamma": 100.0}
#: The largest planner seed, in the file and on the command line: seeds are TOML's
#: 64-bit signed integers, and the recording's ``/meta`` seed is a Rerun int64 (NumPy's
#: SeedSequence would take any non-negative integer, JSON too).
MAX_SEED = 2**63 - 1
MAX_FILE_BYTES = 1024 * 1024
_NAME = re.compile(r"[a-z0-9_-]+")


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: robot, sensing, planner, simulation and obstacles."""

    name: str
    description: str
    start: np.ndarray
    goal: np.ndarray
    robot_radius: float
    max_speed: float
    goal_tolerance: float
    sensing_range: float
    rays_per_sector: int
    sensing_mode: str
    planner: PlannerParams
    seed: int
    timestep: float
    control_period: float
    time_limit: float
    bounds: np.ndarray
    obstacles: tuple[Obstacle, ...]
    source: str = ""
    perception: str = "static"
    max_range: float = 4.0
    arena_given: bool = False
    profile: str = "ideal"
    realism_keys: tuple[tuple[str, Any], ...] = ()
    world_seed: int = 0
    realism: Realism = field(init=False, repr=False, compare=False)
    motion: ObstacleMotion = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Precompute the vectorised motion laws."""
        object.__setattr__(self, "motion", ObstacleMotion(self.obstacles, self.bounds,
                                                          self.world_seed, self.timestep))
        object.__setattr__(self, "realism", resolve(self.profile, dict(self.realism_keys)))

    def with_planner(self, algorithm: str | None = None, seed: int | None = None,
                     perception: str | None = None, profile: str | None = None) -> Scenario:
        """A copy with the planner, seed, perception or profile overridden (the flags).

        Args:
            algorithm: planner name (a registry name or a plug-in's ``module:Class``),
                or None to keep the file's.
            seed: planner seed, or None to keep the file's.
            perception: ``[perception] prior``, or None to keep the file's.
            profile: ``profile``, or None to keep the file's (keys the file sets
                explicitly still override the profile).

        Returns:
            The new scenario.

        Raises:
            ValueError: a seed outside [0, :data:`MAX_SEED`], or an unknown planner
                (a plug-in's ``module:Class`` that does not resolve, too), perception or
                profile.
        """
        if seed is not None and not 0 <= seed <= MAX_SEED:
            raise ValueError(f"seed: must be in [0, 2**63 - 1], got {_show(seed)}")
        if algorithm is not None and is_plugin(algorithm):
            try:
                resolve_planner(algorithm)  # the plug-in's module imported, its class checked
            except PlannerError as exc:
                raise ValueError(str(exc)) from None  # "planner 'm:C': ..."
        for what, value, known in (("planner", algorithm, PLANNER_CHOICES),
                                   ("perception", perception, PERCEPTIONS),
                                   ("profile", profile, PROFILES)):
            if value is not None and value not in known:
                raise ValueError(f"{what}: unknown {what} {value!r} "
                                 f"(choose from {', '.join(known)})")
        params = self.planner
        if algorithm is not None:
            params = PlannerParams(**{**params.__dict__, "algorithm": algorithm})
        kwargs = {k: getattr(self, k) for k in self.__dataclass_fields__
                  if k not in ("motion", "realism")}
        if profile is not None:
            kwargs["profile"] = profile
        kwargs["planner"] = params
        if seed is not None:
            kwargs["seed"] = seed
        if perception is not None:
            kwargs["perception"] = perception
        return Scenario(**kwargs)

    def with_realism(self, profile: str, keys: dict[str, Any]) -> Scenario:
        """A copy under another profile, with exactly these explicit realism keys.

        Args:
            profile: one of :data:`world.realism.PROFILES`.
            keys: ``{Realism field: value}`` overriding the profile.

        Returns:
            The new scenario.
        """
        kwargs = {k: getattr(self, k) for k in self.__dataclass_fields__
                  if k not in ("motion", "realism")}
        kwargs["profile"] = profile
        kwargs["realism_keys"] = tuple(sorted(keys.items()))
        return Scenario(**kwargs)

    def world_digest(self) -> bytes:
        """SHA-256 of the world's identity: its ``name``, ``description`` and ``world_seed``.

        The world's own noise is keyed on it (:func:`sim.task.noise_generators`). No
        planner is given the name, the description or the world seed, so no planner
        input lets it rebuild the noise; and the obstacles are not in it, so a world with
        one obstacle more draws the same noise (an unseen obstacle changes nothing:
        perception stays testable as causal), as do two planners or two realism rungs on
        the same world and seed.

        Returns:
            32 bytes.
        """
        text = repr((self.name, self.description, self.world_seed))
        return hashlib.sha256(text.encode("utf-8")).digest()

    def prior_obstacles(self) -> np.ndarray:
        """Which obstacles the planner is given as its map, by the perception mode.

        Returns:
            (M,) bool: every obstacle under ``"all"``, the static ones under
            ``"static"``, none under ``"none"``.
        """
        if self.perception == "all":
            return np.ones(len(self.obstacles), dtype=bool)
        if self.perception == "static":
            return ~self.motion.moving
        return np.zeros(len(self.obstacles), dtype=bool)

    def known_bounds(self) -> np.ndarray:
        """The arena as the robot is told it.

        ``[arena] bounds`` when the file gives them; otherwise the box around the start,
        the goal and the obstacles of the prior map (their positions at t = 0), 1 m
        larger: never the positions of obstacles the robot has not been told about.

        Returns:
            (4,) ``[xmin, ymin, xmax, ymax]``.
        """
        if self.arena_given:
            return self.bounds
        known = self.motion.center0[self.prior_obstacles()]
        pts = np.vstack([self.start, self.goal, known])
        return np.concatenate([pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0])


# ----------------------------------------------------------------------------- loading


def _printable(text: str) -> str:
    """Text with control characters escaped, so that a message stays on one line."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in text)


def _fail(where: str, key: str, what: str) -> ScenarioError:
    return ScenarioError(_printable(f"{where}: {key}: {what}"))


class _Reader:
    """Typed access to one TOML table, raising ScenarioError naming the key."""

    def __init__(self, where: str, table: Any, prefix: str, allowed: set[str]) -> None:
        self.where = where
        self.prefix = prefix
        if not isinstance(table, dict):
            raise _fail(where, prefix.rstrip("."), "must be a table")
        self.table = table
        for key in table:
            if key not in allowed:
                raise _fail(where, prefix + key, "unknown key")

    def _key(self, key: str) -> str:
        return self.prefix + key

    def has(self, key: str) -> bool:
        return key in self.table

    def _float(self, key: str, value: Any, what: str) -> float:
        """The one place a TOML number becomes a float: a finite float or ScenarioError.

        An integer beyond a float's range (TOML integers are unbounded) is refused here,
        not left to raise OverflowError in ``float()``.
        """
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(self.where, self._key(key), f"{what}, not {_kind(value)}")
        try:
            number = float(value)
        except OverflowError:
            raise _fail(self.where, self._key(key),
                        f"must be finite, got {_show(value)}") from None
        if not math.isfinite(number):
            raise _fail(self.where, self._key(key), "must be finite")
        return number

    def number(self, key: str, default: float | None = None, *, positive: bool = False,
               nonnegative: bool = False, lo: float | None = None,
               hi: float | None = None) -> float:
        if key not in self.table:
            if default is None:
                raise _fail(self.where, self._key(key), "required key is missing")
            return default
        value = self._float(key, self.table[key], "must be a number")
        if positive and value <= 0:
            raise _fail(self.where, self._key(key), f"must be > 0, got {value:g}")
        if nonnegative and value < 0:
            raise _fail(self.where, self._key(key), f"must be >= 0, got {value:g}")
        if lo is not None and value < lo:
            raise _fail(self.where, self._key(key), f"must be >= {lo:g}, got {value:g}")
        if hi is not None and value > hi:
            raise _fail(self.where, self._key(key), f"must be <= {hi:g}, got {value:g}")
        return value

    def integer(self, key: str, default: int, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        if key not in self.table:
            return default
        value = self.table[key]
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(self.where, self._key(key), f"must be an integer, not {_kind(value)}")
        if minimum is not None and value < minimum:
            raise _fail(self.where, self._key(key), f"must be >= {minimum}, got {_show(value)}")
        if maximum is not None and value > maximum:
            raise _fail(self.where, self._key(key), f"must be <= {maximum}, got {_show(value)}")
        return value

    def string(self, key: str, default: str | None = None) -> str:
        if key not in self.table:
            if default is None:
                raise _fail(self.where, self._key(key), "required key is missing")
            return default
        value = self.table[key]
        if not isinstance(value, str):
            raise _fail(self.where, self._key(key), f"must be a string, not {_kind(value)}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        if key not in self.table:
            return default
        value = self.table[key]
        if not isinstance(value, bool):
            raise _fail(self.where, self._key(key), f"must be true or false, not {_kind(value)}")
        return value

    def vector(self, key: str, length: int = 2, required: bool = True) -> tuple[float, ...]:
        if key not in self.table:
            if required:
                raise _fail(self.where, self._key(key), "required key is missing")
            return ()
        value = self.table[key]
        if not isinstance(value, list) or len(value) != length:
            raise _fail(self.where, self._key(key), f"must be an array of {length} numbers")
        out = []
        for item in value:
            number = self._float(key, item, f"must be an array of {length} numbers")
            if abs(number) > COORDINATE_LIMIT:
                raise _fail(self.where, self._key(key),
                            f"coordinates must be within +-{COORDINATE_LIMIT:g} m")
            out.append(number)
        return tuple(out)

    def points(self, key: str) -> tuple[tuple[float, float], ...]:
        """A required array of 1 to :data:`MAX_POINTS` ``[x, y]`` points; items named."""
        if key not in self.table:
            raise _fail(self.where, self._key(key), "required key is missing")
        value = self.table[key]
        if not isinstance(value, list) or not 1 <= len(value) <= MAX_POINTS:
            raise _fail(self.where, self._key(key),
                        f"must be an array of 1 to {MAX_POINTS} [x, y] points")
        items = _Reader(self.where, {f"{key}[{j}]": item for j, item in enumerate(value)},
                        self.prefix, {f"{key}[{j}]" for j in range(len(value))})
        return tuple(items.vector(f"{key}[{j}]") for j in range(len(value)))  # type: ignore[misc]


def _show(value: int | float) -> str:
    """A number for a message: a huge integer by its digit count, not its 400 digits."""
    text = str(value)
    digits = len(text.lstrip("-"))
    if digits <= 20:
        return text
    return f"{'a negative' if value < 0 else 'an'} integer of {digits} digits"


def _kind(value: Any) -> str:
    return {bool: "a boolean", str: "a string", list: "an array", dict: "a table",
            int: "an integer", float: "a float"}.get(type(value), type(value).__name__)


_TOP = {"name", "description", "robot", "sensing", "planner", "sim", "obstacles", "arena",
        "perception", "profile", "dynamics"}
_ROBOT = {"start", "goal", "radius", "max_speed", "goal_tolerance"}
_SENSING = {"range", "rays_per_sector", "mode", "max_range", "noise_std", "dropout", "latency",
            "pose_noise", "pose_noise_time"}
_PERCEPTION = {"prior"}
_SIM = {"timestep", "control_period", "time_limit", "on_contact", "world_seed"}
_DYNAMICS = {"mass", "max_accel", "lag"}
_OBSTACLE_KEYS = {
    "static": {"center", "radius", "motion"},
    "linear": {"center", "radius", "motion", "speed", "heading_deg"},
    "circular": {"center", "radius", "motion", "speed", "orbit_center", "clockwise"},
    "waypoints": {"center", "radius", "motion", "speed", "waypoints", "mode"},
    "bounce": {"center", "radius", "motion", "speed", "heading_deg"},
    "random-walk": {"center", "radius", "motion", "speed", "heading_deg", "turn_std_deg"},
    "pedestrian": {"center", "radius", "motion", "speed", "goals", "mass"},
}


def _planner(where: str, table: Any) -> tuple[PlannerParams, int]:
    types = PlannerParams.field_types()
    reader = _Reader(where, table, "planner.", set(types) | {"seed", "latency"})
    defaults = PlannerParams()
    values: dict[str, Any] = {}
    for key, kind in types.items():
        if not reader.has(key):
            continue
        if kind is bool:
            values[key] = reader.boolean(key, getattr(defaults, key))
        elif kind is int:
            values[key] = reader.integer(key, getattr(defaults, key), minimum=1,
                                         maximum=PLANNER_INT_LIMITS.get(key))
        elif kind is str:
            values[key] = reader.string(key)
        else:
            values[key] = reader.number(key, hi=PLANNER_FLOAT_LIMITS.get(key))
    if "algorithm" in values and is_plugin(values["algorithm"]):
        try:  # a plug-in's module:Class (docs/custom_planner.md): imported and checked now
            resolve_planner(values["algorithm"])
        except PlannerError as exc:
            raise _fail(where, "planner.algorithm", str(exc)) from None
    elif "algorithm" in values and values["algorithm"] not in PLANNERS:
        raise _fail(where, "planner.algorithm",
                    f"unknown planner {values['algorithm']!r} (choose from {', '.join(PLANNERS)})")
    seed = reader.integer("seed", 0, minimum=0, maximum=MAX_SEED)
    try:
        params = PlannerParams(**values)
    except ValueError as exc:
        raise _fail(where, "planner." + str(exc).split(":")[0],
                    str(exc).split(":", 1)[1].strip()) from None
    return params, seed


def _obstacle(where: str, index: int, table: Any) -> Obstacle:
    prefix = f"obstacles[{index}]."
    if not isinstance(table, dict):
        raise _fail(where, f"obstacles[{index}]", "must be a table")
    motion = table.get("motion", "static")
    if not isinstance(motion, str):
        raise _fail(where, prefix + "motion", f"must be a string, not {_kind(motion)}")
    if motion not in MOTIONS:
        raise _fail(where, prefix + "motion",
                    f"unknown motion {motion!r} (choose from {', '.join(MOTIONS)})")
    allowed = _OBSTACLE_KEYS[motion]
    for key in table:
        if key not in allowed:
            all_keys = set().union(*_OBSTACLE_KEYS.values())
            what = (f"not used by motion {motion!r}" if key in all_keys else "unknown key")
            raise _fail(where, prefix + key, what)
    r = _Reader(where, table, prefix, allowed)
    center = r.vector("center")
    radius = r.number("radius", positive=True, lo=0.01, hi=50.0)
    if motion == "static":
        return Obstacle((center[0], center[1]), radius)
    c = (center[0], center[1])
    if motion == "pedestrian":
        speed = r.number("speed", positive=True, hi=3.0)
        goals = r.points("goals")
        mass = r.number("mass", 70.0, lo=1.0, hi=500.0)
        return Obstacle(c, radius, motion, speed, goals=goals, mass=mass)  # type: ignore[arg-type]
    speed = r.number("speed", nonnegative=True, hi=1000.0)
    if motion in ("linear", "bounce"):
        heading = r.number("heading_deg")
        return Obstacle(c, radius, motion, speed, heading)
    if motion == "random-walk":
        heading = r.number("heading_deg", 0.0)
        turn = r.number("turn_std_deg", 30.0, nonnegative=True, hi=3600.0)
        return Obstacle(c, radius, motion, speed, heading, turn_std_deg=turn)
    if motion == "waypoints":
        points = r.points("waypoints")
        mode = r.string("mode", "loop")
        if mode not in WAYPOINT_MODES:
            raise _fail(where, prefix + "mode",
                        f"unknown mode {mode!r} (choose from {', '.join(WAYPOINT_MODES)})")
        return Obstacle(c, radius, motion, speed, waypoints=points,  # type: ignore[arg-type]
                        mode=mode)
    orbit = r.vector("orbit_center")
    if math.hypot(center[0] - orbit[0], center[1] - orbit[1]) <= 1e-9:
        raise _fail(where, prefix + "orbit_center",
                    "equals center: a circular obstacle needs an orbit radius > 0")
    return Obstacle((center[0], center[1]), radius, "circular", speed, 0.0,
                    (orbit[0], orbit[1]), r.boolean("clockwise", False))


def _check_pedestrian_room(where: str, i: int, obstacles: tuple[Obstacle, ...]) -> None:
    """Pedestrian i starts clear of every other obstacle, and its goals of the static ones.

    A body that starts inside another is a solver blow-out at t = 0, and a goal inside a
    static obstacle cannot be reached without entering it.
    """
    o = obstacles[i]
    for k, other in enumerate(obstacles):
        if k == i:
            continue
        reach = o.radius + other.radius
        if math.hypot(o.center[0] - other.center[0], o.center[1] - other.center[1]) <= reach:
            raise _fail(where, f"obstacles[{i}].center",
                        f"the pedestrian overlaps obstacles[{k}] at t = 0")
        if other.motion != "static":
            continue
        for j, g in enumerate(o.goals):
            if math.hypot(g[0] - other.center[0], g[1] - other.center[1]) <= reach:
                raise _fail(where, f"obstacles[{i}].goals[{j}]",
                            f"a pedestrian there would overlap obstacles[{k}]")


def _check_arena_motions(where: str, obstacles: tuple[Obstacle, ...],
                         bounds: np.ndarray | None) -> None:
    """The laws that need ``[arena]`` have it, and start inside it.

    A bouncing or walking obstacle's circle lies inside the arena at t = 0 (the arena
    wider than its diameter on each axis); a pedestrian's centre and its goals inside it.
    """
    for i, o in enumerate(obstacles):
        if o.motion not in ARENA_MOTIONS:
            continue
        prefix = f"obstacles[{i}]."
        if bounds is None:
            raise _fail(where, prefix + "motion", f"{o.motion!r} needs [arena] bounds")
        lo, hi = bounds[:2], bounds[2:]
        if o.motion == "pedestrian":
            for key, points in (("center", (o.center,)), ("goals", o.goals)):
                for j, p in enumerate(points):
                    if not (lo[0] <= p[0] <= hi[0] and lo[1] <= p[1] <= hi[1]):
                        name = prefix + (key if key == "center" else f"{key}[{j}]")
                        raise _fail(where, name, "lies outside arena.bounds")
            _check_pedestrian_room(where, i, obstacles)
            continue
        if np.any(hi - lo <= 2.0 * o.radius):
            raise _fail(where, prefix + "radius",
                        f"a {o.motion} obstacle's diameter {2.0 * o.radius:g} must be smaller "
                        "than the arena's width and height")
        c = np.array(o.center)
        if np.any(c < lo + o.radius) or np.any(c > hi - o.radius):
            raise _fail(where, prefix + "center",
                        f"a {o.motion} obstacle's circle must lie inside arena.bounds at t = 0")


def _realism(where: str, data: dict[str, Any], sensing: _Reader, sim: _Reader,
             control_period: float, timestep: float) -> tuple[tuple[str, Any], ...]:
    """The realism keys the file sets explicitly, validated (see :mod:`world.realism`)."""
    out: dict[str, Any] = {}
    dyn = _Reader(where, data.get("dynamics", {}), "dynamics.", _DYNAMICS)
    for key, lo, hi in (("mass", 0.1, 1000.0), ("max_accel", 0.01, 100.0),
                        ("lag", 0.0, 5.0)):
        if dyn.has(key):
            value = dyn.number(key, positive=True)
            if not lo <= value <= hi:
                raise _fail(where, f"dynamics.{key}", f"must be in [{lo:g}, {hi:g}], "
                                                      f"got {value:g}")
            out[key] = value
    if "lag" in out and out["lag"] < 2.0 * timestep:
        raise _fail(where, "dynamics.lag", f"must be >= 2 * sim.timestep, got {out['lag']:g}")
    if sensing.has("noise_std"):
        out["noise_std"] = sensing.number("noise_std", nonnegative=True)
        if out["noise_std"] > 1.0:
            raise _fail(where, "sensing.noise_std", f"must be <= 1, got {out['noise_std']:g}")
    if sensing.has("dropout"):
        out["dropout"] = sensing.number("dropout", nonnegative=True)
        if out["dropout"] > 1.0:
            raise _fail(where, "sensing.dropout", f"must be in [0, 1], got {out['dropout']:g}")
    if sensing.has("pose_noise"):
        out["pose_noise"] = sensing.number("pose_noise", nonnegative=True, hi=1.0)
    if sensing.has("pose_noise_time"):
        out["pose_noise_time"] = sensing.number("pose_noise_time", positive=True, hi=1000.0)
    planner = data.get("planner", {})
    latencies = (("sensing_latency", "sensing.latency", sensing.table),
                 ("planner_latency", "planner.latency", planner))
    for field_name, key, table in latencies:
        if isinstance(table, dict) and "latency" in table:
            value = _Reader(where, {"latency": table["latency"]}, key[:-7], {"latency"}).number(
                "latency", nonnegative=True)
            if value > 10.0:  # first: a huge value has no whole number of periods
                raise _fail(where, key, f"must be <= 10, got {value:g}")
            ticks = value / control_period
            if abs(ticks - round(ticks)) > 1e-9 * max(1.0, ticks):
                raise _fail(where, key, f"must be a multiple of sim.control_period "
                                        f"({control_period:g}), got {value:g}")
            out[field_name] = value
    if sim.has("on_contact"):
        rule = sim.string("on_contact")
        if rule not in CONTACT_RULES:
            raise _fail(where, "sim.on_contact",
                        f"unknown rule {rule!r} (choose from {', '.join(CONTACT_RULES)})")
        out["on_contact"] = rule
    return tuple(sorted(out.items()))


def parse_scenario(data: dict[str, Any], where: str) -> Scenario:
    """Validate a parsed TOML document and build a Scenario.

    Args:
        data: the document as ``tomllib`` returns it.
        where: the file name used in error messages.

    Returns:
        The scenario.

    Raises:
        ScenarioError: naming the file, the key and what is wrong.
    """
    top = _Reader(where, data, "", _TOP)
    name = top.string("name")
    if not _NAME.fullmatch(name):
        raise _fail(where, "name", f"{name!r} must match [a-z0-9_-]+")
    description = top.string("description", "")
    if "robot" not in data:
        raise _fail(where, "robot", "required table is missing")
    robot = _Reader(where, data["robot"], "robot.", _ROBOT)
    start = np.array(robot.vector("start"))
    goal = np.array(robot.vector("goal"))
    radius = robot.number("radius", positive=True, lo=0.01, hi=10.0)
    max_speed = robot.number("max_speed", 0.5, positive=True, hi=20.0)
    goal_tol = robot.number("goal_tolerance", 0.05, positive=True, lo=1e-4, hi=10.0)
    if np.array_equal(start, goal):
        raise _fail(where, "robot.goal", "equals robot.start")

    sensing = _Reader(where, data.get("sensing", {}), "sensing.", _SENSING)
    sensing_range = sensing.number("range", 0.8, positive=True, hi=50.0)
    rays = sensing.integer("rays_per_sector", 9, minimum=1, maximum=64)
    mode = sensing.string("mode", "rangefinder")
    if mode not in SENSING_MODES:
        raise _fail(where, "sensing.mode",
                    f"unknown mode {mode!r} (choose from {', '.join(SENSING_MODES)})")
    max_range = sensing.number("max_range", 4.0, positive=True)
    if max_range < radius + sensing_range:
        raise _fail(where, "sensing.max_range",
                    f"must be >= robot.radius + sensing.range = {radius + sensing_range:g}, "
                    f"got {max_range:g}")
    if max_range > 100.0:
        raise _fail(where, "sensing.max_range", f"must be <= 100, got {max_range:g}")

    perception = _Reader(where, data.get("perception", {}), "perception.", _PERCEPTION)
    prior = perception.string("prior", "static")
    if prior not in PERCEPTIONS:
        raise _fail(where, "perception.prior",
                    f"unknown prior {prior!r} (choose from {', '.join(PERCEPTIONS)})")

    params, seed = _planner(where, data.get("planner", {}))

    sim = _Reader(where, data.get("sim", {}), "sim.", _SIM)
    timestep = sim.number("timestep", 0.005, positive=True, lo=1e-4)
    if timestep > 0.01:
        raise _fail(where, "sim.timestep", f"must be <= 0.01, got {timestep:g}")
    control = sim.number("control_period", 0.05, positive=True)
    if control > 0.1:
        raise _fail(where, "sim.control_period", f"must be <= 0.1, got {control:g}")
    if control < timestep:
        raise _fail(where, "sim.control_period", "must be >= sim.timestep")
    steps = control / timestep
    if abs(steps - round(steps)) > 1e-9 * steps:
        raise _fail(where, "sim.control_period",
                    f"must be a multiple of sim.timestep ({timestep:g}), got {control:g}")
    time_limit = sim.number("time_limit", 120.0, positive=True, hi=1e6)
    if time_limit < control:
        raise _fail(where, "sim.time_limit",
                    f"must be >= sim.control_period ({control:g}), got {time_limit:g}")
    world_seed = sim.integer("world_seed", 0, minimum=0, maximum=MAX_SEED)
    realism_keys = _realism(where, data, sensing, sim, control, timestep)
    profile = top.string("profile", "ideal")
    if profile not in PROFILES:
        raise _fail(where, "profile",
                    f"unknown profile {profile!r} (choose from {', '.join(PROFILES)})")

    raw_obstacles = data.get("obstacles", [])
    if not isinstance(raw_obstacles, list):
        raise _fail(where, "obstacles", "must be an array of tables ([[obstacles]])")
    if len(raw_obstacles) > MAX_OBSTACLES:
        raise _fail(where, "obstacles", f"at most {MAX_OBSTACLES}, got {len(raw_obstacles)}")
    obstacles = tuple(_obstacle(where, i, t) for i, t in enumerate(raw_obstacles))
    for i, o in enumerate(obstacles):
        for label, point in (("robot.start", start), ("robot.goal", goal)):
            gap = math.hypot(point[0] - o.center[0], point[1] - o.center[1])
            if gap <= radius + o.radius:
                raise _fail(where, label,
                            f"robot at {label.split('.')[1]} touches obstacles[{i}] at t = 0")

    if "arena" in data:
        arena = _Reader(where, data["arena"], "arena.", {"bounds"})
        bounds = np.array(arena.vector("bounds", 4))
        if bounds[2] <= bounds[0] or bounds[3] <= bounds[1]:
            raise _fail(where, "arena.bounds", "must be [xmin, ymin, xmax, ymax] with max > min")
        for label, point in (("robot.start", start), ("robot.goal", goal)):
            if not (bounds[0] <= point[0] <= bounds[2] and bounds[1] <= point[1] <= bounds[3]):
                raise _fail(where, label, "lies outside arena.bounds")
    else:
        pts = np.vstack([start, goal] + [np.array(o.center) for o in obstacles])
        bounds = np.concatenate([pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0])
    _check_arena_motions(where, obstacles, bounds if "arena" in data else None)

    return Scenario(
        name=name, description=description, start=start, goal=goal, robot_radius=radius,
        max_speed=max_speed, goal_tolerance=goal_tol, sensing_range=sensing_range,
        rays_per_sector=rays, sensing_mode=mode, planner=params, seed=seed,
        timestep=timestep, control_period=control, time_limit=time_limit, bounds=bounds,
        obstacles=obstacles, source=where, perception=prior, max_range=max_range,
        arena_given="arena" in data, profile=profile, realism_keys=realism_keys,
        world_seed=world_seed,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Args:
        path: the TOML file.

    Returns:
        The scenario.

    Raises:
        ScenarioError: the file is missing, unreadable, not TOML or not a valid
            scenario; the message names the file and the key.
    """
    where = str(path)
    try:
        info = os.stat(path)
        if stat.S_ISDIR(info.st_mode):
            raise IsADirectoryError
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioError(_printable(f"{where}: not a regular file"))
        if info.st_size > MAX_FILE_BYTES:
            raise ScenarioError(_printable(
                f"{where}: larger than {MAX_FILE_BYTES // 1024} KiB, not a scenario file"))
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise ScenarioError(_printable(f"{where}: no such file")) from None
    except IsADirectoryError:
        raise ScenarioError(_printable(f"{where}: is a directory, not a scenario file")) from None
    except OSError as exc:
        raise ScenarioError(_printable(f"{where}: cannot read: {exc.strerror}")) from None
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark is allowed
    except UnicodeDecodeError:
        raise ScenarioError(_printable(f"{where}: not a TOML file (not UTF-8 text)")) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(_printable(f"{where}: not valid TOML: {exc}")) from None
    except (RecursionError, ValueError) as exc:
        # tomllib recurses once a nesting level (RecursionError near 500 levels) and
        # refuses an integer of more than sys.get_int_max_str_digits() digits with a
        # plain ValueError: name the key from a lexical scan of the text
        deep = isinstance(exc, RecursionError)
        key, line, size = _culprit(text, deep)
        what = (f"arrays or inline tables nested {size} deep, not a scenario value" if deep
                else f"an integer of {size} digits, beyond any number the file may hold")
        raise _fail(where, key, f"{what} (line {line})") from None
    return parse_scenario(data, where)


#: The lexical pieces of TOML that :func:`_culprit` tells apart (strings and comments
#: are skipped whole, so that brackets and digits inside them do not count).
_TOKEN = re.compile(r'''
    (?P<string>"""(?:[^\\]|\\.)*?"""|\'\'\'.*?\'\'\'|"(?:[^"\\\n]|\\.)*"|'[^'\n]*')
  | (?P<comment>\#[^\n]*)
  | (?P<punct>[\[\]{}=,\n])
  | (?P<bare>[^\s"'\#\[\]{}=,]+)
  | (?P<other>\S)
''', re.VERBOSE | re.DOTALL)


def _culprit(text: str, deep: bool) -> tuple[str, int, int]:
    """The key whose value is nested deepest (or holds the longest integer literal).

    Args:
        text: the TOML text.
        deep: look for the deepest nesting (else for the longest integer).

    Returns:
        ``(dotted key, line, depth or digits)``; the key is ``"<document>"`` if none
        is found.
    """
    best = ("<document>", 1, 0)
    prefix, key, words = "", "", []
    seen: dict[str, int] = {}
    depth, line, at_line_start = 0, 1, True
    skip = 0
    for m in _TOKEN.finditer(text):
        kind, token = m.lastgroup, m.group()
        if m.start() < skip:  # the rest of a header line
            continue
        if kind == "punct" and token == "\n":
            line += 1
            if depth == 0:
                words, at_line_start = [], True
            continue
        if kind == "comment":
            continue
        if depth == 0 and at_line_start and token == "[":  # a [table] or [[table]] header
            skip = text.find("\n", m.start()) % (len(text) + 1)  # -1: the end
            header = text[m.start():skip].split("#")[0]
            name = header.strip().strip("[]").strip().replace(" ", "")
            if header.lstrip().startswith("[["):  # the k-th table of an array of tables
                seen[name] = seen.get(name, -1) + 1
                name += f"[{seen[name]}]"
            prefix = name + "."
            continue
        at_line_start = False
        if depth == 0 and token == "=":
            key = prefix + "".join(words).replace(" ", "")
            words = []
        elif depth == 0 and kind in ("bare", "string"):
            words.append(token.strip("\"'"))
        if token in "[{" and kind == "punct":
            depth += 1
            if deep and depth > best[2]:
                best = (key or "<document>", line, depth)
        elif token in "]}" and kind == "punct":
            depth = max(depth - 1, 0)
        elif not deep and kind == "bare":
            digits = len(token.lstrip("+-").replace("_", ""))
            if token.lstrip("+-").replace("_", "").isdigit() and digits > best[2]:
                best = (key or "<document>", line, digits)
    return best
