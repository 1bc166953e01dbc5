"""What a world asks, before any planner runs in it: the clairvoyant bound and difficulty.

A sweep computes these once a world (not once an episode) and puts them in every row of
that world (docs/benchmarks.md lists the fields; docs/difficulty.md and
docs/clairvoyant.md define them):

- ``solvable``, ``clairvoyant_time``, ``clairvoyant_certified``: the clairvoyant
  planner's answer (:func:`planners.clairvoyant.plan`): where it finds no way, none
  exists at the path planners' clearance (on its roadmap); where it does, no planner
  keeping that clearance arrives more than 1 % earlier. In a world with pedestrians
  there is no such bound (they react to the robot; their future is no function of
  time): the three fields are None there.
- ``static_time``: the exact shortest path among the obstacles that never move, over
  ``max_speed``, less the goal tolerance: a time nobody beats.
- BARN's metrics (Perille et al. 2020, :mod:`bench.difficulty`), of the world at t = 0.
- For moving worlds: ``clairvoyant_slack``, the time the movers cost even a robot that
  knows their future (``clairvoyant_time - static_time``), and ``crossing_density``, the
  movers' crossings of the static optimal path per metre of it (:func:`crossings`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bench.difficulty import difficulty
from planners.clairvoyant import CLEARANCE, FutureWorld, plan, static_lower_bound
from planners.tangent_graph import shortest_path
from world.scenario import Scenario

#: The fields a world's facts give every row of it, in order (docs/benchmarks.md).
FACT_FIELDS = ("solvable", "clairvoyant_time", "clairvoyant_certified", "static_time",
               "clairvoyant_slack", "crossing_density", "pedestrians", "closest_obstacle",
               "average_visibility", "dispersion", "characteristic_dimension", "tortuosity")
#: The BARN metrics among them (:class:`bench.difficulty.Difficulty`'s fields).
BARN_FIELDS = ("closest_obstacle", "average_visibility", "dispersion",
               "characteristic_dimension", "tortuosity")
#: The movers' places are sampled this often for :func:`crossings` (s).
CROSSING_DT = 0.05


def future_world(scenario: Scenario) -> FutureWorld:
    """The clairvoyant planner's view of a scenario: every obstacle's future.

    Args:
        scenario: the world.

    Returns:
        Its start, goal, motion laws, radii, pedestrians, walls ([arena] bounds, or
        none), max speed, r_MR, goal tolerance and time limit.
    """
    return FutureWorld(scenario.start, scenario.goal, scenario.motion.track,
                       scenario.motion.radii, scenario.motion.pedestrian,
                       scenario.bounds if scenario.arena_given else None,
                       scenario.max_speed, scenario.robot_radius, scenario.goal_tolerance,
                       scenario.time_limit)


def crossings(scenario: Scenario, dt: float = CROSSING_DT) -> tuple[int, float] | None:
    """How often the movers come onto the path a robot would take were they not there.

    The path is the exact shortest path among the obstacles that never move, inflated
    as the path planners inflate them (r + r_MR + :data:`CLEARANCE`, 5 cm);
    the window is the time a robot at ``max_speed`` takes along it. A crossing is a
    mover's disc, inflated the same way, coming onto the path: a sample (every ``dt``
    from 0 to the window's end) at which it covers a point of the path after one at
    which it covered none (a mover on the path at t = 0 counts once). Pedestrians are
    left out (their future is no function of time).

    Args:
        scenario: the world.
        dt: the sampling step (s).

    Returns:
        ``(crossings, path length in m)``, or None where the static obstacles leave no
        path.
    """
    motion = scenario.motion
    inflated = motion.radii + scenario.robot_radius + CLEARANCE
    still = ~motion.moving
    sp = shortest_path(scenario.start, scenario.goal, motion.center0[still], inflated[still])
    if sp is None:
        return None
    movers = np.flatnonzero(motion.moving & ~motion.pedestrian)
    if not len(movers) or sp.length == 0.0:
        return 0, float(sp.length)
    times = np.arange(0.0, sp.length / scenario.max_speed + dt, dt)
    centres = motion.track(times)[:, movers]  # (T, K, 2)
    a, b = sp.points[:-1], sp.points[1:]  # the path's segments (S, 2)
    d = b - a
    # distance from every centre to every segment, the nearest kept: (T, K)
    f = centres[:, :, None, :] - a[None, None]  # (T, K, S, 2)
    s = np.clip((f * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-300), 0.0, 1.0)
    gap = np.linalg.norm(f - s[..., None] * d, axis=-1).min(axis=2)
    on = gap <= inflated[movers][None]
    entries = int(on[0].sum() + (on[1:] & ~on[:-1]).sum())
    return entries, float(sp.length)


def crossing_density(scenario: Scenario) -> float | None:
    """The movers' crossings of the static optimal path per metre of it (:func:`crossings`).

    Args:
        scenario: the world.

    Returns:
        Crossings per metre (0 where nothing moves or the path has no length), or None
        where the static obstacles leave no path.
    """
    found = crossings(scenario)
    if found is None:
        return None
    return found[0] / found[1] if found[1] > 0 else 0.0


def solvable(scenario: Scenario) -> bool | None:
    """Whether the clairvoyant planner finds a way (None with pedestrians: no bound).

    Args:
        scenario: the world.

    Returns:
        True or False; None in a world with pedestrians.
    """
    if scenario.motion.pedestrian.any():
        return None
    return plan(future_world(scenario)) is not None


def world_facts(scenario: Scenario) -> dict[str, Any]:
    """The facts of one world (:data:`FACT_FIELDS`).

    Args:
        scenario: the world (its realism does not matter: no fact depends on it).

    Returns:
        ``{field: value}``; None where a fact does not apply (the clairvoyant bound with
        pedestrians, the movers' figures in a world without movers), NaN/inf as
        :class:`bench.difficulty.Difficulty` gives them where no path exists.
    """
    motion = scenario.motion
    world = future_world(scenario)
    out: dict[str, Any] = dict.fromkeys(FACT_FIELDS)
    out["pedestrians"] = int(motion.pedestrian.sum())
    out["static_time"] = static_lower_bound(world, np.asarray(scenario.start, float))
    if not motion.pedestrian.any():
        path = plan(world)
        out["solvable"] = path is not None
        if path is not None:
            out["clairvoyant_time"] = float(path.arrival)
            out["clairvoyant_certified"] = bool(path.certified)
    moving = bool((motion.moving & ~motion.pedestrian).any())
    if moving:
        if out["clairvoyant_time"] is not None and out["static_time"] is not None:
            out["clairvoyant_slack"] = max(out["clairvoyant_time"] - out["static_time"], 0.0)
        out["crossing_density"] = crossing_density(scenario)
    barn = difficulty(scenario, clearance=CLEARANCE)
    out.update({k: float(getattr(barn, k)) for k in BARN_FIELDS})
    return out


def time_ratio(row: dict[str, Any]) -> float | None:
    """A successful episode's arrival over its world's clairvoyant arrival.

    Args:
        row: a results row with its world's facts.

    Returns:
        ``sim_time / clairvoyant_time`` for a ``goal`` with a clairvoyant time, else None.
    """
    best = row.get("clairvoyant_time")
    if row.get("outcome") != "goal" or not best or not math.isfinite(best):
        return None
    return float(row["sim_time"]) / float(best)
