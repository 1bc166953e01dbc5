"""Following a whole path from a global planner (pso-mfb-global and the baselines)."""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from planners.drive_shield import Drive, shield
from planners.global_path import (
    HORIZON,
    SAMPLE_SPACING,
    GlobalPlanner,
    Movers,
    PathPlanner,
    mover_clearance_kernel,
)
from psomfb.local_search import Obstacles, clear_from, clear_from_centres
from psomfb.navigator import (
    Command,
    Decision,
    GivenMap,
    Navigator,
    NavigatorConfig,
    Observation,
    WorldModel,
)
from psomfb.oda import gap_directions
from psomfb.params import PlannerParams

#: Extra clearance (m) global planners keep from the inflated circles, for tracking.
PATH_MARGIN = 0.03
#: Part of ODA's step judged when no full step is clear (the robot re-decides each tick).
NEAR_PART = 0.35
#: A mover whose closest approach comes within this many seconds engages ODA.
TTC_HORIZON = 1.5
#: Seconds without 5 cm of progress toward the goal (waits included) after which the
#: routes give way to the paper's navigator for ``LOCAL_FOR`` seconds.
STALL_AFTER = 6.0
#: Seconds the paper's navigator (Algorithm 3: PSO-MFB steps and ODA) drives out of a
#: stall before the routes are planned afresh.
LOCAL_FOR = 4.0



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
        """Forget the path.

        Args:
            start: (2,) the start point, the planned path's first point.
        """
        super().reset(start)
        self.path = []

    def _note_progress(self, obs: Observation) -> None:
        """No stall memory: a global planner does not fall into the greedy's pockets."""

    def _adopt(self, points: np.ndarray | None, goal: np.ndarray, elapsed: float) -> bool:
        """Count a plan and its time; follow its points (False, and hold, if there are none).

        Args:
            points: (K, 2) the planned path from the robot, or None.
            goal: (2,) the goal (the path when the plan is only the robot's position).
            elapsed: wall seconds the plan took.

        Returns:
            Whether there is a path to follow.
        """
        self.planning_time += elapsed
        self.plan_times.append(elapsed)
        self.plans += 1
        if points is None:
            self.failed_plans += 1
            self.path = []
            self.last = Decision("hold", None, None, planning_time=elapsed)
            return False
        self.failed_plans = 0
        self.path = [np.asarray(q, dtype=float) for q in points[1:]] or [goal.copy()]
        self.planned_path.extend(q.copy() for q in self.path)
        return True

    def _follow(self, obs: Observation, p: np.ndarray, goal: np.ndarray) -> Command:
        base = self._planning_obstacles(obs)
        obstacles = _widen(base, p)
        while self.path and _reached(self.path[0], p, self.config.goal_tolerance):
            self.path.pop(0)  # reached; an emptied path (a partial one) is re-planned
        blocked = bool(self.path) and not clear_from(p, base, np.array(self.path[:1]))[0]
        elapsed = 0.0
        # A path blocked by a mover is re-planned at most every half replan_period:
        # in between the robot keeps to it and ODA keeps it clear.
        due = obs.time - self._planned_at >= 0.5 * self.params.replan_period - 1e-9
        if not self.path or (blocked and due):
            self._planned_at = obs.time
            t0 = time.perf_counter()
            path = self.path_planner(p, goal, obstacles, self.config.bounds)
            elapsed = time.perf_counter() - t0
            if not self._adopt(path, goal, elapsed):
                return Command(0.0, 0.0)
        target = self.path[0]
        self.waypoint = target
        self.last = Decision("pso", target, target, planning_time=elapsed)
        return self._velocity_to(p, target)


@numba.njit(cache=True)
def _closes_in(centers: np.ndarray, need: np.ndarray, moving: np.ndarray,
               velocities: np.ndarray, px: float, py: float, ox: float, oy: float,
               horizon: float) -> bool:
    """Whether a mover's closest approach comes nearer than ``need`` within ``horizon``.

    Each mover ``i`` keeps its velocity relative to the robot's (``velocities[i] - (ox,
    oy)``); its closest approach to the robot at ``(px, py)`` is at the time that
    minimises the distance, clipped to ``[0, horizon]`` s. Compiled: it is on the
    per-tick path.

    Args:
        centers: (M, 2) obstacle centres.
        need: (M,) the distance each must keep (inflated radius and half ODA's margin).
        moving: (M,) which obstacles move (the others are skipped).
        velocities: (M, 2) their velocities.
        px: the robot's x.
        py: the robot's y.
        ox: the robot's velocity x.
        oy: the robot's velocity y.
        horizon: the look-ahead (s).

    Returns:
        True if one comes nearer than its ``need``.
    """
    for i in range(len(need)):
        if not moving[i]:
            continue
        dx, dy = centers[i, 0] - px, centers[i, 1] - py
        wx, wy = velocities[i, 0] - ox, velocities[i, 1] - oy
        ww = wx * wx + wy * wy
        t = min(max(-(dx * wx + dy * wy) / max(ww, 1e-12), 0.0), horizon)
        gx, gy = dx + t * wx, dy + t * wy
        if math.sqrt(gx * gx + gy * gy) - need[i] < 0.0:
            return True
    return False


