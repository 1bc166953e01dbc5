"""The navigation Task: obstacles move by the motion laws, the episode ends on an outcome."""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from dm_control.rl import control
from dm_env import specs

from psomfb.oda import sector_vector_geometric
from sim.physics import NavigationPhysics
from world.scenario import Scenario

#: MuJoCo's contacts and the geometric rule may disagree only this close to touching (m).
CONTACT_TOLERANCE = 1e-6
#: Progress toward the goal smaller than this over ``stuck_window`` seconds is "stuck".
PROGRESS_EPS = 0.05


@dataclass
class EpisodeLog:
    """What the task saw at every physics step.

    Attributes:
        times: simulated time of each sample (s).
        positions: robot centre at each sample.
        clearances: smallest robot-obstacle surface distance at each sample (m).
        min_clearance: smallest robot-obstacle surface distance so far (m).
        contact_onsets: ``(time, obstacle index)`` each time MuJoCo reported a new
            robot-obstacle contact.
        near_misses: ``(time, obstacle index, clearance)`` each time the clearance to an
            obstacle fell below the near-miss distance (once per approach).
        mismatches: ``(time, mujoco_contact, geometric_collision)`` of every step where
            MuJoCo's contacts and the contract's geometric rule disagreed, the robot
            being farther than ``CONTACT_TOLERANCE`` from touching.
        physics_steps: number of physics steps taken.
        warnings: MuJoCo warning counts by name, at the end.
    """

    times: list[float] = field(default_factory=list)
    positions: list[np.ndarray] = field(default_factory=list)
    clearances: list[float] = field(default_factory=list)
    min_clearance: float = float("inf")
    contact_onsets: list[tuple[float, int]] = field(default_factory=list)
    near_misses: list[tuple[float, int, float]] = field(default_factory=list)
    mismatches: list[tuple[float, bool, bool]] = field(default_factory=list)
    physics_steps: int = 0
    warnings: dict[str, int] = field(default_factory=dict)


