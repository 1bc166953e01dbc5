"""Following a whole path from a global planner (pso-mfb-global and the baselines)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from psomfb.local_search import Obstacles, Repairer
from psomfb.navigator import Command, Decision, Navigator, NavigatorConfig, Observation
from psomfb.params import PlannerParams

#: Extra clearance (m) global planners keep from the inflated circles, for tracking.
PATH_MARGIN = 0.03

PathPlanner = Callable[[np.ndarray, np.ndarray, Obstacles, np.ndarray], np.ndarray | None]


class PathNavigator(Navigator):
    """Follow a whole path from a global planner; re-plan when it becomes blocked."""

    def __init__(self, params: PlannerParams, config: NavigatorConfig,
                 rng: np.random.Generator, planner: PathPlanner) -> None:
        """Create the navigator.

        Args:
            params: planner parameters (margin, ODA settings).
            config: robot and arena.
            rng: random generator (used by sampling planners).
            planner: ``(start, goal, obstacles, bounds) -> (K, 2) path or None``.
        """
        super().__init__(params, config, rng)
        self.path_planner = planner
        self.path: list[np.ndarray] = []

    def reset(self, start: np.ndarray) -> None:
        """Forget the path."""
        super().reset(start)
        self.path = []

    def _follow(self, obs: Observation, p: np.ndarray, goal: np.ndarray) -> Command:
        base = self._planning_obstacles(obs)
        # Plan PATH_MARGIN wider than the map; call the path blocked only when the
        # map itself (not the margin band the robot follows) cuts its next leg.
        wide = Obstacles(base.centers, base.radii + PATH_MARGIN)
        dist = np.linalg.norm(wide.centers - p, axis=1)
        obstacles = Obstacles(wide.centers, np.where(dist <= wide.radii,
                                                     np.maximum(dist - 1e-6, 0.0), wide.radii))
        while len(self.path) > 1 and np.linalg.norm(self.path[0] - p) <= self.config.goal_tolerance:
            self.path.pop(0)
        blocked = bool(self.path) and not Repairer(p, base, 0.05, 0.6, 1).clear(
            np.array(self.path[:1]))[0]
        elapsed = 0.0
        if not self.path or blocked:
            t0 = time.perf_counter()
            path = self.path_planner(p, goal, obstacles, self.config.bounds)
            elapsed = time.perf_counter() - t0
            self.planning_time += elapsed
            self.plan_times.append(elapsed)
            self.plans += 1
            if path is None:
                self.failed_plans += 1
                self.path = []
                self.last = Decision("hold", None, None, planning_time=elapsed)
                return Command(0.0, 0.0)
            self.failed_plans = 0
            self.path = [np.asarray(q, dtype=float) for q in path[1:]] or [goal.copy()]
            self.planned_path.extend(q.copy() for q in self.path)
        target = self.path[0]
        self.waypoint = target
        self.last = Decision("pso", target, target, planning_time=elapsed)
        return self._velocity_to(p, target)
