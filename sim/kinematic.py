"""The loop's second backend: Algorithm 3 with ideal kinematics and virtual sensors.

The robot's centre moves exactly as commanded each control period; obstacles follow
the scenario's motion laws; Vs comes from the paper's virtual sensors (eq. 27-29).
This is the paper's own simulation, and the reference the MuJoCo runs are held to.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from psomfb.navigator import Observation
from psomfb.objective import path_length
from psomfb.oda import sector_vector_geometric
from sim.navigation import navigator_for
from world.scenario import Scenario


@dataclass
class KinematicRun:
    """Result of a geometric run.

    Attributes:
        outcome: ``goal``, ``collision``, ``timeout`` or ``stuck``.
        trajectory: (K, 3) rows ``[t, x, y]``, one per control tick.
        planned_path: (W, 2) start, then every waypoint chosen.
        path_length: length of the executed trajectory (m).
        min_clearance: smallest surface-to-surface robot-obstacle distance (m).
        planning_time: wall seconds spent in the planner.
        wall_time: wall seconds of the whole run.
        modes: the navigator's mode at each tick.
        plan_times: wall seconds of each call of the planner.
    """

    outcome: str
    trajectory: np.ndarray
    planned_path: np.ndarray
    path_length: float
    min_clearance: float
    planning_time: float
    wall_time: float
    modes: list[str]
    plan_times: list[float]


def run_kinematic(scenario: Scenario, seed: int | None = None,
                  stall_ticks: int = 60, stuck_window: float = 20.0) -> KinematicRun:
    """Run Algorithm 3 on a scenario with ideal kinematics and virtual sensors.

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
    rng = np.random.default_rng(scenario.seed if seed is None else seed)
    nav = navigator_for(scenario, rng)
    motion = scenario.motion
    p = scenario.start.astype(float).copy()
    dt = scenario.control_period
    n_ticks = int(round(scenario.time_limit / dt))
    rows = [(0.0, p[0], p[1])]
    modes: list[str] = []
    min_clear = np.inf
    outcome = "timeout"
    best, best_t = np.inf, 0.0
    for k in range(n_ticks):
        t = k * dt
        centers = motion.positions(t)
        if len(centers):
            gaps = np.linalg.norm(centers - p, axis=1) - motion.radii - scenario.robot_radius
            min_clear = min(min_clear, float(gaps.min()))
            if gaps.min() < 0.0:
                outcome = "collision"
                break
        vs, ranges = sector_vector_geometric(p, centers, motion.radii, scenario.robot_radius,
                                             scenario.sensing_range)
        obs = Observation(t, p.copy(), scenario.goal, centers, motion.radii, motion.moving,
                          vs, ranges)
        cmd = nav.act(obs)
        modes.append(nav.last.mode)
        if nav.last.mode == "goal":
            outcome = "goal"
            break
        if nav.failed_plans >= stall_ticks:
            outcome = "stuck"
            break
        dist = float(np.linalg.norm(scenario.goal - p))
        if dist < best - 0.05:
            best, best_t = dist, t
        elif t - best_t > stuck_window:
            outcome = "stuck"
            break
        p = p + cmd.as_array() * dt
        rows.append((t + dt, p[0], p[1]))
    traj = np.array(rows)
    return KinematicRun(
        outcome=outcome,
        trajectory=traj,
        planned_path=np.array(nav.planned_path),
        path_length=path_length(traj[:, 1:]),
        min_clearance=float(min_clear),
        planning_time=nav.planning_time,
        wall_time=time.perf_counter() - t0,
        modes=modes,
        plan_times=list(nav.plan_times),
    )