def _reached(point: np.ndarray, p: np.ndarray, tolerance: float) -> bool:
    """The robot at ``p`` is within ``tolerance`` of ``point``."""
    return math.hypot(point[0] - p[0], point[1] - p[1]) <= tolerance


def _widen(base: Obstacles, p: np.ndarray) -> Obstacles:
    """Circles PATH_MARGIN wider, shrunk to just below the robot's distance where it is in one.

    Paths are planned PATH_MARGIN wider than the map; a path is called blocked only when
    the map itself (not the margin band the robot follows) cuts its next leg.
    """
    centers = np.ascontiguousarray(base.centers, dtype=float).reshape(-1, 2)
    return Obstacles(base.centers, _widened_radii(
        float(p[0]), float(p[1]), centers, np.ascontiguousarray(base.radii, dtype=float)))


@numba.njit(cache=True)
def _widened_radii(px: float, py: float, centers: np.ndarray, radii: np.ndarray
                   ) -> np.ndarray:
    """:func:`_widen`'s radii, compiled (callable from other kernels)."""
    wide = np.empty(len(radii))
    for i in range(len(radii)):
        w = radii[i] + PATH_MARGIN
        dx, dy = centers[i, 0] - px, centers[i, 1] - py
        dist = math.sqrt(dx * dx + dy * dy)
        wide[i] = max(dist - 1e-6, 0.0) if dist <= w else w
    return wide


@numba.njit(cache=True)
def _route_checks(px: float, py: float, centers: np.ndarray, radii: np.ndarray,
                  moving: np.ndarray, velocities: np.ndarray, ahead: np.ndarray,
                  wait_left: float, speed: float) -> tuple[np.ndarray, bool, bool]:
    """The motion-aware follower's per-tick checks of its route, compiled.

    :func:`_widen`'s radii; whether the map's still obstacles cut the route's next leg
    (:func:`~psomfb.local_search.clear_from`); whether a mover, on the widened circles
    and kept to its velocity, comes within reach of the route driven after the wait
    left (:func:`~planners.global_path.mover_clearance`). The same arithmetic.

    Args:
        px: the robot's x.
        py: the robot's y.
        centers: (M, 2) the planning circles' centres.
        radii: (M,) their radii.
        moving: (M,) which the map believes move.
        velocities: (M, 2) their velocities.
        ahead: (K, 2) the robot's position, then the route's points (K = 1: no route).
        wait_left: seconds of the chosen wait still to come.
        speed: the robot's speed along the route.

    Returns:
        ``(widened radii (M,), blocked, threatened)``.
    """
    wide = _widened_radii(px, py, centers, radii)
    if len(ahead) < 2:
        return wide, False, False
    still = ~moving
    blocked = not clear_from_centres(px, py, centers[still], radii[still], ahead[1:2])[0]
    threatened = False
    if moving.any():
        waits = np.full(1, wait_left)
        threatened = mover_clearance_kernel(ahead, centers[moving], wide[moving],
                                            velocities[moving], speed, waits, HORIZON,
                                            SAMPLE_SPACING)[0] < 0.0
    return wide, blocked, threatened


