"""The benchmark's world suites: which seeded world is the k-th of each suite.

The worlds themselves are drawn by :mod:`world.generators` (random static and moving
cylinders, CrowdNav's crowds); here each suite's family and seed offsets.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from world.generators import (
    CROWD_GENERATORS,
    CrowdSpec,
    WorldSpec,
    crowd_world,
    random_world,
)

#: The random suites and the offsets of their world seeds (no two suites share a world).
SUITE_OFFSETS = {"static": 0, "dynamic": 1000, "cluttered": 2000, "crowd": 3000}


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
            (:func:`stress_world`, seed k), ``ablation`` (8 static obstacles, seed
            5000 + k) or ``crowd`` (:func:`crowd_spec`, :func:`crowd_world`, seed
            3000 + k).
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
    if suite == "crowd":
        return crowd_world(crowd_spec(k), SUITE_OFFSETS["crowd"] + k, name=f"crowd-{k}")
    if suite not in SUITE_OFFSETS:
        raise ValueError(f"unknown suite {suite!r}")
    return random_world(suite_spec(suite, k), SUITE_OFFSETS[suite] + k, name=f"{suite}-{k}")


# ---------------------------------------------------------------- crowds (CrowdNav)

#: The crowd suite's head counts, in turn over every pair of worlds.
CROWD_COUNTS = (5, 10, 15, 20)


def crowd_spec(k: int) -> CrowdSpec:
    """The family of the crowd suite's k-th world: the generators and counts in turn.

    World k uses generator ``CROWD_GENERATORS[k % 2]`` and ``CROWD_COUNTS[(k // 2) % 4]``
    pedestrians: worlds 0-7 are circle 5, square 5, circle 10, square 10, ..., square
    20, each pair once, and so on again.

    Args:
        k: the world's index in the suite (>= 0).

    Returns:
        The family.
    """
    return CrowdSpec(CROWD_GENERATORS[k % 2], CROWD_COUNTS[(k // 2) % len(CROWD_COUNTS)])
