"""The loop's second backend: Algorithm 3 with ideal kinematics and virtual sensors.

The robot's centre moves exactly as commanded each control period; obstacles follow
the scenario's motion laws; Vs comes from the paper's virtual sensors (eq. 27-29).
This is the paper's own simulation, and the reference the MuJoCo runs are held to.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from psomfb.objective import path_length
from psomfb.oda import sector_vector_geometric
from psomfb.sectors import N_SECTORS, ray_bearings
from sim.navigation import hand_truth, navigator_for, robot_observation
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
    given = scenario.prior_obstacles()
    b = ray_bearings(scenario.rays_per_sector).ravel()
    directions = np.stack([np.cos(b), np.sin(b)], axis=1)
    p = scenario.start.astype(float).copy()
    v = np.zeros(2)
    segments: list[tuple[np.ndarray, np.ndarray]] = []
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
        rays = cast_rays(p, directions, centers, motion.radii, scenario.max_range)
        prior = centers if scenario.perception == "all" else motion.center0
        obs = robot_observation({
            "time": t, "position": p.copy(), "velocity": v, "goal": scenario.goal,
            "prior_centers": prior[given], "prior_radii": motion.radii[given],
            "prior_moving": motion.moving[given], "sector_occupied": vs,
            "sector_ranges": ranges, "ray_ranges": rays.reshape(N_SECTORS, -1)})
        hand_truth(nav, scenario, centers)
        cmd = nav.act(obs)
        modes.append(nav.last.mode)
        choice = nav.last.choice
        if choice is not None and choice.point is not None:
            segments.append((p.copy(), choice.point.copy()))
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
        v = cmd.as_array()
        p = p + v * dt
        rows.append((t + dt, p[0], p[1]))
    traj = np.array(rows)
    return KinematicRun(
        outcome=outcome,
        trajectory=traj,
        planned_path=np.array(nav.planned_path),
        path_length=path_length(traj[:, 1:]),
        length_to_goal=path_length(traj[:, 1:]) + float(np.linalg.norm(scenario.goal
                                                                       - traj[-1, 1:])),
        min_clearance=float(min_clear),
        planning_time=nav.planning_time,
        wall_time=time.perf_counter() - t0,
        modes=modes,
        plan_times=list(nav.plan_times),
        plan_segments=np.array(segments).reshape(-1, 2, 2),
    )
