"""The planner's side of the loop: the navigator a scenario asks for.

Both backends (MuJoCo, :mod:`sim.episode`, and the kinematic one, :mod:`sim.kinematic`)
build their navigator here, from the registry of :mod:`planners.registry`.
"""

from __future__ import annotations

import numpy as np

from planners.registry import make_navigator
from psomfb.navigator import Navigator, NavigatorConfig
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
        bounds=scenario.bounds,
    )
    nav = make_navigator(scenario.planner, config, rng, scenario.rays_per_sector)
    nav.reset(scenario.start)
    return nav
