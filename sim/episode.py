"""One closed-loop episode: a backend + the navigator -> the run summary.

:func:`run_loop` is the one episode loop. Its backends: MuJoCo (:class:`NavigationEnvironment`,
dm_control's ``Environment`` of :class:`~sim.task.NavigationTask`) and the kinematic one
(:class:`sim.kinematic.KinematicEnvironment`); both satisfy :class:`Backend`.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from dm_control.rl import control

from psomfb.navigator import Navigator, Observation
from sim.navigation import hand_truth, navigator_for, robot_observation
from sim.outputs import StreamedRows
from sim.physics import NavigationPhysics
from sim.scene import scene_xml
from sim.task import NavigationTask
from sim.tracking_report import TrackingLog
from world.scenario import Scenario

SCHEMA = 1
#: Consecutive control ticks with no feasible waypoint before the episode is "stuck".
STALL_SECONDS = 3.0


class Backend(Protocol):
    """What the episode loop steps: a world the robot observes and commands."""

    def reset_robot(self) -> Observation:
        """Start the episode; return the robot's first observation."""

    def step_robot(self, action: np.ndarray) -> tuple[Observation, bool]:
        """One control period under ``action``; the observation and whether it ended."""

    def true_obstacles(self) -> np.ndarray:
        """(M, 2) the obstacles' true centres now (for the truth channel only)."""

    def true_velocities(self) -> np.ndarray:
        """(M, 2) the obstacles' true velocities now (for the tracking report only)."""

    def steps_taken(self) -> int:
        """Samples (physics steps) taken so far."""

    def observation_dict(self) -> dict[str, Any]:
        """The last observation as the backend's dict (dm_env's keys)."""

    def ending(self) -> tuple[str | None, str]:
        """The outcome the backend decided (None: none yet), and its reason."""


class TickListener(Protocol):
    """Receives every control tick (the Rerun recorder is one)."""

    def tick(self, episode: Episode, observation: dict[str, Any], navigator: Navigator,
             command: np.ndarray, step_start: int) -> None:
        """Called after the navigator decided and the physics stepped."""


class NavigationEnvironment(control.Environment):
    """dm_control's ``Environment`` of a navigation task, with the episode loop's own step.

    :meth:`step` is dm_control's (a ``dm_env.TimeStep`` of the observation dict).
    :meth:`step_robot` takes the same step and gives the robot's
    :class:`~psomfb.navigator.Observation` instead, built from the same readings
    without the dict: the loop of :func:`run_loop`.
    """

    def reset_robot(self) -> Observation:
        """dm_control's :meth:`reset`, returning what the robot observes.

        Returns:
            The first observation, made from the reset's dict.
        """
        return robot_observation(self.reset().observation)

    def true_obstacles(self) -> np.ndarray:
        """(M, 2) the obstacles' centres as the bodies stand now."""
        return self._physics.obstacle_positions()

    def true_velocities(self) -> np.ndarray:
        """(M, 2) the obstacles' velocities as MuJoCo holds them now."""
        return self._physics.obstacle_velocities()

    def steps_taken(self) -> int:
        """Physics steps the task has monitored so far."""
        return self._task.log.physics_steps

    def observation_dict(self) -> dict[str, Any]:
        """The observation dict of the last readings (no new reading, no draw)."""
        return self._task.observation_dict()

    def ending(self) -> tuple[str | None, str]:
        """The task's outcome (None while running) and its reason."""
        return self._task.outcome, self._task.reason

    def step_robot(self, action: np.ndarray) -> tuple[Observation, bool]:
        """One control period, as :meth:`step`, returning what the robot observes.

        Args:
            action: the velocity command.

        Returns:
            ``(observation, last)``: ``last`` as ``TimeStep.last()`` of :meth:`step`.
        """
        if self._reset_next_step:
            raise RuntimeError("the episode has ended: reset() starts the next one")
        task, physics = self._task, self._physics
        task.before_step(action, physics)
        physics.step(self._n_sub_steps)
        task.after_step(physics)
        observation = task.robot_observation(physics)
        self._step_count += 1
        last = (self._step_count >= self._step_limit
                or task.get_termination(physics) is not None)
        self._reset_next_step = last
        return observation, last


