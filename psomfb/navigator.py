"""Algorithm 3 as a policy: an observation in, a planar velocity command out.

Every control period the navigator looks at what the sensors report (Vs and the
nearest range per sector) and at the obstacle map its world model believes at that
instant (by default the prior map as given: the paper assumes the obstacles known), and
decides:

- if a sensed obstacle is within Q (Vs has an occupied sector) and it is a moving one
  (or ``oda_static`` is set), Algorithm 2 sets the target (ODA);
- otherwise it follows PSO-MFB waypoints, planning a new one (Algorithm 1, or MFB
  alone) when there is none, when the last was reached, or when the segment to it
  became infeasible on the current map. The moment the goal comes into plain sight it
  becomes the waypoint: it is the maximum of eq. 6 (f1 = f2 = 0), so no swarm is
  needed to find it.

The command is a velocity toward the target, capped at ``max_speed`` and slowed so a
waypoint is not overshot within one period.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numba
import numpy as np

from psomfb.bat import PlanningProblem
from psomfb.geometry import Circles
from psomfb.hybrid import WaypointChoice, mfb_only, pso_mfb
from psomfb.local_search import Obstacles, clear_from, clear_from_centres
from psomfb.oda import Avoidance, Sensing, avoid_on_map, avoidance_of, reach
from psomfb.params import PlannerParams


@dataclass(frozen=True)
class Observation:
    """What the robot has at one control tick: the seam with the simulator.

    Nothing here is read from the simulator's state but the robot's own position,
    velocity and clock: obstacles reach the planner only as the prior map it was
    given and as its sensor readings.

    Attributes:
        time: the robot's clock (s).
        position: (2,) robot centre.
        goal: (2,) goal point.
        prior_centers: (K, 2) the map the robot was given (a building plan: the
            static obstacles; every obstacle's true position under the paper's
            idealisation; nothing at all without a prior).
        prior_radii: (K,) their physical radii.
        prior_moving: (K,) True for given obstacles that move (only the idealisation
            gives any).
        sector_occupied: (12,) bool Vs from the sensors.
        sector_ranges: (12,) distance from the robot centre to the nearest sensed
            surface per sector (``inf`` where nothing is sensed).
        ray_ranges: (12, N) raw rangefinder readings (-1: no hit), or None.
        velocity: (2,) the robot's own velocity (m/s), or None.
    """

    time: float
    position: np.ndarray
    goal: np.ndarray
    prior_centers: np.ndarray
    prior_radii: np.ndarray
    prior_moving: np.ndarray
    sector_occupied: np.ndarray
    sector_ranges: np.ndarray
    ray_ranges: np.ndarray | None = None
    velocity: np.ndarray | None = None


@dataclass(frozen=True)
class ObstacleMap:
    """The obstacles as the planner believes them at one instant (physical radii).

    Attributes:
        centers: (M, 2) centres.
        radii: (M,) physical radii.
        moving: (M,) True for obstacles believed to move.
        velocities: (M, 2) estimated velocities (m/s; 0 where unknown or static).
        margins: (M,) extra radius (m) for the uncertainty of each estimate.
    """

    centers: np.ndarray
    radii: np.ndarray
    moving: np.ndarray
    velocities: np.ndarray
    margins: np.ndarray

    @staticmethod
    def given(centers: np.ndarray, radii: np.ndarray, moving: np.ndarray) -> ObstacleMap:
        """A map of exactly known obstacles (no velocity estimate, no margin).

        Args:
            centers: (M, 2) centres.
            radii: (M,) radii.
            moving: (M,) moving flags.

        Returns:
            The map.
        """
        c = np.asarray(centers, dtype=float).reshape(-1, 2)
        n = len(c)
        return ObstacleMap(c, np.asarray(radii, dtype=float).reshape(n),
                           np.asarray(moving, dtype=bool).reshape(n), np.zeros((n, 2)),
                           np.zeros(n))


class WorldModel(Protocol):
    """Turns each observation into the obstacle map the planner works on."""

    def reset(self) -> None:
        """Forget everything sensed."""

    def update(self, obs: Observation) -> ObstacleMap:
        """Take one tick's observation; return the map as believed now.

        Args:
            obs: the tick's observation (prior map, rays, time).

        Returns:
            The obstacles believed at ``obs.time``.
        """


class GivenMap:
    """The map is the prior, as given: the paper's assumption that obstacles are known."""

    def reset(self) -> None:
        """Nothing to forget."""

    def update(self, obs: Observation) -> ObstacleMap:
        """The prior map of this tick.

        Args:
            obs: the observation.

        Returns:
            ``obs``'s prior as an :class:`ObstacleMap`.
        """
        return ObstacleMap.given(obs.prior_centers, obs.prior_radii, obs.prior_moving)


