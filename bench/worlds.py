"""Seeded random worlds in the scenario format (CONTRACT.md section 1).

A world is a plain dict shaped like a parsed scenario file, so it can be written out as
TOML (:func:`to_toml`) or validated straight into a Scenario (:func:`world_scenario`).
The same seed gives the same world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.tangent_graph import shortest_path
from world.scenario import Scenario, parse_scenario


@dataclass(frozen=True)
class WorldSpec:
    """Parameters of a random world family.

    Attributes:
        size: the arena is ``[0, size]^2`` (m).
        obstacles: number of obstacles.
        radius: (min, max) obstacle radius (m).
        dynamic: fraction of obstacles that move (half linear, half circular).
        speed: (min, max) obstacle speed (m/s).
        robot_radius: r_MR (m).
        time_limit: seconds before timeout.
    """

    size: float = 10.0
    obstacles: int = 6
    radius: tuple[float, float] = (0.3, 1.0)
    dynamic: float = 0.0
    speed: tuple[float, float] = (0.05, 0.2)
    robot_radius: float = 0.3
    time_limit: float = 90.0


#: Tags the random worlds' seed sequences, so no world shares a stream with a planner.
WORLD_STREAM = 0x57_0D_1D


#: The random suites and the offsets of their world seeds (no two suites share a world).
SUITE_OFFSETS = {"static": 0, "dynamic": 1000, "cluttered": 2000}


def suite_spec(suite: str, k: int) -> WorldSpec:
    """The world family of the k-th world of a random suite.

    ``static``: 8 obstacles of radius 0.3-1.0 m. ``dynamic``: the same, 60 % of them
    moving at 0.05-0.25 m/s. ``cluttered``: 6 to 14 static obstacles of radius
    0.3-1.1 m that may overlap into walls and pockets, robot radius 0.2, 0.3 and 0.5 m
    in turn.

    Args:
        suite: ``static``, ``dynamic`` or ``cluttered``.
        k: the world's index in the suite.

    Returns:
        The family.

    Raises:
        ValueError: an unknown suite.
    """
    if suite == "static":
        return WorldSpec(obstacles=8)
    if suite == "dynamic":
        return WorldSpec(obstacles=8, dynamic=0.6, speed=(0.05, 0.25))
    if suite == "cluttered":
        return WorldSpec(obstacles=6 + (k * 5) % 9, radius=(0.3, 1.1),
                         robot_radius=(0.2, 0.3, 0.5)[k % 3])
    raise ValueError(f"unknown suite {suite!r}")


def random_world(spec: WorldSpec, seed: int, name: str | None = None,
                 max_draws: int = 100) -> dict[str, Any]:
    """Draw one solvable world: start and goal in opposite corners, obstacles between.

    Obstacles never touch the start or goal at t = 0 (they are redrawn), and moving
    ones are kept clear of the robot's start disc by a margin. A world the oracle finds
    no path through (obstacles at their t = 0 places, inflated by the robot radius and
    5 cm) is drawn again from the same generator, so the seed still fixes the world.

    Args:
        spec: the family.
        seed: the world's seed.
        name: scenario name (default ``world-<seed>``).
        max_draws: draws before giving up.

    Returns:
        A scenario document (a dict as ``tomllib`` would return).

    Raises:
        ValueError: no solvable world in ``max_draws`` draws.
    """
    # The world's own stream, independent of the planners' (which draw from their
    # seeds 0, 1, 2, ... too): a child of SeedSequence([WORLD_STREAM, seed]).
    rng = np.random.default_rng(np.random.SeedSequence([WORLD_STREAM, seed]))
    for _ in range(max_draws):
        world = _draw(spec, rng, seed, name)
        if oracle_length(world) is not None:
            return world
    raise ValueError(f"no solvable world in {max_draws} draws for {spec}")


def oracle_length(world: dict[str, Any], margin: float = 0.05) -> float | None:
    """Length of the exact shortest path of a world at t = 0, or None.

    Args:
        world: a scenario document.
        margin: added to every inflated radius.

    Returns:
        The length (m) among circles inflated by ``robot.radius + margin``.
    """
    obs = world.get("obstacles", [])
    centers = np.array([o["center"] for o in obs], dtype=float).reshape(-1, 2)
    radii = np.array([o["radius"] for o in obs], dtype=float) + world["robot"]["radius"] + margin
    sp = shortest_path(np.array(world["robot"]["start"]), np.array(world["robot"]["goal"]),
                       centers, radii)
    return None if sp is None else sp.length


def _draw(spec: WorldSpec, rng: np.random.Generator, seed: int, name: str | None
          ) -> dict[str, Any]:
    s = spec.size
    start = np.array([0.1 * s, 0.1 * s])
    goal = np.array([0.9 * s, 0.9 * s])
    if rng.uniform() < 0.5:  # also the other diagonal
        start, goal = np.array([0.1 * s, 0.9 * s]), np.array([0.9 * s, 0.1 * s])
    obstacles: list[dict[str, Any]] = []
    n_dynamic = int(round(spec.dynamic * spec.obstacles))
    attempts = 0
    while len(obstacles) < spec.obstacles and attempts < 1000:
        attempts += 1
        r = float(rng.uniform(*spec.radius))
        c = rng.uniform(0.15 * s, 0.85 * s, size=2)
        keep_out = spec.robot_radius + r + (0.5 if len(obstacles) < n_dynamic else 0.05)
        if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) <= keep_out:
            continue
        ob: dict[str, Any] = {"center": [round(float(c[0]), 4), round(float(c[1]), 4)],
                              "radius": round(r, 4)}
        if len(obstacles) < n_dynamic:
            speed = round(float(rng.uniform(*spec.speed)), 4)
            if len(obstacles) % 2 == 0:
                ob.update(motion="linear", speed=speed,
                          heading_deg=round(float(rng.uniform(0, 360)), 2))
            else:
                orbit_r = float(rng.uniform(0.5, 2.0))
                a = float(rng.uniform(0, 2 * math.pi))
                oc = c - orbit_r * np.array([math.cos(a), math.sin(a)])
                ob.update(motion="circular", speed=speed,
                          orbit_center=[round(float(oc[0]), 4), round(float(oc[1]), 4)],
                          clockwise=bool(rng.uniform() < 0.5))
        obstacles.append(ob)
    return {
        "name": name or f"world-{seed}",
        "description": f"random world, seed {seed}, {spec}",
        "robot": {"start": start.tolist(), "goal": goal.tolist(),
                  "radius": spec.robot_radius},
        "sim": {"time_limit": spec.time_limit},
        "arena": {"bounds": [0.0, 0.0, s, s]},
        "planner": {"seed": 0},
        "obstacles": obstacles,
    }


def world_scenario(world: dict[str, Any]) -> Scenario:
    """Validate a world document into a Scenario.

    Args:
        world: a document from :func:`random_world`.

    Returns:
        The scenario.
    """
    return parse_scenario(world, f"<{world['name']}>")


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def to_toml(world: dict[str, Any]) -> str:
    """Write a world document as a scenario file.

    Args:
        world: a scenario document (scalars, tables, and the ``obstacles`` array).

    Returns:
        TOML text that :func:`world.scenario.load_scenario` reads back to the same world.
    """
    lines = []
    for key, value in world.items():
        if not isinstance(value, dict | list) or (isinstance(value, list) and key != "obstacles"):
            lines.append(f"{key} = {_toml_value(value)}")
    for key, value in world.items():
        if isinstance(value, dict):
            lines.append(f"\n[{key}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in value.items())
    for ob in world.get("obstacles", []):
        lines.append("\n[[obstacles]]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in ob.items())
    return "\n".join(lines) + "\n"


def stress_world(seed: int) -> dict[str, Any]:
    """The stress suite's world of this seed: 4-10 obstacles, 50-100 % of them moving.

    The family itself is drawn from the seed (its own stream, not the world's), so each
    stress world differs in size and motion as well as in layout; obstacles move at
    0.05-0.3 m/s and the episode is given 60 s.

    Args:
        seed: the world's seed (the stress suite's planner seed too).

    Returns:
        A scenario document named ``world-<seed>``.
    """
    rng = np.random.default_rng(seed)
    spec = WorldSpec(obstacles=int(rng.integers(4, 11)), dynamic=float(rng.uniform(0.5, 1.0)),
                     speed=(0.05, 0.3), time_limit=60.0)
    return random_world(spec, seed)


#: The ablation's random static worlds take their seeds from here on.
ABLATION_OFFSET = 5000


def suite_world(suite: str, k: int) -> dict[str, Any]:
    """The k-th world of a random suite, as a scenario document.

    Args:
        suite: ``static``, ``dynamic``, ``cluttered`` (:func:`suite_spec`), ``stress``
            (:func:`stress_world`, seed k) or ``ablation`` (8 static obstacles, seed
            5000 + k).
        k: the world's index in the suite.

    Returns:
        The document, named ``<suite>-<k>`` (``world-<k>`` in the stress suite).

    Raises:
        ValueError: an unknown suite.
    """
    if suite == "stress":
        return stress_world(k)
    if suite == "ablation":
        return random_world(WorldSpec(obstacles=8), ABLATION_OFFSET + k, name=f"ablation-{k}")
    if suite not in SUITE_OFFSETS:
        raise ValueError(f"unknown suite {suite!r}")
    return random_world(suite_spec(suite, k), SUITE_OFFSETS[suite] + k, name=f"{suite}-{k}")