def _sampled(read: Any, n: int, every: int, size: int) -> Iterator[np.ndarray]:
    """Rows ``0 .. n - 1`` of ``read(lo, hi)``, block by block: every ``every``-th and the last.

    Args:
        read: ``read(lo, hi)`` gives rows ``lo .. hi - 1`` as an array.
        n: rows in all.
        every: keep the rows whose index is a multiple of this, and the last row.
        size: rows read at a time.

    Yields:
        The rows kept, in consecutive blocks (new arrays).
    """
    every = max(1, int(every))
    for lo in range(0, n, size):
        rows = read(lo, min(lo + size, n))
        block = rows[(-lo) % every::every]
        if lo + len(rows) == n and (n - 1) % every:
            block = np.concatenate([block, rows[-1:]])
        yield np.array(block)


def make_environment(scenario: Scenario, sensing: str | None = None
                     ) -> tuple[NavigationEnvironment, NavigationTask]:
    """Build the dm_control environment of a scenario.

    Args:
        scenario: the world.
        sensing: ``"rangefinder"`` or ``"geometric"`` (default: the scenario's).

    Returns:
        ``(env, task)``: a ``control.Environment`` whose step is one control period.
    """
    physics = NavigationPhysics.from_xml_string(scene_xml(scenario))
    task = NavigationTask(scenario, sensing)
    n_sub = max(1, int(round(scenario.control_period / scenario.timestep)))
    env = NavigationEnvironment(physics, task, time_limit=scenario.time_limit,
                                n_sub_steps=n_sub, flat_observation=False)
    return env, task


