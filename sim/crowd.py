"""The pedestrians of a scene: the social force as a force on their MuJoCo bodies.

Each pedestrian (``motion = "pedestrian"``) is a body on two slide joints with its own
mass (:mod:`sim.scene`). Before every physics step the social-force model of
:mod:`world.social_force` (Helbing and Molnar 1995) gives each one its acceleration from
where everything IS now (the robot's true position and velocity, the other pedestrians,
the static obstacles, the arena's walls); ``mass * acceleration`` is applied as the
body's force (``qfrc_applied``), and MuJoCo integrates it together with every contact:
the robot can push a pedestrian and be pushed by one. After the step, a pedestrian
within the goal radius of its current goal turns to the next (cycled).
"""

from __future__ import annotations

import numpy as np

from sim.physics import NavigationPhysics
from world.scenario import Scenario
from world.social_force import (
    Crowd,
    SocialForceParams,
    Surroundings,
    current_targets,
    next_targets,
    social_acceleration,
)


class CrowdDriver:
    """The pedestrians of one episode: their goals, their forces, their progress.

    Attributes:
        which: (P,) the pedestrians' obstacle indices.
        goal_index: (P,) each one's current goal (an index into its ``goals``).
    """

    def __init__(self, scenario: Scenario, params: SocialForceParams | None = None) -> None:
        """The pedestrians of a scenario, at their starts.

        Args:
            scenario: the world (its ``pedestrian`` obstacles, static obstacles, arena).
            params: the social-force model's parameters (default: the documented ones).
        """
        motion = scenario.motion
        self.params = SocialForceParams() if params is None else params
        self.which = np.flatnonzero(motion.pedestrian)
        people = [scenario.obstacles[i] for i in self.which]
        self._mass = np.array([o.mass for o in people], dtype=float).reshape(-1, 1)
        self._goals = [np.array(o.goals, dtype=float).reshape(-1, 2) for o in people]
        self._radii = motion.radii[self.which].copy()
        self._speeds = np.array([o.speed for o in people], dtype=float)
        fixed = ~motion.moving
        self._static_centres = motion.center0[fixed].copy()
        self._static_radii = motion.radii[fixed].copy()
        self._bounds = np.asarray(scenario.bounds, dtype=float).copy()
        self._robot_radius = float(scenario.robot_radius)
        self._timestep = float(scenario.timestep)  # the step MuJoCo integrates the force over
        self.goal_index = np.zeros(len(people), dtype=int)

    def start(self, physics: NavigationPhysics, centres: np.ndarray) -> None:
        """Put the pedestrians at their starts, at rest, each heading for its first goal.

        Args:
            physics: the episode's physics.
            centres: (M, 2) every obstacle's centre at t = 0.
        """
        self.goal_index[:] = 0
        self._slots = physics.obstacle_slots(self.which)
        physics.place_obstacles(self._slots, centres[self.which],
                                np.zeros((len(self.which), 2)))

    def push(self, physics: NavigationPhysics) -> None:
        """Set each pedestrian's social force for the coming step (N, on its joints).

        Args:
            physics: the physics, its position stage run for the state now.
        """
        everyone = physics.obstacle_positions()
        moving = physics.obstacle_velocities()
        crowd = Crowd(positions=everyone[self.which], velocities=moving[self.which],
                      radii=self._radii, speeds=self._speeds,
                      targets=current_targets(self.goal_index, self._goals))
        around = Surroundings(robot_position=physics.robot_position(),
                              robot_velocity=physics.robot_velocity(),
                              robot_radius=self._robot_radius,
                              static_centres=self._static_centres,
                              static_radii=self._static_radii, bounds=self._bounds)
        physics.push_obstacles(self._slots,
                               self._mass * social_acceleration(crowd, around, self.params,
                                                                dt=self._timestep))

    def advance_goals(self, physics: NavigationPhysics) -> None:
        """After a step: a pedestrian at its goal turns to its next one (cycled).

        Args:
            physics: the physics after the step.
        """
        positions = physics.obstacle_positions()[self.which]
        self.goal_index = next_targets(positions, self.goal_index, self._goals,
                                       self.params.goal_radius)
