"""A planner of your own, plugged in by name: ``--planner examples.straight_line:StraightLine``.

The worked example of docs/custom_planner.md. :class:`StraightLine` heads for the goal
and, when its rangefinders see an obstacle close ahead, steps sideways round it, to the
left or the right as the episode's generator draws (a new draw for each obstacle met).
It reads nothing but the :class:`~psomfb.navigator.Observation` it is given, and
:func:`half_speed` is the same planner built by a factory, at half the speed cap.

This module is not part of the testbed's packages: the testbed imports it by name
(``importlib.import_module("examples.straight_line")``), from the folder a command runs
in, from ``PYTHONPATH`` or from an installed package.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from psomfb.navigator import (
    Command,
    Decision,
    Navigator,
    NavigatorConfig,
    Observation,
    WorldModel,
)
from psomfb.params import PlannerParams

#: An obstacle sensed nearer than this (m, surface from the robot's centre) in the
#: goal's sector or either neighbour is "close ahead".
TURN_DISTANCE = 0.9
#: ... and nearer than this two sectors off (30 to 90 degrees from the heading).
SIDE_DISTANCE = 0.55
#: The twelve sensing sectors are 30 degrees wide, fixed in the world frame; sector k
#: covers bearings [30 k, 30 (k + 1)) degrees (psomfb/sectors.py).
SECTOR_WIDTH = 2.0 * math.pi / 12


class StraightLine(Navigator):
    """Straight for the goal; sidestep (left or right, drawn) what the rays see close ahead."""

    def __init__(self, params: PlannerParams, config: NavigatorConfig,
                 rng: np.random.Generator, world: WorldModel | None = None) -> None:
        """Create the planner: the testbed calls ``StraightLine(params, config, rng, world)``.

        Args:
            params: the scenario's ``[planner]`` parameters (unused here).
            config: the robot's radius, speed cap, control period, arena.
            rng: the only source of randomness (seeded by ``--seed``).
            world: the perception mode's world model (the prior map, or the belief
                built from the rays); this planner reads the rays itself instead.
        """
        super().__init__(params, config, rng, world)
        self.side = 0.0  # +1: stepping round to the left, -1: to the right, 0: not

    def reset(self, start: np.ndarray) -> None:
        """Start a new episode at ``start`` (the inherited counters are cleared too).

        Args:
            start: (2,) the robot's start.
        """
        super().reset(start)
        self.side = 0.0

    def act(self, obs: Observation) -> Command:
        """One control tick: the observation in, a planar velocity (m/s) out.

        Args:
            obs: what the robot has now (its position, the goal, the rays' sectors).

        Returns:
            The velocity command; ``self.last`` says why (the recording shows it).
        """
        self.map = self.world.update(obs)  # kept current for the recording; not used
        p = np.asarray(obs.position, dtype=float)
        goal = np.asarray(obs.goal, dtype=float)
        if self.waypoint is None:  # the planned path: the goal, once
            self.waypoint = goal.copy()
            self.planned_path.append(goal.copy())
        to_goal = goal - p
        distance = float(np.hypot(*to_goal))
        if distance <= self.config.goal_tolerance:
            self.last = Decision("goal", None, self.waypoint)
            return Command(0.0, 0.0)
        heading = math.atan2(to_goal[1], to_goal[0])
        ranges = np.asarray(obs.sector_ranges, dtype=float)
        if self._clear(ranges, heading):
            self.side, mode = 0.0, "pso"
        else:  # blocked ahead: turn, 30 degrees at a time, to the first clear heading
            if self.side == 0.0:  # a new obstacle ahead: pick a side, from the given rng
                self.side = 1.0 if self.rng.random() < 0.5 else -1.0
            turns = [self.side * j * SECTOR_WIDTH for j in range(1, 7)]
            turns += [-t for t in turns]  # that side boxed in: the other one
            clear = [t for t in turns if self._clear(ranges, heading + t)]
            if not clear:
                self.last = Decision("hold", None, self.waypoint)
                return Command(0.0, 0.0)
            heading += clear[0]
            mode = "oda"
        speed = min(self.config.max_speed, distance / self.config.control_period)
        v = speed * np.array([math.cos(heading), math.sin(heading)])
        target = p + v * self.config.control_period
        self.last = Decision(mode, target, self.waypoint)
        return Command(float(v[0]), float(v[1]))


    @staticmethod
    def _clear(ranges: np.ndarray, heading: float) -> bool:
        """Whether nothing is sensed close in the sector of ``heading`` (or beside it).

        Args:
            ranges: (12,) the observation's ``sector_ranges`` (``inf``: nothing sensed).
            heading: a world-frame direction (rad).

        Returns:
            True if the robot may drive that way.
        """
        k = int((heading % (2.0 * math.pi)) // SECTOR_WIDTH) % 12
        near = ranges[[(k - 1) % 12, k, (k + 1) % 12]].min()
        beside = ranges[[(k - 2) % 12, (k + 2) % 12]].min()  # 30 to 90 degrees off
        return bool(near >= TURN_DISTANCE and beside >= SIDE_DISTANCE)


def half_speed(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
            world: WorldModel) -> Navigator:
    """A factory: :class:`StraightLine` at half the robot's speed cap (``module:half_speed``).

    Args:
        params: the scenario's ``[planner]`` parameters.
        config: the robot's settings (its ``max_speed`` halved here).
        rng: the episode's generator.
        world: the perception mode's world model.

    Returns:
        The navigator.
    """
    slow = dataclasses.replace(config, max_speed=config.max_speed / 2.0)
    return StraightLine(params, slow, rng, world)