@dataclass
class Episode:
    """A finished (or running) episode and its summary fields."""

    scenario: Scenario
    planner: str
    seed: int
    env: Backend
    task: NavigationTask | None
    navigator: Navigator
    wall_time: float = 0.0
    planning_time: float = 0.0
    #: The part of ``wall_time`` numba spent compiling kernels (first use; 0 once cached).
    compile_time: float = 0.0
    ticks: int = 0
    outcome: str = "timeout"
    reason: str = ""
    tracking: TrackingLog | None = None
    #: Ticks with no feasible waypoint before "stuck" (None: ``STALL_SECONDS``).
    stall_ticks: int | None = None

    @property
    def physics(self) -> NavigationPhysics:
        """The environment's physics."""
        return self.env.physics

    def trajectory(self, every: int = 1) -> np.ndarray:
        """(K, 3) ``[t, x, y]`` of every physics step so far, from t = 0.

        Read back from the task's samples (from the spill file of a long episode,
        :class:`sim.task.Track`): the array is made when asked for.

        Args:
            every: keep every this many steps only (the first and the last always).

        Returns:
            The samples, a new array.
        """
        blocks = list(self.trajectory_blocks(every))
        return np.concatenate(blocks) if blocks else np.zeros((0, 3))

    def trajectory_blocks(self, every: int = 1, size: int = 1 << 15) -> Iterator[np.ndarray]:
        """The trajectory of :meth:`trajectory` in consecutive blocks (memory: one block).

        Args:
            every: keep the steps whose index is a multiple of this, and the last step.
            size: steps read at a time.

        Yields:
            (k, 3) ``[t, x, y]`` rows, in order.
        """
        track = self.task.log.track
        return _sampled(lambda lo, hi: track.read(lo, hi)[:, :3], len(track), every, size)

    def obstacle_blocks(self, index: int, every: int = 1, size: int = 1 << 15
                        ) -> Iterator[np.ndarray]:
        """One logged obstacle's centres in consecutive blocks (memory: one block).

        Args:
            index: the obstacle's index in the file (one of ``task.free_obstacles``).
            every: keep the steps whose index is a multiple of this, and the last step.
            size: steps read at a time.

        Yields:
            (k, 3) ``[t, x, y]`` rows at the trajectory's times, in order.
        """
        log = self.task.log
        j = 2 * int(np.flatnonzero(self.task.free_obstacles == index)[0])

        def rows(lo: int, hi: int) -> np.ndarray:
            return np.column_stack((log.track.read(lo, hi)[:, 0],
                                    log.free_track.read(lo, hi)[:, j:j + 2]))

        return _sampled(rows, len(log.free_track), every, size)

    def obstacle_trajectories(self, every: int = 1) -> dict[int, np.ndarray]:
        """The centres of the obstacles whose law has no closed form, every physics step.

        ``random-walk`` and ``pedestrian`` obstacles (``motion.closed_form`` False):
        anyone can re-check the collision rule from these and :meth:`trajectory`.

        Args:
            every: keep every this many steps only (the first and the last always), as
                :meth:`trajectory` does.

        Returns:
            Obstacle index -> (K, 3) rows ``[t, x, y]`` at the trajectory's times.
        """
        if self.task.log.free_track is None:
            return {}
        return {int(i): np.concatenate(list(self.obstacle_blocks(int(i), every)) or
                                       [np.zeros((0, 3))])
                for i in self.task.free_obstacles}

    def summary(self, trajectory: bool | str = True, every: int = 1) -> dict[str, Any]:
        """The run summary (``docs/summary.md``).

        Args:
            trajectory: include the ``trajectory`` list (every physics step's
                ``[t, x, y]``); sweeps that keep only the figures leave it out (False),
                and :meth:`trajectory` gives it as an array. ``"stream"``: the field is a
                :class:`sim.outputs.StreamedRows` of :meth:`trajectory_blocks`, written
                block by block by :func:`sim.outputs.write_json_atomic` (a long
                episode's trajectory is never one Python list).
            every: keep every this many physics steps of the trajectory (the first and
                the last always); 1: all of them (the contract's summary).

        Returns:
            The summary's fields.
        """
        log = self.task.log
        track = log.track
        last = track.read(len(track) - 1, len(track))
        sim_time = float(last[0, 0]) if len(last) else 0.0
        planned = [list(map(float, p)) for p in self.navigator.planned_path]
        swept = set(log.swept_onsets)
        length = track.path_length()
        rest = (float(np.linalg.norm(self.scenario.goal - last[0, 1:3])) if len(last)
                else 0.0)
        if trajectory == "stream":
            rows: Any = StreamedRows(functools.partial(self.trajectory_blocks, every))
        elif trajectory:
            rows = self.trajectory(every).tolist()
        else:
            rows = None
        out = {
            "schema": SCHEMA,
            "scenario": self.scenario.name,
            "planner": self.planner,
            "seed": self.seed,
            "outcome": self.outcome,
            "reason": self.reason,
            "reached_goal": self.outcome == "goal",
            "collisions": len(log.contact_onsets),
            "first_collision_time": self.task.first_collision_time,
            "min_clearance": None if not np.isfinite(log.min_clearance) else log.min_clearance,
            "path_length": length,
            "planned_path": planned,
            "sim_time": sim_time,
            "wall_time": self.wall_time,
            "planning_time": self.planning_time,
            "trajectory": rows,
            "compile_time": self.compile_time,
            # extensions
            "sensing": self.task.sensing,
            "perception": self.scenario.perception,
            "profile": self.scenario.profile,
            "realism": dict(self.scenario.realism.__dict__),
            "swept_min_clearance": (None if not np.isfinite(log.swept_min_clearance)
                                    else log.swept_min_clearance),
            "contact_time": log.contact_time,
            "max_penetration": log.max_penetration,
            "peak_contact_force": log.peak_contact_force,
            "length_to_goal": length + rest,
            "tracking": None if self.tracking is None else self.tracking.report(),
            "physics_steps": log.physics_steps,
            "control_ticks": self.ticks,
            "real_time_factor": sim_time / self.wall_time if self.wall_time > 0 else None,
            "collision_events": [{"time": t, "obstacle": i,
                                  "kind": "swept" if (t, i) in swept else "contact"}
                                 for t, i in log.contact_onsets],
            "near_misses": [{"time": t, "obstacle": i, "clearance": c,
                             "min_clearance": log.near_miss_min(k)}
                            for k, (t, i, c) in enumerate(log.near_misses)],
            "contact_mismatches": len(log.mismatches),
            "fitness_evaluations": self.navigator.evaluations,
            "plans": self.navigator.plans,
            "mean_chosen_fitness": (float(np.mean(self.navigator.chosen_fitness))
                                    if self.navigator.chosen_fitness else None),
            "mujoco_warnings": self.task.warnings(self.physics),
            "localisation_error_mean": (log.estimate_error_sum / log.estimate_ticks
                                        if log.estimate_ticks else 0.0),
            "localisation_error_max": log.estimate_error_max,
            "pedestrian_min_clearance": (log.people_min_clearance
                                         if np.isfinite(log.people_min_clearance) else None),
            "discomfort_share": (log.discomfort_steps / log.physics_steps
                                 if len(self.task.pedestrians) and log.physics_steps else None),
        }
        if trajectory == "stream":
            out["obstacle_trajectories"] = {
                str(i): StreamedRows(functools.partial(self.obstacle_blocks, int(i), every))
                for i in (self.task.free_obstacles if self.task.log.free_track is not None
                          else ())}
        elif trajectory:
            out["obstacle_trajectories"] = {
                str(i): rows.tolist() for i, rows in self.obstacle_trajectories(every).items()}
        else:
            del out["trajectory"]
        return out


