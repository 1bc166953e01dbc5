"""Local Search (LS): turning infeasible candidate points into feasible ones, eq. 19-26."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from psomfb.geometry import Circles, circles, clip, segment_enters


@dataclass(frozen=True)
class Obstacles:
    """Circles the planner must avoid, already inflated by the robot radius (Assumption 2).

    Attributes:
        centers: (M, 2) centres.
        radii: (M,) inflated radii ``r_Obs + r_MR (+ margin)``.
    """

    centers: np.ndarray
    radii: np.ndarray

    @staticmethod
    def inflate(centers: np.ndarray, radii: np.ndarray, by: float) -> Obstacles:
        """Inflate physical circles by ``by`` metres (Assumption 2, Fig. 1).

        Args:
            centers: (M, 2) centres.
            radii: (M,) physical radii.
            by: robot radius plus any margin.

        Returns:
            The inflated obstacles.
        """
        c = np.asarray(centers, dtype=float).reshape(-1, 2)
        r = np.asarray(radii, dtype=float).reshape(-1) + by
        return Obstacles(c, r)

    def circles(self) -> Circles:
        """The obstacles as the compiled functions take them.

        Returns:
            Their :class:`~psomfb.geometry.Circles`.
        """
        return circles(self.centers, self.radii)


class LocalSearch(NamedTuple):
    """The settings of eq. 19-26.

    Attributes:
        safety: ds of eq. 20-21 (m): a point inside is pushed out to ``r_Obs + ds``.
        delta: delta of eq. 25-26.
        passes: passes before a candidate still infeasible is given up.
    """

    safety: float
    delta: float
    passes: int


@numba.njit(cache=True)
def first_entered(px: float, py: float, x: float, y: float, obstacles: Circles
                  ) -> tuple[int, float]:
    """Eq. 22-24: the first obstacle the segment from (px, py) to (x, y) enters.

    Args:
        px: the segment's start x (outside every obstacle).
        py: its start y.
        x: its end x.
        y: its end y.
        obstacles: inflated obstacles.

    Returns:
        ``(index, entry parameter)``; ``(0, inf)`` when it enters none.
    """
    first, entry = 0, math.inf
    for k in range(len(obstacles.radii)):
        s = segment_enters(px, py, x, y, obstacles.centers[k, 0], obstacles.centers[k, 1],
                           obstacles.radii[k])
        if s < entry:
            first, entry = k, s
    return first, entry


@numba.njit(cache=True)
def feasible(px: float, py: float, x: float, y: float, obstacles: Circles) -> bool:
    """A candidate is feasible: outside every obstacle (eq. 19), its segment entering none.

    Args:
        px: the current point's x.
        py: its y.
        x: the candidate's x.
        y: its y.
        obstacles: inflated obstacles.

    Returns:
        True if feasible.
    """
    for k in range(len(obstacles.radii)):
        dx, dy = x - obstacles.centers[k, 0], y - obstacles.centers[k, 1]
        r = obstacles.radii[k]
        if dx * dx + dy * dy < r * r:  # eq. 19
            return False
    return first_entered(px, py, x, y, obstacles)[1] == math.inf


@numba.njit(cache=True)
def repair_points(current: np.ndarray, obstacles: Circles, ls: LocalSearch,
                  bounds: np.ndarray, points: np.ndarray, ok: np.ndarray) -> None:
    """Local Search of candidates, in place: eq. 19-21, then eq. 22-26, pass after pass.

    Each pass first ousts points that lie inside an obstacle radially to ``r_Obs + ds``
    (eq. 19-21; the obstacle a point is deepest in), then moves every point whose
    segment from ``current`` enters an obstacle by ``delta * D`` at right angles to the
    segment, away from the centre of the first obstacle it enters (eq. 22-26). Each
    move is clipped into ``bounds``. It stops when no segment enters an obstacle.

    Args:
        current: (2,) current point wp(t), outside every obstacle.
        obstacles: inflated obstacles.
        ls: ds, delta and the number of passes.
        bounds: (4,) ``[xmin, ymin, xmax, ymax]`` repaired points are clipped into.
        points: (N, 2) candidates wp_c(t+1), repaired in place.
        ok: (N,) out: True where the repaired candidate is feasible.
    """
    n, m = len(points), len(obstacles.radii)
    if m == 0:
        ok[:] = True
        return
    px, py = current[0], current[1]
    cx, cy, r = obstacles.centers[:, 0], obstacles.centers[:, 1], obstacles.radii
    x0, y0, x1, y1 = bounds[0], bounds[1], bounds[2], bounds[3]
    gain = np.zeros(n)
    gx = np.zeros(n)
    gy = np.zeros(n)
    first = np.zeros(n, dtype=np.int64)
    blocked = np.zeros(n, dtype=np.bool_)
    for _ in range(ls.passes):
        any_inside = False
        for i in range(n):
            # eq. 19: d(wp_c, P_obs) < r_Obs, for the obstacle the point is deepest in
            depth, j, dx, dy, d2 = -math.inf, 0, 0.0, 0.0, 0.0
            for k in range(m):
                ex, ey = points[i, 0] - cx[k], points[i, 1] - cy[k]
                e2 = ex * ex + ey * ey
                if r[k] * r[k] - e2 > depth:
                    depth, j, dx, dy, d2 = r[k] * r[k] - e2, k, ex, ey, e2
            # (cos theta_c, sin theta_c) = (wp_c - P_obs) / d; the push is (r_Obs + ds - d)
            gx[i], gy[i], gain[i] = dx, dy, 0.0
            if d2 < r[j] * r[j]:
                any_inside = True
                d = math.sqrt(d2)
                gain[i] = (r[j] + ls.safety - d) / max(d, 1e-12)
        if any_inside:
            for i in range(n):
                points[i, 0] = clip(points[i, 0] + gain[i] * gx[i], x0, x1)  # eq. 20
                points[i, 1] = clip(points[i, 1] + gain[i] * gy[i], y0, y1)  # eq. 21
        any_blocked = False
        for i in range(n):  # eq. 22-24: the first obstacle each segment enters
            first[i], entry = first_entered(px, py, points[i, 0], points[i, 1], obstacles)
            blocked[i] = entry < math.inf
            any_blocked = any_blocked or blocked[i]
        if not any_blocked:
            ok[:] = True
            return
        for i in range(n):
            # eq. 25-26: a step delta * D at right angles to the segment (sx, sy), to the
            # side away from the centre: (cos phi_c, sin phi_c) = -+(-sy, sx) / D
            sx, sy = points[i, 0] - px, points[i, 1] - py
            j = first[i]
            centre_left = sx * (cy[j] - py) + sy * (px - cx[j]) > 0.0
            step = (-ls.delta if centre_left else ls.delta) if blocked[i] else 0.0
            points[i, 0] = clip(points[i, 0] - step * sy, x0, x1)  # eq. 25
            points[i, 1] = clip(points[i, 1] + step * sx, y0, y1)  # eq. 26
    for i in range(n):
        ok[i] = feasible(px, py, points[i, 0], points[i, 1], obstacles)


def clear_from(current: np.ndarray, obstacles: Obstacles, points: np.ndarray) -> np.ndarray:
    """Whether the segments from ``current`` to ``points`` enter no obstacle (eq. 22-24).

    Args:
        current: (2,) the segments' start, outside every obstacle.
        obstacles: inflated obstacles.
        points: (N, 2) segment ends.

    Returns:
        (N,) True where the segment is clear (tangency counts as meeting).
    """
    c = obstacles.circles()
    return clear_from_centres(float(current[0]), float(current[1]), c.centers, c.radii,
                              np.ascontiguousarray(points, dtype=float).reshape(-1, 2))


@numba.njit(cache=True)
def clear_from_centres(px: float, py: float, centers: np.ndarray, radii: np.ndarray,
                       points: np.ndarray) -> np.ndarray:
    """:func:`clear_from` for compiled callers (C-contiguous float64 arrays).

    Args:
        px: the segments' start x.
        py: the segments' start y.
        centers: (M, 2) inflated circles' centres.
        radii: (M,) their radii.
        points: (N, 2) segment ends.

    Returns:
        (N,) True where the segment is clear (tangency counts as meeting).
    """
    obstacles = Circles(centers, radii)
    out = np.empty(len(points), dtype=np.bool_)
    for n in range(len(points)):
        out[n] = first_entered(px, py, points[n, 0], points[n, 1], obstacles)[1] == math.inf
    return out


def repair(
    current: np.ndarray,
    points: np.ndarray,
    obstacles: Obstacles,
    safety_distance: float,
    delta: float,
    max_repairs: int,
    bounds: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Apply the LS rules until every candidate is feasible or the passes run out.

    See :func:`repair_points`. ``current`` must lie outside every obstacle (the
    navigator guarantees it).

    Args:
        current: (2,) current point wp(t).
        points: (N, 2) candidate next points.
        obstacles: inflated obstacles.
        safety_distance: ds of eq. 20-21 (m).
        delta: delta of eq. 25-26.
        max_repairs: passes before giving up on a candidate.
        bounds: optional (4,) ``[xmin, ymin, xmax, ymax]``; repaired points are clipped
            into it.

    Returns:
        ``(points, feasible)``: the repaired (N, 2) points (a copy) and an (N,) mask. Points
        with ``feasible == False`` are still infeasible and must be discarded.
    """
    out = np.array(points, dtype=float).reshape(-1, 2)
    ok = np.empty(len(out), dtype=bool)
    box = (np.array([-np.inf, -np.inf, np.inf, np.inf]) if bounds is None
           else np.ascontiguousarray(bounds, dtype=float).reshape(4))
    repair_points(np.ascontiguousarray(current, dtype=float).reshape(2), obstacles.circles(),
                  LocalSearch(float(safety_distance), float(delta), int(max_repairs)), box,
                  out, ok)
    return out, ok