@dataclass(frozen=True)
class Command:
    """A planar velocity command (m/s) in the world frame."""

    vx: float
    vy: float

    def as_array(self) -> np.ndarray:
        """Return the command as a (2,) array."""
        return np.array([self.vx, self.vy])


@dataclass
class Decision:
    """Why the navigator issued its last command.

    Attributes:
        mode: ``"pso"`` (following a waypoint), ``"oda"`` (Algorithm 2), ``"goal"``
            (arrived), ``"retreat"`` (no feasible waypoint: backing out the way it came)
            or ``"hold"`` (no feasible waypoint and nowhere to back out to).
        target: (2,) point steered to, or None.
        waypoint: current PSO-MFB waypoint, or None.
        avoidance: Algorithm 2's result on ODA ticks.
        choice: the planner's result on ticks where it planned.
        planning_time: wall seconds spent planning this tick.
    """

    mode: str
    target: np.ndarray | None
    waypoint: np.ndarray | None
    avoidance: Avoidance | None = None
    choice: WaypointChoice | None = None
    planning_time: float = 0.0


#: ``(problem, params, rng) -> choice``: PSO-MFB, MFB alone, or an ablation.
WaypointPlanner = Callable[[PlanningProblem, PlannerParams, np.random.Generator], WaypointChoice]


@dataclass
class NavigatorConfig:
    """The robot- and world-facing settings the navigator needs.

    Attributes:
        robot_radius: r_MR (m).
        sensing_range: SR (m).
        max_speed: cap on the command (m/s).
        goal_tolerance: a waypoint or the goal is reached within this distance (m).
        control_period: seconds between commands.
        bounds: (4,) ``[xmin, ymin, xmax, ymax]`` of the arena.
        max_accel: the drive's acceleration limit (m/s^2; inf: it follows at once).
        lag: the drive's velocity time constant (s).
        latency: seconds from a decision to its command acting.
    """

    robot_radius: float
    sensing_range: float
    max_speed: float
    goal_tolerance: float
    control_period: float
    bounds: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 10.0, 10.0]))
    max_accel: float = np.inf
    lag: float = 0.0
    latency: float = 0.0


