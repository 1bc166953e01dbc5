"""The planner's side of the loop: the navigator a scenario asks for, and what it sees.

Both backends (MuJoCo, :mod:`sim.episode`, and the kinematic one, :mod:`sim.kinematic`)
build their navigator here, from the registry of :mod:`planners.registry`, and turn
their observation into the robot's :class:`~psomfb.navigator.Observation` here (the
MuJoCo task also builds it straight from its readings, for the unrecorded loop:
``NavigationTask.robot_observation``, the same values). The
true obstacles cross to a planner only through :func:`hand_truth`, and only to oracles.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planners.registry import is_oracle, make_navigator
from psomfb.navigator import Navigator, NavigatorConfig, Observation, ObstacleMap
from world.scenario import Scenario


def navigator_for(scenario: Scenario, rng: np.random.Generator) -> Navigator:
    """Build the navigator a scenario asks for (the paper's, or a baseline).

    Args:
        scenario: the scenario (planner parameters, robot, sensing, arena).
        rng: the navigator's random generator.

    Returns:
        A reset navigator at the scenario's start.
    """
    config = NavigatorConfig(
        robot_radius=scenario.robot_radius,
        sensing_range=scenario.sensing_range,
        max_speed=scenario.max_speed,
        goal_tolerance=scenario.goal_tolerance,
        control_period=scenario.control_period,
        bounds=scenario.known_bounds(),
        max_accel=scenario.realism.max_accel,
        lag=scenario.realism.lag,
        latency=scenario.realism.planner_latency,
    )
    nav = make_navigator(scenario.planner, config, rng, scenario.rays_per_sector,
                         scenario.perception, scenario.max_range,
                         scenario.realism.noise_std, scenario.realism.sensing_latency)
    nav.reset(scenario.start)
    return nav


def robot_observation(obs: dict[str, Any]) -> Observation:
    """The robot's observation from a backend's observation dict.

    Args:
        obs: the dm_env observation (or the kinematic backend's dict of the same keys).

    Returns:
        What the robot has: its own state and clock, the goal, the prior map, the
        sensor readings.
    """
    return Observation(
        time=float(obs["time"]),
        position=np.asarray(obs["position"], dtype=float),
        goal=np.asarray(obs["goal"], dtype=float),
        prior_centers=np.asarray(obs["prior_centers"], dtype=float).reshape(-1, 2),
        prior_radii=np.asarray(obs["prior_radii"], dtype=float),
        prior_moving=np.asarray(obs["prior_moving"], dtype=bool),
        sector_occupied=np.asarray(obs["sector_occupied"], dtype=bool),
        sector_ranges=np.asarray(obs["sector_ranges"], dtype=float),
        ray_ranges=np.asarray(obs["ray_ranges"], dtype=float),
        velocity=np.asarray(obs["velocity"], dtype=float),
    )


def hand_truth(navigator: Navigator, scenario: Scenario, centers: np.ndarray) -> None:
    """The truth channel: give an oracle planner the true obstacles (others get nothing).

    The clairvoyant planner (a world model with ``observe_future``) is also handed every
    obstacle's future: ``scenario.motion.track``, which obstacles react (pedestrians),
    the time limit and the arena's walls (None without ``[arena]``).

    Args:
        navigator: the episode's navigator.
        scenario: the world (radii, which obstacles move).
        centers: (M, 2) the obstacles' true centres now.
    """
    if is_oracle(scenario.planner.algorithm):
        observe_future = getattr(navigator.world, "observe_future", None)
        if observe_future is not None:  # the clairvoyant planner: the laws, not pedestrians
            observe_future(scenario.motion.track, scenario.motion.radii,
                           scenario.motion.moving, scenario.motion.pedestrian,
                           scenario.time_limit,
                           scenario.bounds if scenario.arena_given else None)
        navigator.world.observe_truth(ObstacleMap.given(centers, scenario.motion.radii,
                                                        scenario.motion.moving))
