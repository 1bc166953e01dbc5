"""The multi-objective measure of the paper, eq. 1-6."""

from __future__ import annotations

import numpy as np

from psomfb.geometry import row_norms, wrap_angle


def distance_to_goal(candidates: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """f1 of eq. 1: Euclidean distance from each candidate next point to the goal.

    Args:
        candidates: (N, 2) candidate next points.
        goal: (2,) goal point GP.

    Returns:
        (N,) distances.
    """
    return row_norms(candidates - goal)


def heading_error(current: np.ndarray, candidates: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """f2 of eq. 3 for one step: angle between (p -> candidate) and (p -> goal).

    Uses atan2 rather than the paper's tan^-1 of a ratio, and wraps to [0, pi].

    Args:
        current: (2,) current point p = wp(t).
        candidates: (N, 2) candidate next points wp(t+1).
        goal: (2,) goal point wp(N).

    Returns:
        (N,) absolute angle differences in [0, pi].
    """
    step = candidates - current
    to_goal = goal - current
    theta_step = np.arctan2(step[..., 1], step[..., 0])
    theta_goal = np.arctan2(to_goal[1], to_goal[0])
    return np.abs(wrap_angle(theta_step - theta_goal))


def fitness(
    current: np.ndarray,
    candidates: np.ndarray,
    goal: np.ndarray,
    w1: float,
    w2: float,
    eps: float = 0.001,
) -> np.ndarray:
    """Fitness of eq. 6: ``1 / (w1 f1 + w2 f2 + eps)``, with f from eq. 4.

    Args:
        current: (2,) current point.
        candidates: (N, 2) candidate next points.
        goal: (2,) goal point.
        w1: weight of the distance objective (eq. 4).
        w2: weight of the smoothness objective (eq. 4), w1 + w2 = 1 (eq. 5).
        eps: the small epsilon of eq. 6.

    Returns:
        (N,) fitness values; larger is better.
    """
    f1 = distance_to_goal(candidates, goal)  # eq. 1
    f2 = heading_error(current, candidates, goal)  # eq. 3, one step
    return 1.0 / (w1 * f1 + w2 * f2 + eps)  # eq. 4, 6


def path_length(points: np.ndarray) -> float:
    """Shortest Path Length of eq. 2: the sum of the segment lengths of a polyline.

    Args:
        points: (K, 2) vertices in order.

    Returns:
        The length in metres (0 for fewer than two points).
    """
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def path_fitness(length: float, eps: float = 0.001) -> float:
    """A path's fitness as Tables 4 and 7 report it: ``1 / (length + eps)``.

    Args:
        length: path length in metres.
        eps: the epsilon of eq. 6.

    Returns:
        The fitness (14.786 m gives 0.06763).
    """
    return 1.0 / (length + eps)