class Navigator:
    """The paper's Algorithm 3 with PSO-MFB (or MFB alone) as the waypoint generator."""

    def __init__(self, params: PlannerParams, config: NavigatorConfig,
                 rng: np.random.Generator, world: WorldModel | None = None,
                 plan: WaypointPlanner | None = None) -> None:
        """Create a navigator.

        Args:
            params: planner parameters; ``params.algorithm`` picks PSO-MFB or MFB.
            config: robot radius, sensing range, speed cap, tolerances, arena.
            rng: the only source of randomness.
            world: what turns observations into the obstacle map (default: the prior
                map as given, the paper's assumption).
            plan: the waypoint generator (default: PSO-MFB, or MFB alone for ``mfb``).
        """
        self.world: WorldModel = GivenMap() if world is None else world
        self.map = ObstacleMap.given(np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool))
        self.params = params
        self.config = config
        self.rng = rng
        if plan is None:
            plan = mfb_only if params.algorithm == "mfb" else pso_mfb
        self._plan = plan
        self.evaluations = 0
        self.chosen_fitness: list[float] = []
        self.waypoint: np.ndarray | None = None
        self.planned_path: list[np.ndarray] = []
        self.planning_time = 0.0
        self.plan_times: list[float] = []
        self.plans = 0
        self.failed_plans = 0
        self.last: Decision | None = None
        self._planned_at = -np.inf
        self.virtual: list[np.ndarray] = []
        self._trail: list[np.ndarray] = []
        self._best_dist = np.inf
        self._best_time = 0.0

    def reset(self, start: np.ndarray) -> None:
        """Forget the plan; the path starts at ``start`` (Algorithm 3, lines 2-3).

        Args:
            start: (2,) the start point SP_Pos, the path's first point.
        """
        self.waypoint = None
        self.planned_path = [np.asarray(start, dtype=float).copy()]
        self.planning_time = 0.0
        self.plan_times = []
        self.plans = 0
        self.failed_plans = 0
        self.evaluations = 0
        self.chosen_fitness = []
        self.last = None
        self._planned_at = -np.inf
        self.virtual = []
        self._trail = []
        self._best_dist = np.inf
        self._best_time = 0.0
        self.world.reset()

    def _planning_obstacles(self, obs: Observation, virtual: bool = True) -> Obstacles:
        """The believed map inflated by r_MR + margin (+ each estimate's uncertainty).

        A circle the robot is already in shrinks to just below the robot's distance, so
        that moving away from it stays possible. Places where the robot stalled are
        added as virtual circles (see :meth:`_note_progress`).
        """
        m = self.map
        virtual_points = np.array(self.virtual) if virtual and self.virtual else _NO_POINTS
        centers, radii = planning_circles(
            float(obs.position[0]), float(obs.position[1]), m.centers, m.radii, m.margins,
            self.config.robot_radius + self.params.margin, virtual_points,
            self.params.escape_radius)
        return Obstacles(centers, radii)

    def _note_progress(self, obs: Observation) -> None:
        """Remember where the robot stalls, so that the planner stops choosing it.

        The greedy score of eq. 6 can hold the robot in a pocket between obstacles: the
        best point in reach is always back inside the pocket. When the distance to the
        goal has not shrunk by 5 cm for ``escape_after`` seconds, the robot's position
        becomes a virtual obstacle of radius ``escape_radius`` on the planner's map
        (Local Search then pushes candidates out of it like out of any obstacle), until
        the pocket is filled and the swarm leads out of it.
        """
        if self.params.escape_after <= 0.0:
            return
        gx, gy = np.asarray(obs.goal, dtype=float).tolist()
        px, py = np.asarray(obs.position, dtype=float).tolist()
        dist = math.hypot(gx - px, gy - py)
        if dist < self._best_dist - 0.05:
            self._best_dist = dist
            self._best_time = obs.time
        elif obs.time - self._best_time >= self.params.escape_after:
            self.virtual.append(np.asarray(obs.position, dtype=float).copy())
            self._best_time = obs.time
            self.waypoint = None

    def _retreat(self, p: np.ndarray, obstacles: Obstacles) -> np.ndarray | None:
        """The oldest remembered position still in plain sight of ``p``, if any."""
        if not self._trail:
            return None
        trail = np.array(self._trail)
        ok = clear_from(p, obstacles, trail) & (np.linalg.norm(trail - p, axis=1) > 0.05)
        idx = np.flatnonzero(ok)
        return trail[idx[0]].copy() if len(idx) else None

    def _velocity_to(self, position: np.ndarray, target: np.ndarray) -> Command:
        """A velocity toward ``target``, capped and slowed not to overshoot in a period.

        Args:
            position: (2,) robot centre.
            target: (2,) the point steered to.

        Returns:
            The command (zero at the target).
        """
        vx, vy = velocity_to(float(position[0]), float(position[1]),
                             float(target[0]), float(target[1]),
                             self.config.max_speed, self.config.control_period)
        return Command(vx, vy)

    def _oda_engaged(self, obs: Observation, dist: np.ndarray, q: np.ndarray) -> bool:
        """Vs has an occupied sector: whether ODA takes over (the map's movers within Q).

        Args:
            obs: the observation.
            dist: (M,) the map's centre distances from the robot.
            q: (M,) each one's Q = r_MR + r_Obs + SR.

        Returns:
            True if Algorithm 2 sets this tick's target.
        """
        return self.params.oda_static or mover_within(dist, q, self.map.moving)

    def _avoid(self, obs: Observation, dist: np.ndarray, q: np.ndarray) -> Avoidance:
        """Algorithm 2 on the map's obstacles within Q (the nearest alone if none is).

        Args:
            obs: the observation.
            dist: (M,) the map's centre distances from the robot (M >= 1).
            q: (M,) each one's Q.

        Returns:
            What Algorithm 2 decided (:func:`psomfb.oda.avoid_on_map`: the obstacles
            within Q, the nearest of them giving ``d_sh`` and ``r_Obs``).
        """
        m, p, goal = self.map, obs.position, obs.goal
        p = np.asarray(p, dtype=float)
        sensing = Sensing(float(self.config.robot_radius), float(self.config.sensing_range),
                          float(self.params.oda_margin))
        q_near, vg, result = avoid_on_map(
            p, np.asarray(goal, dtype=float), np.asarray(obs.sector_occupied, dtype=bool),
            dist, q, Circles(m.centers, m.radii), sensing)
        return avoidance_of(p, vg, q_near, result)

    def act(self, obs: Observation) -> Command:
        """Decide the command for this control tick (Algorithm 3, lines 4-14).

        Args:
            obs: the observation at this tick.

        Returns:
            The velocity command; ``self.last`` says why.
        """
        p = np.asarray(obs.position, dtype=float)
        goal = np.asarray(obs.goal, dtype=float)
        (px, py), (gx, gy) = p.tolist(), goal.tolist()
        self.map = self.world.update(obs)  # Alg. 3 lines 5-8: the obstacles now, the sensors
        self._note_progress(obs)
        self._trail.append(p.copy())
        if len(self._trail) > 40:
            self._trail.pop(0)
        if math.hypot(gx - px, gy - py) <= self.config.goal_tolerance:  # Alg. 3 line 4
            self.last = Decision("goal", None, self.waypoint)
            return Command(0.0, 0.0)
        m = self.map
        if len(m.radii) and np.count_nonzero(obs.sector_occupied):
            # Q of each obstacle (r_MR + r_Obs + SR) and its centre distance
            dist, q = reach(px, py, m.centers, m.radii, self.config.robot_radius,
                            self.config.sensing_range)
            engaged = self._oda_engaged(obs, dist, q)
        else:
            engaged = False
        if engaged:  # Alg. 3 line 9: d(MR_Pos, Obs_Pos) <= Q -> line 10, Algorithm 2
            avoidance = self._avoid(obs, dist, q)
            self.waypoint = None  # after avoiding, PSO-MFB plans afresh
            if avoidance.target is None:
                self.last = Decision("hold", None, None, avoidance=avoidance)
                return Command(0.0, 0.0)
            # ODA's step is kept in the arena (widened to hold the robot itself).
            b = np.asarray(self.config.bounds, dtype=float).tolist()
            tx, ty = avoidance.target.tolist()
            target = np.array([min(max(tx, min(b[0], px)), max(b[2], px)),
                               min(max(ty, min(b[1], py)), max(b[3], py))])
            avoidance.target = target
            self.last = Decision("oda", target, None, avoidance=avoidance)
            return self._velocity_to(p, target)
        return self._follow(obs, p, goal)  # Alg. 3 line 12: toward GP by Algorithm 1

    def _follow(self, obs: Observation, p: np.ndarray, goal: np.ndarray) -> Command:
        """Algorithm 3's PSO-MFB branch: follow, and re-plan, waypoints."""
        obstacles = self._planning_obstacles(obs)
        ends = goal[None, :] if self.waypoint is None else np.array([goal, self.waypoint])
        clear = clear_from_centres(float(p[0]), float(p[1]), obstacles.centers,
                                   obstacles.radii, ends)
        choice = None
        elapsed = 0.0
        if clear[0] and not _same_point(self.waypoint, goal):
            # The goal in plain sight is the maximum of eq. 6 (f1 = f2 = 0): take it.
            self.waypoint = goal.copy()
            self.planned_path.append(goal.copy())
            clear = clear[:1]
        due = (self.params.replan_period > 0.0
               and self.waypoint is not None
               and not _same_point(self.waypoint, goal)
               and obs.time - self._planned_at >= self.params.replan_period - 1e-9)
        needs_plan = (
            due
            or self.waypoint is None
            or math.hypot(self.waypoint[0] - p[0], self.waypoint[1] - p[1])
            <= self.config.goal_tolerance
            or not clear[-1]
        )
        if needs_plan:
            t0 = time.perf_counter()
            radius = self.params.search_radius
            for _ in range(3):
                # No feasible point in the window: let the bats fly twice as far.
                problem = PlanningProblem.around(p, goal, obstacles, self.config.bounds, radius)
                choice = self._plan(problem, self.params, self.rng)
                self.evaluations += choice.evaluations
                if choice.point is not None:
                    self.chosen_fitness.append(choice.fitness)
                    break
                radius *= 2.0
            elapsed = time.perf_counter() - t0
            self.planning_time += elapsed
            self.plan_times.append(elapsed)
            self.plans += 1
            self._planned_at = obs.time
            self.waypoint = None if choice.point is None else choice.point
            if self.waypoint is None:
                self.failed_plans += 1
            else:
                self.failed_plans = 0
                self.planned_path.append(self.waypoint.copy())
        if self.waypoint is None and self.params.escape_after > 0.0:
            # Wedged where the swarm finds no feasible point: step back the way it came
            # (a segment it just travelled), and let the stall memory do the rest.
            back = self._retreat(p, self._planning_obstacles(obs, virtual=False))
            if back is not None:
                self.failed_plans = 0  # moving again; the progress check still watches
                self.last = Decision("retreat", back, None, choice=choice,
                                     planning_time=elapsed)
                return self._velocity_to(p, back)
        if self.waypoint is None:
            self.last = Decision("hold", None, None, choice=choice, planning_time=elapsed)
            return Command(0.0, 0.0)
        self.last = Decision("pso", self.waypoint, self.waypoint, choice=choice,
                             planning_time=elapsed)
        return self._velocity_to(p, self.waypoint)


