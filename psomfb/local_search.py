"""Local Search (LS): turning infeasible candidate points into feasible ones, eq. 19-26."""

from __future__ import annotations

from dataclasses import dataclass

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


def _first_contact(px: float, py: float, x: np.ndarray, y: np.ndarray, wx: np.ndarray,
                   wy: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Parameter s of the first contact of segments (px, py) -> (x, y) with circles.

    The quadratic of eq. 22-24 in the segment's parameter (see
    :func:`psomfb.geometry.segment_circle_entry`), specialised to one start point
    outside every circle: ``w = start - centre`` and ``c = |w|^2 - r^2 > 0`` are fixed.

    Returns:
        (N, M) contact parameters, ``inf`` where there is no contact.
    """
    ux = (x - px)[:, None]
    uy = (y - py)[:, None]
    a = ux * ux + uy * uy + 1e-300
    b = 2.0 * (ux * wx + uy * wy)
    disc = b * b - 4.0 * a * c
    s1 = (-b - np.sqrt(np.abs(disc))) / (2.0 * a)
    # c > 0: both roots share a sign, positive iff b < 0; contact iff s1 <= 1.
    return np.where((disc >= 0.0) & (b < 0.0) & (s1 <= 1.0), s1, np.inf)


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
    x = points[:, 0].astype(float)
    y = points[:, 1].astype(float)
    n = len(x)
    centers, radii = obstacles.centers, obstacles.radii
    if len(radii) == 0:
        return np.stack([x, y], axis=1), np.ones(n, dtype=bool)
    cx, cy = centers[:, 0], centers[:, 1]
    px, py = float(current[0]), float(current[1])
    wx, wy = px - cx, py - cy
    c = wx * wx + wy * wy - radii * radii
    r2 = radii * radii
    r_out = radii + safety_distance
    # (cy - py, -(cx - px)): the cross product with it tells the centre's side.
    ox, oy = cy - py, px - cx
    rows = np.arange(n)
    blocked = np.ones(n, dtype=bool)
    for _ in range(max_repairs):
        # eq. 19: d(wp_c, P_obs) < r_Obs -- push the deepest one out (eq. 20-21):
        # (cos theta_c, sin theta_c) = (wp_c - P_obs) / d.
        dx = x[:, None] - cx
        dy = y[:, None] - cy
        d2 = dx * dx + dy * dy
        j = np.argmax(r2 - d2, axis=1)
        d = np.sqrt(d2[rows, j])
        gain = np.where(d < radii[j], (r_out[j] - d) / np.maximum(d, 1e-12), 0.0)
        x += gain * dx[rows, j]  # eq. 20
        y += gain * dy[rows, j]  # eq. 21
        if bounds is not None:
            np.clip(x, bounds[0], bounds[2], out=x)
            np.clip(y, bounds[1], bounds[3], out=y)
        # eq. 22-24: segments that meet an obstacle, and the first one each meets.
        entry = _first_contact(px, py, x, y, wx, wy, c)
        j = np.argmin(entry, axis=1)
        blocked = entry[rows, j] < np.inf
        if not blocked.any():
            break
        sx, sy = x - px, y - py
        # eq. 25-26: move delta * D at right angles to the segment, to the side away
        # from the obstacle's centre: (cos phi, sin phi) = -+(-sy, sx) / D.
        side = np.where(sx * ox[j] + sy * oy[j] > 0.0, -delta, delta)
        step = np.where(blocked, side, 0.0)
        x -= step * sy  # eq. 25
        y += step * sx  # eq. 26
        if bounds is not None:
            np.clip(x, bounds[0], bounds[2], out=x)
            np.clip(y, bounds[1], bounds[3], out=y)
    else:
        d2 = (x[:, None] - cx) ** 2 + (y[:, None] - cy) ** 2
        inside = (d2 < r2).any(axis=1)
        blocked = inside | (_first_contact(px, py, x, y, wx, wy, c) < np.inf).any(axis=1)
    return np.stack([x, y], axis=1), ~blocked
