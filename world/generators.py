"""Seeded random worlds in the scenario format (CONTRACT.md sections 1 and 9).

A world is a plain dict shaped like a parsed scenario file, so it can be written out as
TOML (:func:`to_toml`) or validated straight into a Scenario (:func:`world_scenario`).
The same seed gives the same world. The benchmark's suites (``bench/worlds.py``) and the
Gymnasium variants (``sim/gym_env.py``) draw their worlds here.

The crowd worlds (:func:`crowd_world`) are CrowdNav's two human generators (Chen, Liu,
Kreiss and Alahi, "Crowd-robot interaction: crowd-aware robot navigation with
attention-based deep reinforcement learning", ICRA 2019; the code
``vita-epfl/CrowdNav``, ``crowd_sim/envs/crowd_sim.py``,
``generate_circle_crossing_human`` and ``generate_square_crossing_human``) with
``motion = "pedestrian"`` obstacles in place of ORCA-driven humans.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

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


#: CrowdNav's two human generators.
CROWD_GENERATORS = ("circle", "square")


class CrowdSpec(NamedTuple):
    """A crowd world family: CrowdNav's setting, in this testbed's arena.

    Attributes:
        generator: ``"circle"`` (circle crossing) or ``"square"`` (square crossing).
        people: number of pedestrians.
        centre: the arena's centre (m); CrowdNav's origin.
        circle_radius: circle crossing's circle (m), CrowdNav's ``circle_radius = 4``.
        square_width: square crossing's square side (m), CrowdNav's ``square_width = 10``.
        arena: side of the square arena around the centre (m): its walls repel the walkers.
        person_radius: a pedestrian's radius (m), CrowdNav's humans' ``radius = 0.3``.
        speed: preferred walking speed (m/s), CrowdNav's humans' ``v_pref = 1``.
        mass: a pedestrian's mass (kg), the scenario key's default.
        spacing: no pedestrian starts nearer than this, centre to centre (m), to the
            robot's start or goal or another pedestrian's start (0.4 m surface to
            surface between two people; CrowdNav keeps 0.3 + 0.3 + its 0.2 m
            discomfort distance).
        robot_radius: r_MR (m), CrowdNav's robot ``radius = 0.3``.
        time_limit: seconds before timeout.
    """

    generator: str
    people: int
    centre: tuple[float, float] = (7.0, 7.0)
    circle_radius: float = 4.0
    square_width: float = 10.0
    arena: float = 14.0
    person_radius: float = 0.3
    speed: float = 1.0
    mass: float = 70.0
    spacing: float = 1.0
    robot_radius: float = 0.3
    time_limit: float = 60.0


def crowd_world(spec: CrowdSpec, seed: int, name: str | None = None,
                max_draws: int = 100_000) -> dict[str, Any]:
    """Draw one crowd world: the robot crosses a crowd of pedestrians walking to goals.

    The robot goes from ``centre - (0, circle_radius)`` to ``centre + (0,
    circle_radius)``, as CrowdNav's robot from (0, -4) to (0, 4). Each pedestrian is
    drawn as CrowdNav draws a human (``crowd_sim.py``), relative to the centre:

    - circle crossing: an angle a ~ U[0, 2 pi) and a noise (U - 1/2) * v_pref per axis,
      start s = R (cos a, sin a) + noise, goal -s (the point opposite through the
      centre);
    - square crossing: a side sign = -1 if U > 1/2 else 1, start (U * W/2 * sign,
      (U - 1/2) W), goal (U * W/2 * (-sign), (U - 1/2) W): start and goal uniform in
      the two opposite halves of the W x W square.

    A pedestrian's ``goals`` are its goal, then its start (cycled: it walks back and
    forth). A draw is refused (and drawn again, from the same generator) whose start
    lies within ``spacing`` of the robot's start or goal or of another pedestrian's
    start, or (square crossing, whose goals are drawn apart from the starts, as
    CrowdNav's) whose goal lies within ``spacing`` of the robot's start or goal or of
    another pedestrian's goal. The arena is the ``arena`` x ``arena`` box around the
    centre; ``[sim] world_seed`` is the seed. Coordinates are rounded to 0.1 mm before
    they are checked.

    Args:
        spec: the family.
        seed: the world's seed: the world's own stream is
            ``SeedSequence([WORLD_STREAM, seed])``, as :func:`random_world`'s.
        name: scenario name (default ``crowd-<seed>``).
        max_draws: pedestrian draws before giving up.

    Returns:
        A scenario document (a dict as ``tomllib`` would return).

    Raises:
        ValueError: an unknown generator, or fewer than ``spec.people`` pedestrians
            placed in ``max_draws`` draws.
    """
    if spec.generator not in CROWD_GENERATORS:
        raise ValueError(f"unknown crowd generator {spec.generator!r} "
                         f"(choose from {', '.join(CROWD_GENERATORS)})")
    rng = np.random.default_rng(np.random.SeedSequence([WORLD_STREAM, seed]))
    centre = np.array(spec.centre, dtype=float)
    robot = np.array([[0.0, -spec.circle_radius], [0.0, spec.circle_radius]]) + centre
    draw = _circle_crossing if spec.generator == "circle" else _square_crossing
    starts, goals = np.zeros((0, 2)), np.zeros((0, 2))
    for _ in range(max_draws):
        if len(starts) == spec.people:
            break
        start, goal = (np.round(centre + p, 4) for p in draw(spec, rng))
        # sequential rejection, as CrowdNav's: each draw is checked against those kept
        if _near(start, np.vstack([robot, starts]), spec.spacing) or (
                spec.generator == "square" and _near(goal, np.vstack([robot, goals]),
                                                     spec.spacing)):
            continue
        starts, goals = np.vstack([starts, start]), np.vstack([goals, goal])
    if len(starts) < spec.people:
        raise ValueError(f"placed {len(starts)} of {spec.people} pedestrians in "
                         f"{max_draws} draws for {spec}")
    half = spec.arena / 2
    box = np.concatenate([centre - half, centre + half])
    return {
        "name": name or f"crowd-{seed}",
        "description": f"crowd world, seed {seed}: {spec.generator} crossing, "
                       f"{spec.people} pedestrians (CrowdNav's generator)",
        "robot": {"start": robot[0].tolist(), "goal": robot[1].tolist(),
                  "radius": spec.robot_radius},
        "sim": {"time_limit": spec.time_limit, "world_seed": seed},
        "arena": {"bounds": box.tolist()},
        "planner": {"seed": 0},
        "obstacles": [{"center": s.tolist(), "radius": spec.person_radius,
                       "motion": "pedestrian", "speed": spec.speed,
                       "goals": [g.tolist(), s.tolist()], "mass": spec.mass}
                      for s, g in zip(starts, goals, strict=True)],
    }


def _near(point: np.ndarray, others: np.ndarray, spacing: float) -> bool:
    """Whether a point lies within ``spacing`` of any of ``others`` ((N, 2))."""
    return bool(len(others)) and bool(np.hypot(*(others - point).T).min() < spacing)


def _circle_crossing(spec: CrowdSpec, rng: np.random.Generator
                     ) -> tuple[np.ndarray, np.ndarray]:
    """One circle-crossing human's start and goal, relative to the centre.

    CrowdNav's ``generate_circle_crossing_human``: on the circle plus noise, and opposite.
    """
    angle = rng.random() * np.pi * 2
    noise = (rng.random(2) - 0.5) * spec.speed  # px_noise, py_noise = (U - 0.5) * v_pref
    start = spec.circle_radius * np.array([np.cos(angle), np.sin(angle)]) + noise
    return start, -start


def _square_crossing(spec: CrowdSpec, rng: np.random.Generator
                     ) -> tuple[np.ndarray, np.ndarray]:
    """One square-crossing human's start and goal, relative to the centre.

    CrowdNav's ``generate_square_crossing_human``: in opposite halves of the square.
    """
    sign = -1.0 if rng.random() > 0.5 else 1.0
    w = spec.square_width
    u = rng.random(4)
    start = np.array([u[0] * w * 0.5 * sign, (u[1] - 0.5) * w])
    goal = np.array([u[2] * w * 0.5 * -sign, (u[3] - 0.5) * w])
    return start, goal
