"""Navigators of the baselines: straight line + ODA, and the tangent-graph follower."""

from __future__ import annotations

import numpy as np

from planners.tangent_graph import shortest_path
from psomfb.local_search import Obstacles
from psomfb.navigator import (
    Command,
    Decision,
    Navigator,
    NavigatorConfig,
    Observation,
    WorldModel,
)
from psomfb.params import PlannerParams

__all__ = ["StraightLineNavigator", "tangent_graph_path"]


def tangent_graph_path(start: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
                       bounds: np.ndarray) -> np.ndarray | None:
    """Waypoints of the exact shortest path (arcs as 2-degree chords).

    Args:
        start: (2,) the robot's position.
        goal: (2,) the goal.
        obstacles: inflated obstacles.
        bounds: (4,) the arena (unused: the tangent graph is not boxed).

    Returns:
        (K, 2) the path's points from ``start`` to ``goal``, or None when there is none.
    """
    sp = shortest_path(start, goal, obstacles.centers, obstacles.radii)
    return None if sp is None else sp.points


class StraightLineNavigator(Navigator):
    """Head straight for the goal; the paper's ODA reacts to every sensed obstacle."""

    def __init__(self, params: PlannerParams, config: NavigatorConfig,
                 rng: np.random.Generator, world: WorldModel | None = None) -> None:
        """Create the navigator (ODA engages on static obstacles too)."""
        params = PlannerParams(**{**params.__dict__, "oda_static": True, "algorithm": "mfb"})
        super().__init__(params, config, rng, world)

    def _follow(self, obs: Observation, p: np.ndarray, goal: np.ndarray) -> Command:
        if self.waypoint is None:
            self.waypoint = goal.copy()
            self.planned_path.append(goal.copy())
        self.last = Decision("pso", goal, goal)
        return self._velocity_to(p, goal)