class MotionAwareNavigator(PathNavigator):
    """The ``pso-mfb-global`` navigator: routes timed against the movers, ODA by time to contact.

    Movers (obstacles the map believes move) are left out of the route graph and
    predicted instead (:func:`planners.global_path.plan_global`): the planner picks the
    route and the wait that reach the goal first without meeting one. The follower
    keeps a chosen wait while the route, driven after it, stays clear; it re-plans every
    half ``replan_period`` while a mover threatens the route ahead, and whenever the
    static map cuts the next leg. ODA
    (Algorithm 2) engages when a mover's closest approach, at the present relative
    velocity, comes within ``TTC_HORIZON`` seconds and ``r_MR + oda_margin / 2``;
    its free gaps then count only if the move to them keeps clear of the map's movers
    extrapolated along their estimated velocities and of its still obstacles (a sector
    free within SR may still end in one).

    Where the routes make no progress for ``STALL_AFTER`` seconds (movers circling the
    robot can keep every route and wait failing in turn), the paper's navigator drives
    for ``LOCAL_FOR`` seconds: PSO-MFB's next waypoints and Algorithm 2 as ``pso-mfb``
    uses them, which react tick by tick instead of predicting; then the routes are
    planned afresh from wherever it got to.

    Every route pays the time the drive needs to turn onto it, and every command, from
    whichever part decided it, passes the drive shield (:mod:`planners.drive_shield`).
    """

    def __init__(self, params: PlannerParams, config: NavigatorConfig,
                 rng: np.random.Generator, planner: GlobalPlanner,
                 horizon_steps: int = 8, world: WorldModel | None = None) -> None:
        """Create the navigator (see :class:`PathNavigator`).

        Args:
            params: planner parameters.
            config: robot and arena.
            rng: random generator.
            planner: the global path planner.
            horizon_steps: samples along each candidate move.
            world: the world model (default: the prior map as given).
        """
        super().__init__(params, config, rng, planner, world)
        self.global_planner = planner
        self.horizon_steps = horizon_steps
        self.hold_until = -np.inf
        self._previous: tuple[float, np.ndarray] | None = None
        self._velocities = np.zeros((0, 2))
        self.local_until = -np.inf
        self.handovers = 0
        self._stall = (np.inf, 0.0)
        self._fresh_routes = False
        self._sent = np.zeros(2)
        self.drive = Drive(config.max_accel, config.lag, config.latency,
                           config.control_period, config.max_speed)

    def reset(self, start: np.ndarray) -> None:
        """Forget the path and the tracks.

        Args:
            start: (2,) the start point, the planned path's first point.
        """
        super().reset(start)
        self.global_planner.evaluations = 0
        self.hold_until = -np.inf
        self._previous = None
        self._velocities = np.zeros((0, 2))
        self.local_until = -np.inf
        self.handovers = 0
        self._stall = (np.inf, 0.0)
        self._fresh_routes = False
        self._sent = np.zeros(2)

    def _local(self, obs: Observation) -> bool:
        """Whether the paper's navigator is driving out of a stall now."""
        return obs.time < self.local_until - 1e-9

    def _note_progress(self, obs: Observation) -> None:
        """Hand over to the paper's navigator after ``STALL_AFTER`` s without progress."""
        dist = math.hypot(obs.goal[0] - obs.position[0], obs.goal[1] - obs.position[1])
        if dist < self._stall[0] - 0.05:
            self._stall = (dist, obs.time)
        best, since = self._stall
        if self._local(obs):
            Navigator._note_progress(self, obs)  # the paper's navigator's stall memory
            return
        if self._fresh_routes:
            self.path = []  # back from a stall: plan the routes afresh
            self.virtual = []
            self._fresh_routes = False
        if obs.time - since >= STALL_AFTER:
            self.local_until = obs.time + LOCAL_FOR
            self._stall = (min(best, dist), obs.time)  # the paper's navigator's own chance
            self.handovers += 1
            self.waypoint = None
            self._best_dist, self._best_time = np.inf, obs.time
            self.hold_until = -np.inf
            self._fresh_routes = True

    def act(self, obs: Observation) -> Command:
        """Decide as a path follower, shield the command.

        Args:
            obs: the observation at this tick.

        Returns:
            The path follower's command, or, with the robot's velocity observed, the
            shield's nearest safe one (:func:`~planners.drive_shield.shield`).
        """
        command = super().act(obs)
        if obs.velocity is None:
            return command
        m = self.map
        u = shield(self.drive, np.asarray(obs.position, float),
                   np.asarray(obs.velocity, float), self._sent,
                   np.array([command.vx, command.vy]), m.centers,
                   m.radii + m.margins + self.config.robot_radius, self._mover_velocities(obs))
        self._sent = u
        return Command(float(u[0]), float(u[1]))

    def _mover_velocities(self, obs: Observation) -> np.ndarray:
        """(M, 2) velocities of the map's obstacles: the map's estimates where it has them.

        The prior handed over every tick as given (:class:`GivenMap`, which has no
        estimates) is differenced against the previous tick's, entry by entry, when it
        has the same entries. Computed once per tick.
        """
        if self._previous is not None and self._previous[0] == obs.time:
            return self._velocities
        m = self.map
        # Only the obstacles the map believes move have a velocity: a young track's
        # estimate from a few noisy fixes is not a mover's.
        vel = np.where(m.moving[:, None], np.asarray(m.velocities, dtype=float), 0.0)
        if self._previous is not None and isinstance(self.world, GivenMap):
            t0, c0 = self._previous
            dt = obs.time - t0
            if dt > 0 and c0.shape == m.centers.shape:
                guess = (m.centers - c0) / dt
                unknown = m.moving & ~np.any(vel != 0.0, axis=1)
                vel[unknown] = guess[unknown]
        self._previous = (obs.time, m.centers.copy())
        self._velocities = vel
        return vel

    def _oda_engaged(self, obs: Observation, dist: np.ndarray, q: np.ndarray) -> bool:
        if self._local(obs):
            return Navigator._oda_engaged(self, obs, dist, q)
        m = self.map
        if not m.moving.any():
            return False
        p = obs.position
        own = (0.0, 0.0) if obs.velocity is None else obs.velocity
        need = m.radii + m.margins + self.config.robot_radius + 0.5 * self.params.oda_margin
        return _closes_in(m.centers, need, m.moving, self._mover_velocities(obs),
                          float(p[0]), float(p[1]), float(own[0]), float(own[1]), TTC_HORIZON)

    def _follow(self, obs: Observation, p: np.ndarray, goal: np.ndarray) -> Command:
        if self._local(obs):
            spent = self.evaluations
            command = Navigator._follow(self, obs, p, goal)
            self.global_planner.evaluations += self.evaluations - spent
            return command
        vel = self._mover_velocities(obs)
        base = self._planning_obstacles(obs)
        moving = self.map.moving
        while self.path and _reached(self.path[0], p, self.config.goal_tolerance):
            self.path.pop(0)  # reached; an emptied path (a partial one) is re-planned
        ahead = np.array([p, *self.path])
        # A wait the plan chose is kept while it still works: the route is judged as it
        # will be driven, after the rest of the wait (re-deciding every tick would put
        # off the start for ever behind a mover whose prediction keeps moving).
        wait_left = max(self.hold_until - obs.time, 0.0)
        wide, blocked, threatened = _route_checks(
            float(p[0]), float(p[1]), np.ascontiguousarray(base.centers, dtype=float),
            np.ascontiguousarray(base.radii, dtype=float), moving, vel, ahead, wait_left,
            float(self.config.max_speed))
        ahead = ahead if self.path else None
        due = obs.time - self._planned_at >= 0.5 * self.params.replan_period - 1e-9
        elapsed = 0.0
        if not self.path or ((blocked or threatened) and due):
            self._planned_at = obs.time
            t0 = time.perf_counter()
            # The route being followed competes too, if the static map still lets it.
            keep = ahead if ahead is not None and not blocked else None
            static = Obstacles(base.centers[~moving], wide[~moving])
            movers = Movers(base.centers[moving], wide[moving], vel[moving])
            plan = self.global_planner(p, goal, static, self.config.bounds, movers, keep,
                                       obs.velocity)
            elapsed = time.perf_counter() - t0
            self.evaluations = self.global_planner.evaluations
            if not self._adopt(None if plan is None else plan.points, goal, elapsed):
                return Command(0.0, 0.0)
            self.hold_until = obs.time + plan.wait
        if obs.time < self.hold_until - 1e-9:
            # Giving way to a mover: the plan says it is quicker to wait than to go.
            self.last = Decision("hold", None, self.path[0], planning_time=elapsed)
            return Command(0.0, 0.0)
        target = self.path[0]
        self.waypoint = target
        self.last = Decision("pso", target, target, planning_time=elapsed)
        return self._velocity_to(p, target)

    def _avoid(self, obs: Observation, dist: np.ndarray, q: np.ndarray):
        avoidance = super()._avoid(obs, dist, q)
        if self._local(obs):
            return avoidance
        m = self.map
        if not len(m.radii):
            return avoidance
        p = np.asarray(obs.position, dtype=float)
        # The map's movers move along their estimated velocities; its still obstacles stay.
        centres = m.centers
        radii = m.radii + m.margins
        vel = self._mover_velocities(obs)  # zero for the still ones
        need = radii + self.config.robot_radius + self.params.oda_margin
        ends = p + avoidance.step * gap_directions()  # (12, 2)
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
            avoidance.target = ends[k].copy()
        else:
            # No move of a full step stays clear: take the first part of the step with
            # the most clearance (the way out of a squeeze, never the late collision).
            near = frac <= NEAR_PART + 1e-9
            k = int(np.argmax(gap[:, near].min(axis=(1, 2))))
            avoidance.target = p + NEAR_PART * (ends[k] - p)
        avoidance.chosen = k + 1
        return avoidance
