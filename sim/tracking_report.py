"""How well the robot's perception tracked the obstacles, judged after the fact.

Each control tick the testbed notes what the navigator's world model had sensed (the
obstacles not on its prior map) beside the truth; at the end it reports detection
delays and the tracks' position and velocity errors. Nothing here is fed back to the
planner.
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


class NotedTicks(NamedTuple):
    """The ticks noted, what the robot had sensed.

    Attributes:
        times: (T,) tick times.
        robots: (T, 2) robot centres.
        offsets: (T + 1,) tick k's sensed obstacles are rows ``offsets[k]:offsets[k + 1]``.
        sensed: (S, 2) sensed centres, all ticks.
        velocities: (S, 2) their estimated velocities.
        fixes: (S,) fixes behind each.
    """

    times: np.ndarray
    robots: np.ndarray
    offsets: np.ndarray
    sensed: np.ndarray
    velocities: np.ndarray
    fixes: np.ndarray


class Truth(NamedTuple):
    """The obstacles not given, as they were at the noted ticks.

    Attributes:
        centres: (T, U, 2) their true centres, U >= 1.
        velocities: (T, U, 2) their true velocities.
        radii: (U,) their radii.
    """

    centres: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray


@numba.njit(cache=True)
def _judge(noted: NotedTicks, truth: Truth, max_range: float, window: int
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every noted tick, judged: see :meth:`TrackingLog.report`.

    Args:
        noted: the ticks and what was sensed.
        truth: the true obstacles not given.
        max_range: the rangefinders' cutoff (m).
        window: fixes a track needs before its velocity is judged.

    Returns:
        ``(in_range_at, detected_at, position_errors, velocity_errors)``: per true
        obstacle the first time within ``max_range`` of the robot's centre (surface
        distance) and the first time a sensed obstacle matched it (nan: never); the
        centre distance of every match, and the velocity error of every match of a
        track with ``window`` fixes, tick by tick.
    """
    times, robots, offsets = noted.times, noted.robots, noted.offsets
    sensed, velocities, fixes = noted.sensed, noted.velocities, noted.fixes
    centres, true_velocities, radii = truth.centres, truth.velocities, truth.radii
    u = len(radii)
    in_range_at = np.full(u, np.nan)
    detected_at = np.full(u, np.nan)
    gaps = np.empty(len(sensed))
    errors = np.empty(len(sensed))
    g = e = 0
    for k in range(len(times)):
        t = times[k]
        for j in range(u):
            if np.isnan(in_range_at[j]):
                dx, dy = centres[k, j, 0] - robots[k, 0], centres[k, j, 1] - robots[k, 1]
                if math.sqrt(dx * dx + dy * dy) - radii[j] <= max_range:
                    in_range_at[j] = t
        for s in range(offsets[k], offsets[k + 1]):
            # the nearest true obstacle, if near enough to be seeing it (others are
            # phantoms, or two obstacles seen as one)
            best, nearest = np.inf, 0
            for j in range(u):
                dx, dy = sensed[s, 0] - centres[k, j, 0], sensed[s, 1] - centres[k, j, 1]
                d = math.sqrt(dx * dx + dy * dy)
                if d < best:
                    best, nearest = d, j
            if best > radii[nearest] + MATCH_DISTANCE:
                continue
            if np.isnan(detected_at[nearest]):
                detected_at[nearest] = t
            gaps[g] = best
            g += 1
            if fixes[s] >= window:
                ex = velocities[s, 0] - true_velocities[k, nearest, 0]
                ey = velocities[s, 1] - true_velocities[k, nearest, 1]
                errors[e] = math.sqrt(ex * ex + ey * ey)
                e += 1
    return in_range_at, detected_at, gaps[:g], errors[:e]


@dataclass
class TrackingLog:
    """Each tick's belief beside the truth, for the obstacles the robot was not given.

    A tick costs only its copy here; :meth:`report` judges them all at once.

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
    _ticks: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                       np.ndarray | None]] = field(default_factory=list, repr=False)
    _report: dict[str, Any] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._idx = np.flatnonzero(self.unknown)

    def note(self, t: float, robot: np.ndarray, sensed: ObstacleMap, true_centers: np.ndarray,
             fixes: np.ndarray | None = None) -> None:
        """Keep one tick's sensed obstacles beside the truth.

        The sensed map's arrays and the true centres are kept as they are given, not
        copied: hand each tick its own arrays (the world models and the physics make
        new ones every tick).

        Args:
            t: time (s).
            robot: (2,) the robot's centre.
            sensed: the world model's sensed obstacles (not the prior).
            true_centers: (M, 2) the obstacles' true centres.
            fixes: (S,) number of fixes behind each sensed obstacle (None: all enough).
        """
        if not len(self._idx):
            return
        # the true centres are cut to the obstacles not given when judged
        self._ticks.append((float(t), np.array(robot, dtype=float), sensed.centers,
                            sensed.velocities, true_centers,
                            None if fixes is None else np.array(fixes, dtype=np.int64)))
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
            nothing to measure.
        """
        if self._report is None:
            self._report = self._judged()
        return dict(self._report)

    def _judged(self) -> dict[str, Any]:
        ticks, u = self._ticks, len(self._idx)
        in_range = detected = np.zeros(0)
        gaps = errors = np.zeros(0)
        if ticks and u:
            times = np.array([tick[0] for tick in ticks])
            counts = [len(tick[2]) for tick in ticks]
            offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
            fixes = np.concatenate([np.full(n, self.window, np.int64) if tick[5] is None
                                    else tick[5] for n, tick in zip(counts, ticks, strict=True)])
            truth = self.motion.velocities_at(times)[:, self._idx]
            noted = NotedTicks(
                times=times, robots=np.array([tick[1] for tick in ticks]), offsets=offsets,
                sensed=np.concatenate([tick[2] for tick in ticks]).reshape(-1, 2).astype(float),
                velocities=np.concatenate([tick[3] for tick in ticks]).reshape(-1, 2)
                .astype(float), fixes=fixes)
            true = Truth(
                centres=np.array([tick[4] for tick in ticks])[:, self._idx]
                .reshape(len(ticks), u, 2), velocities=np.ascontiguousarray(truth),
                radii=np.ascontiguousarray(self.motion.radii[self._idx]))
            in_range, detected, gaps, errors = _judge(noted, true, self.max_range,
                                                      self.window)
        seen = ~np.isnan(in_range)
        # in the order the obstacles came within range (ties by index)
        first = np.lexsort((np.arange(len(in_range)), in_range))
        delays = [max(float(detected[i] - in_range[i]), 0.0) for i in first
                  if seen[i] and not np.isnan(detected[i])]

        def stat(values: np.ndarray | list[float], fn: Any) -> float | None:
            return float(fn(values)) if len(values) else None

        return {
            "obstacles_in_range": int(seen.sum()),
            "detected": int((~np.isnan(detected)).sum()),
            "detection_delay_mean": stat(delays, np.mean),
            "detection_delay_max": stat(delays, np.max),
            "position_error_mean": stat(gaps, np.mean),
            "position_error_max": stat(gaps, np.max),
            "velocity_error_mean": stat(errors, np.mean),
            "velocity_error_max": stat(errors, np.max),
        }