def start_episode(scenario: Scenario, seed: int | None = None, planner: str | None = None,
                  sensing: str | None = None, perception: str | None = None) -> Episode:
    """Build the environment and the navigator, reset both.

    Args:
        scenario: the world.
        seed: planner seed (default: the scenario's).
        planner: planner name (default: the scenario's).
        sensing: sensing mode (default: the scenario's).
        perception: ``[perception] prior`` (default: the scenario's).

    Returns:
        The episode, at t = 0.
    """
    scenario = scenario.with_planner(planner, seed, perception)
    env, task = make_environment(scenario, sensing)
    navigator = navigator_for(scenario, np.random.default_rng(scenario.seed))
    tracking = None
    if scenario.perception != "all":
        tracking = TrackingLog(~scenario.prior_obstacles(), scenario.motion,
                               scenario.max_range)
    return Episode(scenario, scenario.planner.algorithm, scenario.seed, env, task, navigator,
                   tracking=tracking)


def run_episode(scenario: Scenario, seed: int | None = None, planner: str | None = None,
                sensing: str | None = None, listener: TickListener | None = None,
                perception: str | None = None) -> Episode:
    """Run one episode of the closed loop in MuJoCo until it ends.

    Args:
        scenario: the world.
        seed: planner seed (default: the scenario's).
        planner: planner name (default: the scenario's).
        sensing: sensing mode (default: the scenario's).
        listener: called on every control tick (for recording).
        perception: ``[perception] prior`` (default: the scenario's).

    Returns:
        The finished episode; ``episode.summary()`` is the run summary.
    """
    episode = start_episode(scenario, seed, planner, sensing, perception)
    run_loop(episode, listener)
    return episode


def run_loop(episode: Episode, listener: TickListener | None = None) -> None:
    """Step an episode to its end, updating its outcome, timings and counters.

    Each tick: the truth to an oracle planner, the navigator's command, the tracking
    note, the stall rule (no feasible waypoint for ``STALL_SECONDS``), one control
    period of the backend, the listener. The backend decides the other outcomes.

    Args:
        episode: a freshly started episode (either backend).
        listener: called on every control tick.
    """
    env, nav, scenario = episode.env, episode.navigator, episode.scenario
    stall_ticks = episode.stall_ticks
    if stall_ticks is None:
        stall_ticks = int(round(STALL_SECONDS / scenario.control_period))
    people = bool(scenario.motion.pedestrian.any())  # velocities without a law
    # numba compiles a kernel on its first call when no cached copy can be loaded (a
    # fresh install's first run): that time is in wall_time, and measured apart
    from numba.core import event as numba_event

    compiling = numba_event.TimingListener()
    numba_event.register("numba:compile", compiling)
    t0 = time.perf_counter()
    try:
        obs = env.reset_robot()
        while True:
            truth = env.true_obstacles()
            hand_truth(nav, scenario, truth)
            command = nav.act(obs).as_array()
            if episode.tracking is not None:
                sensed = getattr(nav.world, "sensed", None)
                if sensed is not None:
                    episode.tracking.note(obs.time, obs.position, sensed, truth,
                                          getattr(nav.world, "sensed_fixes", None),
                                          env.true_velocities() if people else None)
            if nav.failed_plans >= stall_ticks:
                episode.outcome = "stuck"
                episode.reason = (f"the planner found no feasible waypoint for "
                                  f"{stall_ticks * scenario.control_period:g} s")
                break
            step_start = env.steps_taken()
            obs, last = env.step_robot(command)
            episode.ticks += 1
            if listener is not None:  # it is given dm_env's dict of the same readings
                listener.tick(episode, env.observation_dict(), nav, command, step_start)
            if last:
                outcome, reason = env.ending()
                episode.outcome = outcome or "timeout"
                episode.reason = reason or (
                    f"time limit of {scenario.time_limit:g} s reached"
                    if episode.outcome == "timeout" else "")
                break
    finally:
        episode.wall_time = time.perf_counter() - t0
        numba_event.unregister("numba:compile", compiling)
        episode.compile_time = compiling.duration if compiling.done else 0.0
        episode.planning_time = nav.planning_time