class NavigationTask(control.Task):
    """Drive the disc robot to the goal among the scenario's obstacles.

    Observations (all in the world frame): ``position``, ``velocity``, ``goal``,
    ``time``, ``ray_ranges`` (12 x N, -1 for no hit), ``sector_ranges`` (12, ``inf``
    where nothing is sensed), ``sector_occupied`` (12, Vs from the rangefinders or from
    the paper's virtual sensors), and the prior map the perception mode gives:
    ``prior_centers`` (K x 2), ``prior_radii`` (K), ``prior_moving`` (K). Under
    ``perception = "all"`` the prior is every obstacle at this instant, and
    ``obstacle_positions`` (M x 2) is there too; otherwise nothing else about the
    obstacles is observed. Action: the planar velocity command (vx, vy),
    clipped to ``max_speed``. Reward: 1 once the goal is reached, else 0.
    """

    def __init__(self, scenario: Scenario, sensing: str | None = None,
                 near_miss: float = 0.05, stuck_window: float = 20.0) -> None:
        """Create the task.

        Args:
            scenario: the world.
            sensing: ``"rangefinder"`` or ``"geometric"`` (default: the scenario's).
            near_miss: clearance (m) under which an approach is logged as a near miss.
            stuck_window: seconds without progress toward the goal before ``stuck``.
        """
        self.scenario = scenario
        self.sensing = sensing or scenario.sensing_mode
        self.near_miss = near_miss
        self.stuck_window = stuck_window
        self.detect_limit = scenario.robot_radius + scenario.sensing_range
        self.outcome: str | None = None
        self.reason = ""
        self.first_collision_time: float | None = None
        self.log = EpisodeLog()

    # ------------------------------------------------------------------ hooks

    def _place_obstacles(self, physics: NavigationPhysics, t: float) -> None:
        k = int(round(t / self.scenario.timestep))
        if k < len(self._track):
            physics.set_obstacle_positions(self._track[k])
        else:
            physics.set_obstacle_positions(self.scenario.motion.positions(t))

    def _monitor(self, physics: NavigationPhysics) -> None:
        log = self.log
        t = physics.now()
        p = physics.robot_position()
        log.times.append(t)
        log.positions.append(p)
        log.physics_steps += 1
        clear = physics.clearances()
        if len(clear) == 0:
            log.clearances.append(float("inf"))
            self._check_goal(physics, p, t)
            return
        lowest = float(clear.min())
        log.clearances.append(lowest)
        if lowest < log.min_clearance:
            log.min_clearance = lowest
        touching = physics.robot_obstacle_contacts()
        mujoco_contact = touching.size > 0
        if mujoco_contact != (lowest < 0.0) and abs(lowest) > CONTACT_TOLERANCE:
            log.mismatches.append((t, mujoco_contact, lowest < 0.0))
        if lowest < self.near_miss or self._was_close.any():
            close = clear < self.near_miss
            for i in np.flatnonzero(close & ~self._was_close):
                if clear[i] >= 0.0:
                    log.near_misses.append((t, int(i), float(clear[i])))
            self._was_close = close
        if mujoco_contact or self._touching.size:
            for i in np.setdiff1d(touching, self._touching):
                log.contact_onsets.append((t, int(i)))
            self._touching = touching
        if mujoco_contact and self.outcome is None:
            self.outcome = "collision"
            self.first_collision_time = t
            self.reason = f"robot touched obstacles[{int(touching[0])}] at t = {t:.3f} s"
            physics.halt = True
            return
        self._check_goal(physics, p, t)

    def _check_goal(self, physics: NavigationPhysics, p: np.ndarray, t: float) -> None:
        dist = math.hypot(self._goal[0] - p[0], self._goal[1] - p[1])
        if dist <= self.scenario.goal_tolerance and self.outcome is None:
            self.outcome = "goal"
            physics.halt = True
            return
        if dist < self._best_dist - PROGRESS_EPS:
            self._best_dist = dist
            self._best_time = t
        elif t - self._best_time > self.stuck_window and self.outcome is None:
            self.outcome = "stuck"
            self.reason = (f"no progress toward the goal for {self.stuck_window:g} s "
                           f"(closest {self._best_dist:.2f} m)")
            physics.halt = True

    # ------------------------------------------------------------------ Task API

    def initialize_episode(self, physics: NavigationPhysics) -> None:
        """Put the robot at the start, at rest, and the obstacles at t = 0."""
        physics.data.qpos[:] = 0.0
        physics.data.qvel[:] = 0.0
        physics.data.ctrl[:] = 0.0
        physics.data.time = 0.0
        physics.halt = False
        self.outcome = None
        self.reason = ""
        self.first_collision_time = None
        self.log = EpisodeLog()
        self._touching = np.zeros(0, dtype=int)
        self._was_close = np.zeros(len(self.scenario.obstacles), dtype=bool)
        self._best_dist = float("inf")
        self._goal = (float(self.scenario.goal[0]), float(self.scenario.goal[1]))
        given = self.scenario.prior_obstacles()
        motion = self.scenario.motion
        self._prior_centers = motion.center0[given].copy()
        self._prior_radii = motion.radii[given].copy()
        self._prior_moving = motion.moving[given].copy()
        self._best_time = 0.0
        # The motion laws depend on time alone: evaluate them for every physics step of
        # the episode at once, vectorised over steps and obstacles.
        n_steps = int(np.ceil(self.scenario.time_limit / self.scenario.timestep)) + 2
        times = np.arange(n_steps) * self.scenario.timestep
        self._track = self.scenario.motion.track(times)
        physics.substep_before = self._place_obstacles
        physics.substep_after = self._monitor
        physics.settle()
        self._monitor(physics)

    def before_step(self, action: np.ndarray, physics: NavigationPhysics) -> None:
        """Apply the velocity command: non-finite values become 0, the speed is capped."""
        physics.halt = False
        v = np.asarray(action, dtype=float).reshape(2)
        v = np.where(np.isfinite(v), v, 0.0)
        speed = float(np.hypot(v[0], v[1]))
        if speed > self.scenario.max_speed:
            v = v * (self.scenario.max_speed / speed)
        physics.set_command(v)

    def after_step(self, physics: NavigationPhysics) -> None:
        """Nothing to do: the per-step monitor already updated the episode."""

    def sector_vector(self, physics: NavigationPhysics) -> tuple[np.ndarray, np.ndarray]:
        """Vs and the nearest range per sector, by the configured sensing.

        Returns:
            ``(occupied, ranges)``, both (12,).
        """
        if self.sensing == "geometric":
            return sector_vector_geometric(
                physics.robot_position(), physics.obstacle_positions(),
                physics.obstacle_radii, self.scenario.robot_radius,
                self.scenario.sensing_range)
        ranges = physics.sector_ranges(self.detect_limit)
        return np.isfinite(ranges), ranges

    def get_observation(self, physics: NavigationPhysics) -> collections.OrderedDict:
        """The observation dict (see the class docstring)."""
        occupied, ranges = self.sector_vector(physics)
        obs = collections.OrderedDict()
        obs["time"] = np.array(physics.data.time)
        obs["position"] = physics.robot_position()
        obs["velocity"] = physics.robot_velocity()
        obs["goal"] = self.scenario.goal.copy()
        obs["ray_ranges"] = physics.ray_ranges()
        obs["sector_ranges"] = ranges
        obs["sector_occupied"] = occupied
        if self.scenario.perception == "all":
            obs["prior_centers"] = physics.obstacle_positions().copy()
            obs["obstacle_positions"] = obs["prior_centers"]
        else:
            obs["prior_centers"] = self._prior_centers
        obs["prior_radii"] = self._prior_radii
        obs["prior_moving"] = self._prior_moving
        return obs

    def get_reward(self, physics: NavigationPhysics) -> float:
        """1 once the goal is reached, else 0."""
        return 1.0 if self.outcome == "goal" else 0.0

    def get_termination(self, physics: NavigationPhysics) -> float | None:
        """End the episode (discount 0) on goal, collision or stuck."""
        return 0.0 if self.outcome is not None else None

    def action_spec(self, physics: NavigationPhysics) -> specs.BoundedArray:
        """(vx, vy) in m/s, each within +-max_speed (the norm is capped too)."""
        s = self.scenario.max_speed
        return specs.BoundedArray((2,), np.float64, -s, s, name="velocity")

    def observation_spec(self, physics: NavigationPhysics) -> collections.OrderedDict:
        """Array specs of :meth:`get_observation`."""
        obs = self.get_observation(physics)
        return collections.OrderedDict(
            (k, specs.Array(np.shape(v), np.asarray(v).dtype, name=k)) for k, v in obs.items())

    def warnings(self, physics: NavigationPhysics) -> dict[str, int]:
        """MuJoCo's warning counters that are non-zero (``data.warning``)."""
        out = {}
        for i in range(mujoco.mjtWarning.mjNWARNING):
            n = int(physics.data.warning[i].number)
            if n:
                out[mujoco.mjtWarning(i).name] = n
        return out
