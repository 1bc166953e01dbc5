"""How well the robot's perception tracked the obstacles, judged as the episode runs.

Each control tick the testbed judges what the navigator's world model had sensed (the
obstacles not on its prior map) against the truth, keeping only running figures; at
the end it reports detection delays and the tracks' position and velocity errors.
Nothing here is fed back to the planner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numba
import numpy as np

from psomfb.navigator import ObstacleMap
from world.motion import ObstacleMotion

#: A sensed obstacle counts as seeing the true one whose centre is within its radius + this.
MATCH_DISTANCE = 0.3


class Truth(NamedTuple):
    """The obstacles not given, as they are at the tick judged.

    Attributes:
        centres: (U, 2) their true centres, U >= 1.
        velocities: (U, 2) their true velocities.
        radii: (U,) their radii.
    """

    centres: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray


class Judged(NamedTuple):
    """What the ticks judged so far came to: the tracking log's whole state (O(U)).

    Attributes:
        in_range_at: (U,) per true obstacle the first time within ``max_range`` of the
            robot's centre (surface distance; nan: not yet).
        detected_at: (U,) the first time a sensed obstacle matched it (nan: not yet).
        figures: (6,) the matches' centre distances (sum, count, max) and the velocity
            errors of matches of tracks with ``window`` fixes (sum, count, max).
    """

    in_range_at: np.ndarray
    detected_at: np.ndarray
    figures: np.ndarray


#: Rows of :attr:`Judged.figures`.
GAP_SUM, GAP_COUNT, GAP_MAX, ERROR_SUM, ERROR_COUNT, ERROR_MAX = range(6)


def new_judged(u: int) -> Judged:
    """The state before any tick: nothing in range, nothing matched.

    Args:
        u: the true obstacles not given.

    Returns:
        A fresh :class:`Judged`.
    """
    figures = np.zeros(6)
    figures[GAP_MAX] = figures[ERROR_MAX] = -np.inf
    return Judged(np.full(u, np.nan), np.full(u, np.nan), figures)


@numba.njit(cache=True)
def _judge(judged: Judged, t: float, robot: np.ndarray, sensed: np.ndarray,
           velocities: np.ndarray, fixes: np.ndarray, truth: Truth, max_range: float,
           window: int) -> None:
    """One noted tick, judged into ``judged`` (in place): see :meth:`TrackingLog.report`.

    Args:
        judged: the state so far (updated).
        t: the tick's time (s).
        robot: (2,) the robot's centre.
        sensed: (S, 2) the sensed centres.
        velocities: (S, 2) their estimated velocities.
        fixes: (S,) fixes behind each.
        truth: the true obstacles not given, now.
        max_range: the rangefinders' cutoff (m).
        window: fixes a track needs before its velocity is judged.
    """
    in_range_at, detected_at, figures = judged.in_range_at, judged.detected_at, judged.figures
    centres, true_velocities, radii = truth.centres, truth.velocities, truth.radii
    u = len(radii)
    for j in range(u):
        if np.isnan(in_range_at[j]):
            dx, dy = centres[j, 0] - robot[0], centres[j, 1] - robot[1]
            if math.sqrt(dx * dx + dy * dy) - radii[j] <= max_range:
                in_range_at[j] = t
    for s in range(len(sensed)):
        # the nearest true obstacle, if near enough to be seeing it (others are
        # phantoms, or two obstacles seen as one)
        best, nearest = np.inf, 0
        for j in range(u):
            dx, dy = sensed[s, 0] - centres[j, 0], sensed[s, 1] - centres[j, 1]
            d = math.sqrt(dx * dx + dy * dy)
            if d < best:
                best, nearest = d, j
        if best > radii[nearest] + MATCH_DISTANCE:
            continue
        if np.isnan(detected_at[nearest]):
            detected_at[nearest] = t
        figures[GAP_SUM] += best
        figures[GAP_COUNT] += 1.0
        figures[GAP_MAX] = max(figures[GAP_MAX], best)
        if fixes[s] >= window:
            ex = velocities[s, 0] - true_velocities[nearest, 0]
            ey = velocities[s, 1] - true_velocities[nearest, 1]
            error = math.sqrt(ex * ex + ey * ey)
            figures[ERROR_SUM] += error
            figures[ERROR_COUNT] += 1.0
            figures[ERROR_MAX] = max(figures[ERROR_MAX], error)


@dataclass
class TrackingLog:
    """Each tick's belief judged against the truth, for the obstacles the robot was not given.

    A tick is judged when it is noted (:func:`_judge`): what is held is O(obstacles),
    whatever the episode's length; :meth:`report` turns it into the figures.

    Attributes:
        unknown: (M,) True for the obstacles not on the prior map.
        motion: the obstacles' motion laws (their true velocities).
        max_range: the rangefinders' cutoff (m).
        window: fixes a track needs before its velocity is judged.
    """

    unknown: np.ndarray
    motion: ObstacleMotion
    max_range: float
    window: int = 6
    _report: dict[str, Any] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        idx = self._idx = np.flatnonzero(self.unknown)
        motion = self.motion
        self._radii = np.ascontiguousarray(motion.radii[idx], dtype=float)
        self.judged = new_judged(len(idx))
        # the motion laws' velocity terms of the obstacles judged (velocity_now)
        self._phase0, self._omega = motion.phase0[idx], motion.omega[idx]
        self._turn = (motion.orbit_radius * motion.omega)[idx][:, None]
        self._circular = motion.circular[idx][:, None]
        self._lin = np.ascontiguousarray(motion.lin_vel[idx])

    def velocity_now(self, t: float) -> np.ndarray:
        """(U, 2) the true velocities of the obstacles judged at time t.

        ``motion.velocities_at([t])[0, unknown]`` with the same operations element by
        element (the same floats), without its batch machinery (a tenth of the time).

        Args:
            t: simulated time (s).

        Returns:
            A new contiguous array.
        """
        if not self.motion.any_circular:
            return self._lin.copy()
        a = self._phase0 + self._omega * t
        circ = self._turn * np.stack((-np.sin(a), np.cos(a)), axis=-1)
        return np.ascontiguousarray(np.where(self._circular, circ, self._lin))

    def note(self, t: float, robot: np.ndarray, sensed: ObstacleMap, true_centers: np.ndarray,
             fixes: np.ndarray | None = None) -> None:
        """Judge one tick's sensed obstacles against the truth.

        Args:
            t: time (s).
            robot: (2,) the robot's centre.
            sensed: the world model's sensed obstacles (not the prior).
            true_centers: (M, 2) the obstacles' true centres.
            fixes: (S,) number of fixes behind each sensed obstacle (None: all enough).
        """
        if not len(self._idx):
            return
        t = float(t)
        centres = np.ascontiguousarray(sensed.centers, dtype=float).reshape(-1, 2)
        if fixes is None:
            fixes = np.full(len(centres), self.window, np.int64)
        # the true velocities are read only for sensed obstacles
        truth = Truth(
            centres=np.ascontiguousarray(np.asarray(true_centers, dtype=float)[self._idx]),
            velocities=self.velocity_now(t) if len(centres) else self._lin,
            radii=self._radii)
        _judge(self.judged, t, np.ascontiguousarray(robot, dtype=float), centres,
               np.ascontiguousarray(sensed.velocities, dtype=float).reshape(-1, 2),
               np.ascontiguousarray(fixes, dtype=np.int64), truth, self.max_range, self.window)
        self._report = None

    def report(self) -> dict[str, Any]:
        """The summary's ``tracking`` figures.

        A sensed obstacle matches the true obstacle nearest its centre if that centre is
        within the true radius + ``MATCH_DISTANCE``; its position error is the centre
        distance, and once its track has ``window`` fixes its velocity error is the
        distance of its estimate from the true velocity then.

        Returns:
            ``obstacles_in_range``, ``detected``, ``detection_delay_mean`` /
            ``_max`` (s from first within ``max_range`` to first sensed),
            ``position_error_mean`` / ``_max`` (m) and ``velocity_error_mean`` / ``_max``
            (m/s) over every tick a track matched a true obstacle; None where there is
            nothing to measure. The means are running sums over the count (summed in
            tick order, not NumPy's pairwise order: the last bits may differ from a mean
            of all the values at once).
        """
        if self._report is None:
            self._report = self._judged()
        return dict(self._report)

    def _judged(self) -> dict[str, Any]:
        in_range, detected, figures = self.judged
        seen = ~np.isnan(in_range)
        # in the order the obstacles came within range (ties by index)
        first = np.lexsort((np.arange(len(in_range)), in_range))
        delays = [max(float(detected[i] - in_range[i]), 0.0) for i in first
                  if seen[i] and not np.isnan(detected[i])]

        def stat(values: list[float], fn: Any) -> float | None:
            return float(fn(values)) if len(values) else None

        def mean(total: int, count: int) -> float | None:
            return float(figures[total] / figures[count]) if figures[count] else None

        def most(value: int, count: int) -> float | None:
            return float(figures[value]) if figures[count] else None

        return {
            "obstacles_in_range": int(seen.sum()),
            "detected": int((~np.isnan(detected)).sum()),
            "detection_delay_mean": stat(delays, np.mean),
            "detection_delay_max": stat(delays, np.max),
            "position_error_mean": mean(GAP_SUM, GAP_COUNT),
            "position_error_max": most(GAP_MAX, GAP_COUNT),
            "velocity_error_mean": mean(ERROR_SUM, ERROR_COUNT),
            "velocity_error_max": most(ERROR_MAX, ERROR_COUNT),
        }
