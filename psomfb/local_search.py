"""Local Search (LS): turning infeasible candidate points into feasible ones, eq. 19-26."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from psomfb.geometry import segment_circle_entry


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


def infeasible(current: np.ndarray, points: np.ndarray, obstacles: Obstacles) -> np.ndarray:
    """Which candidates are infeasible: inside an obstacle (eq. 19) or behind one (eq. 22-24).

    Args:
        current: (2,) current point wp(t).
        points: (N, 2) candidates wp_c(t+1).
        obstacles: inflated obstacles.

    Returns:
        (N,) True where the point lies inside an obstacle or its segment from
        ``current`` meets one (tangency included).
    """
    if len(obstacles.radii) == 0:
        return np.zeros(len(points), dtype=bool)
    entry = segment_circle_entry(current, points, obstacles.centers, obstacles.radii)
    return np.isfinite(entry).any(axis=1)


class Repairer:
    """Local Search for one current point and one set of obstacles (eq. 19-26).

    The quantities that depend only on the current point and the obstacles are
    computed once, so that each swarm evaluation pays only for its candidates.
    """

    def __init__(self, current: np.ndarray, obstacles: Obstacles, safety_distance: float,
                 delta: float, max_repairs: int, bounds: np.ndarray | None = None) -> None:
        """Prepare the repair of candidates seen from ``current``.

        Args:
            current: (2,) current point wp(t), outside every obstacle.
            obstacles: inflated obstacles.
            safety_distance: ds of eq. 20-21 (m).
            delta: delta of eq. 25-26.
            max_repairs: passes before giving up on a candidate.
            bounds: optional (4,) box repaired points are clipped into.
        """
        self.empty = len(obstacles.radii) == 0
        self.px, self.py = float(current[0]), float(current[1])
        self.cx = obstacles.centers[:, 0].copy()
        self.cy = obstacles.centers[:, 1].copy()
        radii = obstacles.radii
        self.radii = radii
        self.r2 = radii * radii
        self.r_out = radii + safety_distance
        self.wx, self.wy = self.px - self.cx, self.py - self.cy
        self.c4 = 4.0 * (self.wx * self.wx + self.wy * self.wy - self.r2)
        # (cy - py, px - cx): its dot product with the segment tells the centre's side.
        self.ox, self.oy = self.cy - self.py, self.px - self.cx
        self.delta = delta
        self.max_repairs = max_repairs
        self.bounds = None if bounds is None else [float(b) for b in bounds]

    def _clip(self, x: np.ndarray, y: np.ndarray) -> None:
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            np.minimum(np.maximum(x, x0, out=x), x1, out=x)
            np.minimum(np.maximum(y, y0, out=y), y1, out=y)

    @staticmethod
    def _pack(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = np.empty((len(x), 2))
        out[:, 0] = x
        out[:, 1] = y
        return out

    def _contact(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """(N, M) first-contact parameter of each segment with each circle, else inf.

        The quadratic of eq. 22-24 in the segment's parameter s (not y = m x + q):
        ``a s^2 + b s + c = 0`` with ``a = |u|^2``, ``b = 2 u.w``, ``c = |w|^2 - r^2 > 0``
        (the start is outside every circle), so both roots share the sign of -b.
        """
        ux = (x - self.px)[:, None]
        uy = (y - self.py)[:, None]
        a = ux * ux + uy * uy + 1e-300
        b = 2.0 * (ux * self.wx + uy * self.wy)
        disc = b * b - a * self.c4
        s1 = (-b - np.sqrt(np.abs(disc))) / (2.0 * a)
        return np.where((disc >= 0.0) & (b < 0.0) & (s1 <= 1.0), s1, np.inf)

    def clear(self, points: np.ndarray) -> np.ndarray:
        """Whether the segments from the current point to ``points`` meet no obstacle.

        Args:
            points: (N, 2) segment ends.

        Returns:
            (N,) True where the segment is clear (tangency counts as meeting).
        """
        return clear_from_kernel(self.px, self.py, self.cx, self.cy, self.radii,
                                 np.ascontiguousarray(points, dtype=float))


    def __call__(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Repair candidates; see :func:`repair`.

        Args:
            points: (N, 2) candidate next points.

        Returns:
            ``(points, feasible)``.
        """
        x = points[:, 0].astype(float)
        y = points[:, 1].astype(float)
        if self.empty:
            return self._pack(x, y), np.ones(len(x), dtype=bool)
        rows = np.arange(len(x))
        cx, cy = self.cx, self.cy
        blocked = np.ones(len(x), dtype=bool)
        for _ in range(self.max_repairs):
            # eq. 19: d(wp_c, P_obs) < r_Obs -- push the deepest one out (eq. 20-21):
            # (cos theta_c, sin theta_c) = (wp_c - P_obs) / d.
            dx = x[:, None] - cx
            dy = y[:, None] - cy
            d2 = dx * dx + dy * dy
            j = np.argmax(self.r2 - d2, axis=1)
            d2j = d2[rows, j]
            inside = d2j < self.r2[j]
            if inside.any():
                d = np.sqrt(d2j)
                gain = np.where(inside, (self.r_out[j] - d) / np.maximum(d, 1e-12), 0.0)
                x += gain * dx[rows, j]  # eq. 20
                y += gain * dy[rows, j]  # eq. 21
                self._clip(x, y)
            # eq. 22-24: segments that meet an obstacle, and the first one each meets.
            entry = self._contact(x, y)
            j = np.argmin(entry, axis=1)
            blocked = entry[rows, j] < np.inf
            if not blocked.any():
                return self._pack(x, y), ~blocked
            sx, sy = x - self.px, y - self.py
            # eq. 25-26: move delta * D at right angles to the segment, to the side away
            # from the obstacle's centre: (cos phi, sin phi) = -+(-sy, sx) / D.
            side = np.where(sx * self.ox[j] + sy * self.oy[j] > 0.0, -self.delta, self.delta)
            step = np.where(blocked, side, 0.0)
            x -= step * sy  # eq. 25
            y += step * sx  # eq. 26
            self._clip(x, y)
        dx = x[:, None] - cx
        dy = y[:, None] - cy
        inside = (dx * dx + dy * dy < self.r2).any(axis=1)
        blocked = inside | (self._contact(x, y) < np.inf).any(axis=1)
        return self._pack(x, y), ~blocked