_NO_POINTS = np.zeros((0, 2))  # no stall points (empty: nothing to write)


# ----------------------------------------------------------------- the tick's arithmetic
#
# Each control tick measures the believed map from the robot (centre distances, each
# obstacle's Q), decides whether ODA engages, hands Algorithm 2 the obstacles within Q,
# inflates the map into the planner's circles and turns a target into a command.


@numba.njit(cache=True)
def mover_within(dist: np.ndarray, q: np.ndarray, moving: np.ndarray) -> bool:
    """Whether an obstacle believed to move lies within its Q.

    Args:
        dist: (M,) centre distances.
        q: (M,) each one's Q.
        moving: (M,) bool, believed to move.

    Returns:
        True if one does.
    """
    for i in range(len(dist)):
        if moving[i] and dist[i] <= q[i]:
            return True
    return False


@numba.njit(cache=True)
def planning_circles(px: float, py: float, centers: np.ndarray, radii: np.ndarray,
                     margins: np.ndarray, by: float, virtual: np.ndarray,
                     virtual_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The circles the planner avoids: the map inflated, the stall points, none around p.

    Each obstacle's radius plus its margin is inflated by ``by`` (r_MR + the planner's
    margin); the virtual circles follow; a circle the robot is in shrinks to just below
    its distance (1 um), so that moving away stays possible.

    Args:
        px: robot centre x.
        py: robot centre y.
        centers: (M, 2) the map's centres.
        radii: (M,) their physical radii.
        margins: (M,) their uncertainty margins.
        by: r_MR plus the planner's margin.
        virtual: (V, 2) the stall points.
        virtual_radius: their radius.

    Returns:
        ``(centres (M + V, 2), radii (M + V,))``.
    """
    m, v = len(radii), len(virtual)
    c = np.empty((m + v, 2))
    r = np.empty(m + v)
    for i in range(m):
        c[i, 0], c[i, 1] = centers[i, 0], centers[i, 1]
        r[i] = radii[i] + margins[i] + by
    for i in range(v):
        c[m + i, 0], c[m + i, 1] = virtual[i, 0], virtual[i, 1]
        r[m + i] = virtual_radius
    for i in range(m + v):
        dx = c[i, 0] - px
        dy = c[i, 1] - py
        d = math.sqrt(dx * dx + dy * dy)
        if d <= r[i]:
            r[i] = max(d - 1e-6, 0.0)
    return c, r


@numba.njit(cache=True)
def velocity_to(px: float, py: float, tx: float, ty: float, max_speed: float,
                control_period: float) -> tuple[float, float]:
    """The command toward a target: capped at ``max_speed``, not overshooting in a period.

    Args:
        px: robot centre x.
        py: robot centre y.
        tx: target x.
        ty: target y.
        max_speed: the cap (m/s).
        control_period: seconds until the next command.

    Returns:
        ``(vx, vy)`` (m/s); zero at the target.
    """
    dx, dy = tx - px, ty - py
    dist = math.hypot(dx, dy)
    if dist <= 1e-12:
        return 0.0, 0.0
    speed = min(max_speed, dist / control_period)
    return dx / dist * speed, dy / dist * speed


def _same_point(a: np.ndarray | None, b: np.ndarray) -> bool:
    """``a`` is the point ``b`` (both (2,); None is no point)."""
    return a is not None and a[0] == b[0] and a[1] == b[1]
