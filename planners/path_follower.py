"""Following a whole path from a global planner (pso-mfb-global and the baselines)."""

from __future__ import annotations

import time

import numpy as np

from perception.tracking import ObstacleTracker
from planners.global_path import PathPlanner
from psomfb.local_search import Obstacles, Repairer
from psomfb.navigator import (
    Command,
    Decision,
    Navigator,
    NavigatorConfig,
    Observation,
    WorldModel,
)
from psomfb.oda import gap_angles
from psomfb.params import PlannerParams

#: Extra clearance (m) global planners keep from the inflated circles, for tracking.
PATH_MARGIN = 0.03



class PathNavigator(Navigator):
    """Follow a whole path from a global planner; re-plan when it becomes blocked."""

    def __init__(self, params: PlannerParams, config: NavigatorConfig,
                 rng: np.random.Generator, planner: PathPlanner,
                 world: WorldModel | None = None) -> None:
        """Create the navigator.

        Args:
            params: planner parameters (margin, ODA settings).
            config: robot and arena.
            rng: random generator (used by sampling planners).
            planner: ``(start, goal, obstacles, bounds) -> (K, 2) path or None``.
            world: the world model (default: the prior map as given).
        """
        super().__init__(params, config, rng, world)
        self.path_planner = planner
        self.path: list[np.ndarray] = []

    def reset(self, start: np.ndarray) -> None:
        """Forget the path."""
        super().reset(start)
        self.path = []

    def _note_progress(self, obs: Observation) -> None:
        """No stall memory: a global planner does not fall into the greedy's pockets."""

    def _follow(self, obs: Observation, p: np.ndarray, goal: np.ndarray) -> Command:
        base = self._planning_obstacles(obs)
        # Plan PATH_MARGIN wider than the map; call the path blocked only when the
        # map itself (not the margin band the robot follows) cuts its next leg.
        wide = Obstacles(base.centers, base.radii + PATH_MARGIN)
        dist = np.linalg.norm(wide.centers - p, axis=1)
        obstacles = Obstacles(wide.centers, np.where(dist <= wide.radii,
                                                     np.maximum(dist - 1e-6, 0.0), wide.radii))
        while self.path and np.linalg.norm(self.path[0] - p) <= self.config.goal_tolerance:
            self.path.pop(0)  # reached; an emptied path (a partial one) is re-planned
        blocked = bool(self.path) and not Repairer(p, base, 0.05, 0.6, 1).clear(
            np.array(self.path[:1]))[0]
        elapsed = 0.0
        # A path blocked by a mover is re-planned at most every half replan_period:
        # in between the robot keeps to it and ODA keeps it clear.
        due = obs.time - self._planned_at >= 0.5 * self.params.replan_period - 1e-9
        if not self.path or (blocked and due):
            self._planned_at = obs.time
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


class MotionAwareNavigator(PathNavigator):
    """A path follower whose ODA looks ahead: sensed obstacles move as they have moved.

    The obstacles' velocities come from the rangefinders alone (:mod:`perception.tracking`).
    When ODA engages, a free gap counts only if the straight move to its position, at
    full speed, keeps ``r_MR + oda_margin`` from every tracked obstacle extrapolated
    along its velocity for the move's duration; if none does, the bearing (of the twelve)
    with the most predicted clearance is taken.
    """

    def __init__(self, params: PlannerParams, config: NavigatorConfig,
                 rng: np.random.Generator, planner: PathPlanner, rays_per_sector: int = 9,
                 horizon_steps: int = 8, world: WorldModel | None = None) -> None:
        """Create the navigator (see :class:`PathNavigator`).

        Args:
            params: planner parameters.
            config: robot and arena.
            rng: random generator.
            planner: the global path planner.
            rays_per_sector: the rangefinder fan's N (for the tracker).
            horizon_steps: samples along each candidate move.
            world: the world model (default: the prior map as given).
        """
        super().__init__(params, config, rng, planner, world)
        self.tracker = ObstacleTracker(rays_per_sector,
                                       config.robot_radius + config.sensing_range)
        self.horizon_steps = horizon_steps

    def reset(self, start: np.ndarray) -> None:
        """Forget the path and the tracks."""
        super().reset(start)
        self.tracker.tracks = []

    def act(self, obs: Observation) -> Command:
        """Update the tracks from the rays, then decide as a path follower."""
        if obs.ray_ranges is not None:
            self.tracker.update(obs.time, obs.position, obs.ray_ranges)
        return super().act(obs)

    def _avoid(self, obs: Observation):
        avoidance = super()._avoid(obs)
        tracks = [t for t in self.tracker.tracks if t.times and t.times[-1] >= obs.time - 1e-9]
        if not tracks:
            return avoidance
        p = np.asarray(obs.position, dtype=float)
        centres = np.array([t.centres[-1] for t in tracks])
        radii = np.array([t.radius for t in tracks])
        vel = np.array([t.velocity(self.tracker.window) for t in tracks])
        need = radii + self.config.robot_radius + self.params.oda_margin
        psi = gap_angles()
        ends = p + avoidance.step * np.stack([np.cos(psi), np.sin(psi)], axis=1)  # (12, 2)
        duration = avoidance.step / self.config.max_speed
        frac = np.linspace(0.0, 1.0, self.horizon_steps)
        robot = p + frac[None, :, None] * (ends - p)[:, None, :]  # (12, K, 2)
        future = centres[None, :, :] + (frac * duration)[:, None, None] * vel[None, :, :]
        gap = np.linalg.norm(robot[:, :, None, :] - future[None], axis=-1) - need  # (12,K,T)
        clearance = gap.min(axis=(1, 2))  # (12,)
        # The goal itself, when nearer than the step and clear along the way, beats any gap.
        to_goal = np.asarray(obs.goal, dtype=float) - p
        if np.linalg.norm(to_goal) <= avoidance.step:
            steps = p + frac[:, None] * to_goal
            t_goal = np.linalg.norm(to_goal) / self.config.max_speed
            ahead = centres[None] + (frac * t_goal)[:, None, None] * vel[None]
            if (np.linalg.norm(steps[:, None, :] - ahead, axis=-1) - need).min() >= 0.0:
                avoidance.chosen = None
                avoidance.target = np.asarray(obs.goal, dtype=float).copy()
                return avoidance
        free = avoidance.free_gaps - 1
        safe = free[clearance[free] >= 0.0]
        if len(safe):
            k = int(safe[np.argmin(np.linalg.norm(ends[safe] - obs.goal, axis=1))])
        else:
            k = int(np.argmax(clearance))
        avoidance.chosen = k + 1
        avoidance.target = ends[k].copy()
        return avoidance
