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


class NotedTicks(NamedTuple):
    """Ticks noted and not judged yet (a batch), what the robot had sensed.

    Attributes:
        times: (T,) tick times.
        robots: (T, 2) robot centres.
        offsets: (T + 1,) tick k's sensed obstacles are rows ``offsets[k]:offsets[k + 1]``.
        sensed: (S, 2) sensed centres, all ticks.
        velocities: (S, 2) their estimated velocities.
        fixes: (S,) fixes behind each.
        centres: (T, U, 2) the true centres of the obstacles not given, tick by tick.
        true_velocities: (T, U, 2) their true velocities.
    """

    times: np.ndarray
    robots: np.ndarray
    offsets: np.ndarray
    sensed: np.ndarray
    velocities: np.ndarray
    fixes: np.ndarray
    centres: np.ndarray
    true_velocities: np.ndarray


@numba.njit(cache=True)
def _judge_ticks(judged: Judged, noted: NotedTicks, radii: np.ndarray, max_range: float,
                 window: int) -> None:
    """A batch of noted ticks judged in order, each by :func:`_judge` (in place).

    Args:
        judged: the state so far (updated).
        noted: the ticks.
        radii: (U,) the radii of the obstacles not given.
        max_range: the rangefinders' cutoff (m).
        window: fixes a track needs before its velocity is judged.
    """
    offsets = noted.offsets
    for k in range(len(noted.times)):
        a, b = offsets[k], offsets[k + 1]
        _judge(judged, noted.times[k], noted.robots[k], noted.sensed[a:b],
               noted.velocities[a:b], noted.fixes[a:b],
               Truth(noted.centres[k], noted.true_velocities[k], radii), max_range, window)


#: Ticks noted before they are judged together (one compiled call a batch: a call a tick
#: cost as much as the rest of the tick's bookkeeping).
BATCH_TICKS = 256


@dataclass
class TrackingLog:
    """Each tick's belief judged against the truth, for the obstacles the robot was not given.

    Ticks are judged in batches of :data:`BATCH_TICKS` as they are noted (:func:`_judge`
    each): what is held is one batch and O(obstacles), whatever the episode's length;
    :meth:`report` judges the last batch and turns the state into the figures.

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
    _pending: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None,
                         np.ndarray, np.ndarray | None]] = field(default_factory=list,
                                                                 repr=False)

    def __post_init__(self) -> None:
        idx = self._idx = np.flatnonzero(self.unknown)
        motion = self.motion
        self._radii = np.ascontiguousarray(motion.radii[idx], dtype=float)
        self.judged = new_judged(len(idx))

    def note(self, t: float, robot: np.ndarray, sensed: ObstacleMap, true_centers: np.ndarray,
             fixes: np.ndarray | None = None,
             true_velocities: np.ndarray | None = None) -> None:
        """Keep one tick's sensed obstacles beside the truth, judged with its batch.

        At most :data:`BATCH_TICKS` ticks are held; then they are judged together
        (:func:`_judge_ticks`) and dropped. The sensed map's arrays are kept as they are
        given, not copied: hand each tick its own arrays (the world models make new ones
        every tick).

        Args:
            t: time (s).
            robot: (2,) where the robot believes it is (its estimate, under pose noise).
            sensed: the world model's sensed obstacles (not the prior).
            true_centers: (M, 2) the obstacles' true centres.
            fixes: (S,) number of fixes behind each sensed obstacle (None: all enough).
            true_velocities: (M, 2) the obstacles' true velocities, as the backend has
                them: used for the pedestrians, whose motion has no law (the others'
                are their laws').
        """
        if not len(self._idx):
            return
        given = None if true_velocities is None else np.asarray(true_velocities, dtype=float)
        self._pending.append((float(t), np.array(robot, dtype=float), sensed.centers,
                              sensed.velocities, fixes,
                              np.asarray(true_centers, dtype=float)[self._idx], given))
        self._report = None
        if len(self._pending) >= BATCH_TICKS:
            self._judge_pending()

    def _judge_pending(self) -> None:
        """Judge the ticks held, in order, and drop them."""
        ticks, self._pending = self._pending, []
        if not ticks:
            return
        times = np.array([tick[0] for tick in ticks])
        counts = [len(tick[2]) for tick in ticks]
        sensed = [tick for tick in ticks if len(tick[2])]
        # the laws' velocities, at once; a pedestrian's (it has no law) as the backend gave
        law = self.motion.velocities_at(times)
        people = self.motion.pedestrian
        if people.any():
            for k, tick in enumerate(ticks):
                if tick[6] is not None:
                    law[k, people] = tick[6][people]
        true_velocities = np.ascontiguousarray(law[:, self._idx])
        noted = NotedTicks(
            times=times, robots=np.array([tick[1] for tick in ticks]),
            offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            sensed=np.concatenate([np.asarray(tick[2], dtype=float).reshape(-1, 2)
                                   for tick in ticks]) if sensed else np.zeros((0, 2)),
            velocities=np.concatenate([np.asarray(tick[3], dtype=float).reshape(-1, 2)
                                       for tick in ticks]) if sensed else np.zeros((0, 2)),
            fixes=np.concatenate([np.full(n, self.window, np.int64) if tick[4] is None
                                  else np.asarray(tick[4], dtype=np.int64)
                                  for n, tick in zip(counts, ticks, strict=True)]),
            centres=np.ascontiguousarray(np.array([tick[5] for tick in ticks])),
            true_velocities=true_velocities)
        _judge_ticks(self.judged, noted, self._radii, self.max_range, self.window)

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
            self._judge_pending()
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
