"""How well the robot's perception tracked the obstacles, judged after the fact.

Each control tick the testbed notes what the navigator's world model had sensed (the
obstacles not on its prior map) beside the truth; at the end it reports detection
delays and the tracks' position and velocity errors. Nothing here is fed back to the
planner.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from psomfb.navigator import ObstacleMap

#: A sensed obstacle counts as seeing the true one whose centre is within its radius + this.
MATCH_DISTANCE = 0.3


@numba.njit(cache=True)
def _match(sensed: np.ndarray, centres: np.ndarray, radii: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each sensed obstacle's nearest true one, where it is near enough to be seeing it.

    Args:
        sensed: (S, 2) sensed centres.
        centres: (U, 2) true centres, U >= 1.
        radii: (U,) true radii.

    Returns:
        ``(rows, nearest, gap)``: the sensed obstacles within radius + MATCH_DISTANCE of
        their nearest true one (others are phantoms, or two obstacles seen as one),
        that one's index and the centre distance (m).
    """
    n = len(sensed)
    rows = np.empty(n, dtype=np.int64)
    nearest = np.empty(n, dtype=np.int64)
    gap = np.empty(n)
    k = 0
    for s in range(n):
        best, u = np.inf, 0
        for j in range(len(centres)):
            dx, dy = sensed[s, 0] - centres[j, 0], sensed[s, 1] - centres[j, 1]
            d = math.sqrt(dx * dx + dy * dy)
            if d < best:
                best, u = d, j
        if best <= radii[u] + MATCH_DISTANCE:
            rows[k], nearest[k], gap[k] = s, u, best
            k += 1
    return rows[:k], nearest[:k], gap[:k]


@dataclass
class TrackingLog:
    """Per-tick belief beside truth, for the obstacles the robot was not given.

    Attributes:
        unknown: (M,) True for the obstacles not on the prior map.
        radii: (M,) their true radii.
        max_range: the rangefinders' cutoff (m).
        window: fixes a track needs before its velocity is judged.
    """

    unknown: np.ndarray
    radii: np.ndarray
    max_range: float
    window: int = 6
    in_range_at: dict[int, float] = field(default_factory=dict)
    detected_at: dict[int, float] = field(default_factory=dict)
    position_errors: list[float] = field(default_factory=list)
    velocity_errors: list[float] = field(default_factory=list)
    speeds: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._idx = np.flatnonzero(self.unknown)
        self._radii_unknown = np.ascontiguousarray(self.radii[self._idx], dtype=float)

    def note(self, t: float, robot: np.ndarray, sensed: ObstacleMap, true_centers: np.ndarray,
             true_velocities: Callable[[], np.ndarray],
             fixes: np.ndarray | None = None) -> None:
        """Compare one tick's sensed obstacles with the truth.

        Args:
            t: time (s).
            robot: (2,) the robot's centre.
            sensed: the world model's sensed obstacles (not the prior).
            true_centers: (M, 2) the obstacles' true centres.
            true_velocities: gives the (M, 2) true velocities now (called only when a
                track has enough fixes to be judged).
            fixes: (S,) number of fixes behind each sensed obstacle (None: all enough).
        """
        idx = self._idx
        if not len(idx):
            return
        c, r = true_centers[idx], self._radii_unknown
        if len(self.in_range_at) < len(idx):
            reach = np.linalg.norm(c - robot, axis=1) - r <= self.max_range
            for i in idx[reach]:
                self.in_range_at.setdefault(int(i), t)
        if not len(sensed.radii):
            return
        enough = (np.full(len(sensed.radii), self.window) if fixes is None
                  else np.asarray(fixes, dtype=np.int64))
        rows, nearest, gap = _match(np.ascontiguousarray(sensed.centers, dtype=float),
                                    np.ascontiguousarray(c), r)
        if not len(rows):
            return
        for i in idx[nearest]:
            self.detected_at.setdefault(int(i), t)
        self.position_errors.extend(gap.tolist())
        judged = enough[rows] >= self.window
        if judged.any():
            truth = true_velocities()[idx[nearest[judged]]]
            errors = sensed.velocities[rows[judged]] - truth
            self.velocity_errors.extend(np.sqrt((errors * errors).sum(axis=1)).tolist())
            self.speeds.extend(np.sqrt((truth * truth).sum(axis=1)).tolist())

    def report(self) -> dict[str, Any]:
        """The summary's ``tracking`` figures.

        Returns:
            ``obstacles_in_range``, ``detected``, ``detection_delay_mean`` /
            ``_max`` (s from first within ``max_range`` to first sensed),
            ``position_error_mean`` / ``_max`` (m) and ``velocity_error_mean`` / ``_max``
            (m/s) over every tick a track matched a true obstacle; None where there is
            nothing to measure.
        """
        delays = [self.detected_at[i] - t0 for i, t0 in self.in_range_at.items()
                  if i in self.detected_at]

        def stat(values: list[float], fn: Any) -> float | None:
            return float(fn(values)) if values else None

        return {
            "obstacles_in_range": len(self.in_range_at),
            "detected": len(self.detected_at),
            "detection_delay_mean": stat([max(d, 0.0) for d in delays], np.mean),
            "detection_delay_max": stat([max(d, 0.0) for d in delays], np.max),
            "position_error_mean": stat(self.position_errors, np.mean),
            "position_error_max": stat(self.position_errors, np.max),
            "velocity_error_mean": stat(self.velocity_errors, np.mean),
            "velocity_error_max": stat(self.velocity_errors, np.max),
        }
