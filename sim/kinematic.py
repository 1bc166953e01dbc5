"""The loop's second backend: Algorithm 3 with ideal kinematics and virtual sensors.

The episode loop is :func:`sim.episode.run_loop`; the rules of the episode (collision,
goal, stuck) are :mod:`sim.monitor`'s, applied at the control ticks.

The robot's centre moves exactly as commanded each control period; obstacles follow
the scenario's motion laws; Vs comes from the paper's virtual sensors (eq. 27-29).
This is the paper's own simulation, and the reference the MuJoCo runs are held to.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from psomfb.navigator import Navigator, Observation
from psomfb.objective import path_length
from psomfb.oda import sector_vector_geometric
from psomfb.sectors import N_SECTORS, ray_bearings
from sim import monitor
from sim.episode import Episode, run_loop
from sim.navigation import navigator_for, robot_observation
from sim.task import CONTACT_TOLERANCE, PROGRESS_EPS
from world.scenario import Scenario


@dataclass
class KinematicRun:
    """Result of a geometric run.

    Attributes:
        outcome: ``goal``, ``collision``, ``timeout`` or ``stuck``.
        trajectory: (K, 3) rows ``[t, x, y]``, one per control tick.
        planned_path: (W, 2) start, then every waypoint chosen.
        path_length: length of the executed trajectory (m).
        length_to_goal: ``path_length`` plus the distance from its last point to the goal.
        min_clearance: smallest surface-to-surface robot-obstacle distance (m).
        planning_time: wall seconds spent in the planner.
        wall_time: wall seconds of the whole run.
        modes: the navigator's mode at each tick.
        plan_times: wall seconds of each call of the planner.
        plan_segments: (S, 2, 2) every waypoint the swarm chose, with the point it was
            chosen from.
    """

    outcome: str
    trajectory: np.ndarray
    planned_path: np.ndarray
    path_length: float
    length_to_goal: float
    min_clearance: float
    planning_time: float
    wall_time: float
    modes: list[str]
    plan_times: list[float]
    plan_segments: np.ndarray


def cast_rays(position: np.ndarray, directions: np.ndarray, centers: np.ndarray,
              radii: np.ndarray, max_range: float) -> np.ndarray:
    """Virtual rangefinders: each ray's distance to the nearest circle it meets.

    Args:
        position: (2,) ray origin (the robot centre).
        directions: (R, 2) unit ray directions.
        centers: (M, 2) circle centres.
        radii: (M,) circle radii.
        max_range: cutoff (m); farther, or no circle at all: -1.

    Returns:
        (R,) readings, -1 for no hit (as MuJoCo's rangefinders report).
    """
    if len(radii) == 0:
        return np.full(len(directions), -1.0)
    rel = centers - position
    b = directions @ rel.T  # (R, M)
    c = (rel ** 2).sum(axis=1) - radii ** 2
    disc = b ** 2 - c
    entry = b - np.sqrt(np.maximum(disc, 0.0))
    entry = np.where((disc >= 0.0) & (entry >= 0.0), entry, np.inf).min(axis=1)
    return np.where(entry < max_range, entry, -1.0)


class KinematicEnvironment:
    """The kinematic backend of :func:`sim.episode.run_loop` (a :class:`~sim.episode.Backend`).

    The robot's centre moves exactly as commanded each control period; the obstacles
    are where their motion laws put them at the ticks. The monitor (:mod:`sim.monitor`)
    checks each tick's sample with this backend's own detector, the samples alone (a
    centre distance under the radii sum is a collision; no continuous rule between
    ticks): collision, goal, the stuck rule. The sample at the time limit is not checked.
    """

    def __init__(self, scenario: Scenario, stuck_window: float = 20.0) -> None:
        """Set the backend up.

        Args:
            scenario: the world.
            stuck_window: seconds without 5 cm of progress toward the goal before ``stuck``.

        Raises:
            ValueError: the scenario has pedestrians (bodies the physics moves: only
                the MuJoCo backend has them).
        """
        if scenario.motion.pedestrian.any():
            raise ValueError("the kinematic backend has no pedestrians (they are MuJoCo "
                             "bodies): run the scenario with sim.episode.run_episode")
        self.scenario = scenario
        motion = scenario.motion
        self._given = scenario.prior_obstacles()
        b = ray_bearings(scenario.rays_per_sector).ravel()
        self._directions = np.stack([np.cos(b), np.sin(b)], axis=1)
        self._dt = scenario.control_period
        self._n_ticks = int(round(scenario.time_limit / self._dt))
        m = len(motion.radii)
        self._rule = monitor.MonitorRule(
            offset=motion.radii + scenario.robot_radius, reach=motion.radii
            + scenario.robot_radius,
            goal=np.asarray(scenario.goal, dtype=float).copy(),
            goal_tolerance=float(scenario.goal_tolerance), progress_eps=PROGRESS_EPS,
            stuck_window=float(stuck_window), near_miss=0.05, tolerance=CONTACT_TOLERANCE,
            end_on_contact=True, swept=False, columns=np.array([0, 1, 2]),
            origin=np.zeros(2))
        # a sample's state: the time, the robot's x, y
        self._one = monitor.Snapshots(states=np.zeros((1, 3)), centres=np.zeros((1, m, 2)),
                                      touching=np.zeros((1, m), dtype=bool),
                                      depth=np.zeros(1))
        self._record = np.zeros((1, 4))
        self._gaps = np.zeros(m)

    def reset_robot(self) -> Observation:
        """Start at the scenario's start, at rest, at t = 0; check that sample.

        Returns:
            The first observation.
        """
        self._k = 0
        self._p = self.scenario.start.astype(float).copy()
        self._v = np.zeros(2)
        self.rows: list[tuple[float, float, float]] = [(0.0, self._p[0], self._p[1])]
        m = len(self._gaps)
        self.state = monitor.new_state(m, monitor.event_room(1, m))
        self._rule_fields, self._state_fields = tuple(self._rule), tuple(self.state)
        return self._sample(0.0)

    def _sample(self, t: float) -> Observation:
        """Check the sample at t (the tick's), and return the robot's observation of it."""
        scenario, motion, p = self.scenario, self.scenario.motion, self._p
        centers = motion.positions(t)
        self._centers = centers
        self._t = t
        one = self._one
        one.states[0, 0] = t
        one.states[0, 1:] = p
        one.centres[0] = centers
        monitor.surface_gaps(centers, p, self._rule.offset, self._gaps)
        one.touching[0] = self._gaps < 0.0
        monitor.check_fields(self._rule_fields, self._state_fields, tuple(one), self._record,
                             0, -math.inf)
        self.state.scalars[0]["n_events"] = 0  # this backend keeps no events
        vs, ranges = sector_vector_geometric(p, centers, motion.radii, scenario.robot_radius,
                                             scenario.sensing_range)
        rays = cast_rays(p, self._directions, centers, motion.radii, scenario.max_range)
        prior = centers if scenario.perception == "all" else motion.center0
        given = self._given
        self._obs = {
            "time": t, "position": p.copy(), "velocity": self._v, "goal": scenario.goal,
            "prior_centers": prior[given], "prior_radii": motion.radii[given],
            "prior_moving": motion.moving[given], "sector_occupied": vs,
            "sector_ranges": ranges, "ray_ranges": rays.reshape(N_SECTORS, -1)}
        return robot_observation(self._obs)

    def step_robot(self, action: np.ndarray) -> tuple[Observation, bool]:
        """Move by ``action`` for one control period, then check the new tick's sample.

        Args:
            action: the velocity command.

        Returns:
            ``(observation, last)``: ``last`` on an outcome or at the time limit.
        """
        t = self._k * self._dt
        self._v = np.asarray(action, dtype=float)
        self._p = self._p + self._v * self._dt
        self._k += 1
        self.rows.append((t + self._dt, self._p[0], self._p[1]))
        if self._k >= self._n_ticks:
            return robot_observation(self._obs), True
        obs = self._sample(self._k * self._dt)
        return obs, self.ending()[0] is not None

    def true_obstacles(self) -> np.ndarray:
        """(M, 2) the obstacles' centres at the last tick."""
        return self._centers

    def true_velocities(self) -> np.ndarray:
        """(M, 2) the obstacles' velocities at the last tick (their laws')."""
        return self.scenario.motion.velocities(self._t)

    def steps_taken(self) -> int:
        """Ticks taken (one sample each)."""
        return self._k

    def observation_dict(self) -> dict[str, Any]:
        """The last observation's dict."""
        return self._obs

    def ending(self) -> tuple[str | None, str]:
        """The outcome the monitor decided (None while running), no reason."""
        outcome = int(self.state.scalars[0]["outcome"])
        return _OUTCOMES.get(outcome), ""


_OUTCOMES = {monitor.GOAL: "goal", monitor.COLLISION: "collision", monitor.STUCK: "stuck"}


class _TickNotes:
    """Listener of a kinematic run: the navigator's mode and chosen waypoint each tick."""

    def __init__(self) -> None:
        self.modes: list[str] = []
        self.segments: list[tuple[np.ndarray, np.ndarray]] = []

    def tick(self, episode: Episode, observation: dict[str, Any], navigator: Navigator,
             command: np.ndarray, step_start: int) -> None:
        """Note the tick's mode, and the waypoint chosen with the point it was chosen from."""
        self.modes.append(navigator.last.mode)
        choice = navigator.last.choice
        if choice is not None and choice.point is not None:
            start = episode.env.rows[-2]
            self.segments.append((np.array(start[1:]), choice.point.copy()))


def run_kinematic(scenario: Scenario, seed: int | None = None,
                  stall_ticks: int = 60, stuck_window: float = 20.0) -> KinematicRun:
    """Run Algorithm 3 on a scenario with ideal kinematics and virtual sensors.

    The episode loop is :func:`sim.episode.run_loop`'s, on :class:`KinematicEnvironment`.

    Args:
        scenario: the world.
        seed: planner seed (default: the scenario's).
        stall_ticks: consecutive ticks without a feasible waypoint before ``stuck``.
        stuck_window: seconds without 5 cm of progress toward the goal before ``stuck``
            (as in the MuJoCo task).

    Returns:
        The run's outcome, trajectory and figures.
    """
    t0 = time.perf_counter()
    seed = scenario.seed if seed is None else seed
    nav = navigator_for(scenario, np.random.default_rng(seed))
    env = KinematicEnvironment(scenario, stuck_window)
    episode = Episode(scenario, scenario.planner.algorithm, seed, env, None, nav,
                      stall_ticks=stall_ticks)
    notes = _TickNotes()
    run_loop(episode, notes)
    traj = np.array(env.rows)
    return KinematicRun(
        outcome=episode.outcome,
        trajectory=traj,
        planned_path=np.array(nav.planned_path),
        path_length=path_length(traj[:, 1:]),
        length_to_goal=path_length(traj[:, 1:]) + float(np.linalg.norm(scenario.goal
                                                                       - traj[-1, 1:])),
        min_clearance=float(env.state.scalars[0]["min_clearance"]),
        planning_time=nav.planning_time,
        wall_time=time.perf_counter() - t0,
        modes=notes.modes,
        plan_times=list(nav.plan_times),
        plan_segments=np.array(notes.segments).reshape(-1, 2, 2),
    )