def clear_from(current: np.ndarray, obstacles: Obstacles, points: np.ndarray) -> np.ndarray:
    """Whether the segments from ``current`` to ``points`` meet no obstacle (eq. 22-24).

    The test of :meth:`Repairer.clear`, without preparing a repair.

    Args:
        current: (2,) the segments' start, outside every obstacle.
        obstacles: inflated obstacles.
        points: (N, 2) segment ends.

    Returns:
        (N,) True where the segment is clear (tangency counts as meeting).
    """
    c = np.ascontiguousarray(obstacles.centers, dtype=float).reshape(-1, 2)
    return clear_from_kernel(float(current[0]), float(current[1]), c[:, 0], c[:, 1],
                             np.ascontiguousarray(obstacles.radii, dtype=float),
                             np.ascontiguousarray(points, dtype=float))


@numba.njit(cache=True)
def clear_from_kernel(px: float, py: float, cx: np.ndarray, cy: np.ndarray,
                      radii: np.ndarray, points: np.ndarray) -> np.ndarray:
    """:meth:`Repairer.clear` compiled, callable from other kernels.

    ``_contact``'s arithmetic, pair by pair.

    Args:
        px: the segments' start x.
        py: the segments' start y.
        cx: (M,) inflated circles' centre x.
        cy: (M,) their centre y.
        radii: (M,) their radii.
        points: (N, 2) segment ends (C-contiguous float64).

    Returns:
        (N,) True where the segment is clear (tangency counts as meeting).
    """
    out = np.ones(len(points), dtype=np.bool_)
    for n in range(len(points)):
        ux = points[n, 0] - px
        uy = points[n, 1] - py
        a = ux * ux + uy * uy + 1e-300
        for m in range(len(radii)):
            wx = px - cx[m]
            wy = py - cy[m]
            c4 = 4.0 * (wx * wx + wy * wy - radii[m] * radii[m])
            b = 2.0 * (ux * wx + uy * wy)
            disc = b * b - a * c4
            s1 = (-b - math.sqrt(abs(disc))) / (2.0 * a)
            if disc >= 0.0 and b < 0.0 and s1 <= 1.0:
                out[n] = False
                break
    return out


@numba.njit(cache=True)
def clear_from_centres(px: float, py: float, centers: np.ndarray, radii: np.ndarray,
                       points: np.ndarray) -> np.ndarray:
    """:func:`clear_from_kernel` with the centres as one (M, 2) array.

    Args:
        px: the segments' start x.
        py: the segments' start y.
        centers: (M, 2) inflated circles' centres.
        radii: (M,) their radii.
        points: (N, 2) segment ends (C-contiguous float64).

    Returns:
        (N,) True where the segment is clear (tangency counts as meeting).
    """
    return clear_from_kernel(px, py, centers[:, 0], centers[:, 1], radii, points)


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

    Each pass first ousts points that lie inside an obstacle radially to
    ``r_Obs + ds`` (eq. 19-21), then moves points whose segment from ``current``
    meets an obstacle by ``delta * D`` at right angles to the segment, away from the
    centre of the first obstacle met (eq. 22-26). ``current`` must lie outside every
    obstacle (the navigator guarantees it).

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
        ``(points, feasible)``: the repaired (N, 2) points and an (N,) mask. Points
        with ``feasible == False`` are still infeasible and must be discarded.
    """
    return Repairer(current, obstacles, safety_distance, delta, max_repairs, bounds)(points)
