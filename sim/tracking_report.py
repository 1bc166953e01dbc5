"""How well the robot's perception tracked the obstacles, judged after the fact.

Each control tick the testbed notes what the navigator's world model had sensed (the
obstacles not on its prior map) beside the truth; at the end it reports detection
delays and the tracks' position and velocity errors. Nothing here is fed back to the
planner.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from psomfb.navigator import ObstacleMap

#: A sensed obstacle counts as seeing the true one whose centre is within its radius + this.
MATCH_DISTANCE = 0.3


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

    def note(self, t: float, robot: np.ndarray, sensed: ObstacleMap, true_centers: np.ndarray,
             true_velocities: np.ndarray, fixes: np.ndarray | None = None) -> None:
        """Compare one tick's sensed obstacles with the truth.

        Args:
            t: time (s).
            robot: (2,) the robot's centre.
            sensed: the world model's sensed obstacles (not the prior).
            true_centers: (M, 2) the obstacles' true centres.
            true_velocities: (M, 2) their true velocities.
            fixes: (S,) number of fixes behind each sensed obstacle (None: all enough).
        """
        idx = np.flatnonzero(self.unknown)
        if not len(idx):
            return
        c, r = true_centers[idx], self.radii[idx]
        reach = np.linalg.norm(c - robot, axis=1) - r <= self.max_range
        for i in idx[reach]:
            self.in_range_at.setdefault(int(i), t)
        if not len(sensed.radii):
            return
        d = np.linalg.norm(sensed.centers[:, None, :] - c[None], axis=2)  # (S, U)
        nearest = np.argmin(d, axis=1)
        for s, u in enumerate(nearest):
            if d[s, u] > r[u] + MATCH_DISTANCE:
                continue  # a phantom, or two obstacles seen as one
            i = int(idx[u])
            self.detected_at.setdefault(i, t)
            self.position_errors.append(float(d[s, u]))
            if fixes is None or fixes[s] >= self.window:
                self.velocity_errors.append(
                    float(np.linalg.norm(sensed.velocities[s] - true_velocities[i])))
                self.speeds.append(float(np.linalg.norm(true_velocities[i])))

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
