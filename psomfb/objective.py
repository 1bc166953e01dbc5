"""The multi-objective measure of the paper, eq. 1-6."""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from psomfb.geometry import wrap_angle


class Weights(NamedTuple):
    """The weights of eq. 4-6.

    Attributes:
        w1: weight of the distance objective f1 (eq. 4).
        w2: weight of the smoothness objective f2 (eq. 4), w1 + w2 = 1 (eq. 5).
        eps: the small epsilon of eq. 6.
    """

    w1: float
    w2: float
    eps: float


@numba.njit(cache=True)
def goal_bearing(current: np.ndarray, goal: np.ndarray) -> float:
    """theta_(wp(t), wp(N)) of eq. 3: the bearing of the goal from the current point.

    Args:
        current: (2,) current point wp(t).
        goal: (2,) goal point wp(N).

    Returns:
        The bearing (rad), by atan2.
    """
    return math.atan2(goal[1] - current[1], goal[0] - current[0])


@numba.njit(cache=True)
def goal_distance(x: float, y: float, goal: np.ndarray) -> float:
    """f1 of eq. 1: the distance from the candidate (x, y) to the goal.

    Args:
        x: candidate wp(t+1) x.
        y: candidate wp(t+1) y.
        goal: (2,) goal point wp(N).

    Returns:
        The distance.
    """
    dx, dy = x - goal[0], y - goal[1]
    return math.sqrt(dx * dx + dy * dy)


@numba.njit(cache=True)
def turn(current: np.ndarray, x: float, y: float, theta_goal: float) -> float:
    """f2 of eq. 3 for one step: the angle between (p -> candidate) and (p -> goal).

    atan2 rather than the paper's tan^-1 of a ratio, and the difference wrapped to
    [0, pi].

    Args:
        current: (2,) current point p = wp(t).
        x: candidate wp(t+1) x.
        y: candidate wp(t+1) y.
        theta_goal: :func:`goal_bearing` of ``current`` and the goal.

    Returns:
        The absolute angle difference in [0, pi].
    """
    return abs(wrap_angle(math.atan2(y - current[1], x - current[0]) - theta_goal))


@numba.njit(cache=True)
def candidate_fitness(current: np.ndarray, x: float, y: float, goal: np.ndarray,
                      theta_goal: float, weights: Weights) -> float:
    """Eq. 6 for one candidate next point (x, y): ``1 / (w1 f1 + w2 f2 + eps)``.

    Args:
        current: (2,) current point wp(t).
        x: candidate wp(t+1) x.
        y: candidate wp(t+1) y.
        goal: (2,) goal point wp(N).
        theta_goal: :func:`goal_bearing` of ``current`` and ``goal``.
        weights: w1, w2 and eps.

    Returns:
        The fitness; larger is better.
    """
    f1 = goal_distance(x, y, goal)  # eq. 1
    f2 = turn(current, x, y, theta_goal)  # eq. 3, one step
    return 1.0 / (weights.w1 * f1 + weights.w2 * f2 + weights.eps)  # eq. 4, 6


@numba.njit(cache=True)
def _fitnesses(current: np.ndarray, points: np.ndarray, goal: np.ndarray,
               weights: Weights) -> np.ndarray:
    theta_goal = goal_bearing(current, goal)
    out = np.empty(len(points))
    for i in range(len(points)):
        out[i] = candidate_fitness(current, points[i, 0], points[i, 1], goal, theta_goal,
                                   weights)
    return out


def fitness(
    current: np.ndarray,
    candidates: np.ndarray,
    goal: np.ndarray,
    w1: float,
    w2: float,
    eps: float = 0.001,
) -> np.ndarray:
    """Fitness of eq. 6 (:func:`candidate_fitness`) of each candidate.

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
    return _fitnesses(np.ascontiguousarray(current, dtype=float).reshape(2),
                      np.ascontiguousarray(candidates, dtype=float).reshape(-1, 2),
                      np.ascontiguousarray(goal, dtype=float).reshape(2),
                      Weights(float(w1), float(w2), float(eps)))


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
