"""The pieces of tracking obstacles from rangefinder readings alone.

The rays' hits (robot centre + range along each ray's bearing) grouped into clusters
of neighbouring rays (:func:`cluster_rays`), a circle fitted to a cluster (algebraic
least squares, :func:`fit_circle`, or with its radius known, :func:`fit_centre`), and a
track of fixes whose velocity is the least-squares slope of its centre over its last
fixes (:class:`Track`). :mod:`perception.belief` puts them together. Nothing here
reads the simulator's state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle through points (Kasa): ``x^2 + y^2 + D x + E y + F = 0``.

    Args:
        points: (K, 2), K >= 3, not all on a line.

    Returns:
        ``(centre, radius)``.
    """
    # Centred, the normal equations of the least-squares problem decouple: the column
    # of ones is orthogonal to the centred coordinates, so F comes alone and (D, E)
    # from a 2x2 system, solved in closed form (the SVD's answer, a fraction of the cost).
    n = len(points)
    mean = points.sum(axis=0) / n
    q = points - mean
    x, y = q[:, 0], q[:, 1]
    b = -(x * x + y * y)
    sxx, sxy, syy = float(x @ x), float(x @ y), float(y @ y)
    sxb, syb = float(x @ b), float(y @ b)
    det = sxx * syy - sxy * sxy
    if abs(det) <= 1e-18 * max(sxx * syy, 1e-300):
        a = np.column_stack([q, np.ones(n)])
        (d, e, f), *_ = np.linalg.lstsq(a, b, rcond=None)
    else:
        d = (syy * sxb - sxy * syb) / det
        e = (sxx * syb - sxy * sxb) / det
        f = float(b.sum()) / n
    centre = np.array([-d / 2.0, -e / 2.0])
    return centre + mean, float(np.sqrt(max(centre @ centre - f, 0.0)))


def fit_centre(points: np.ndarray, radius: float, viewpoint: np.ndarray,
               iterations: int = 6) -> np.ndarray:
    """Least-squares centre of a circle of known radius through points seen from a viewpoint.

    With the radius known, a short noisy arc fixes the centre far better than a free fit
    (whose centre slides along the line of sight with the radius). Gauss-Newton on
    ``sum (|p_i - c| - radius)^2``, started ``radius`` beyond the points' centroid as
    seen from ``viewpoint`` (the side the rays came from).

    Args:
        points: (K, 2), K >= 2, hits on the circle.
        radius: the circle's radius (m).
        viewpoint: (2,) where the rays came from (the robot).
        iterations: Gauss-Newton steps.

    Returns:
        (2,) centre.
    """
    mean = points.sum(axis=0) / len(points)
    look = mean - viewpoint
    c = mean + radius * look / max(float(np.hypot(look[0], look[1])), 1e-9)
    for _ in range(iterations):
        diff = points - c
        dist = np.maximum(np.hypot(diff[:, 0], diff[:, 1]), 1e-12)
        u = diff / dist[:, None]  # -Jacobian of the residuals dist - radius
        e = dist - radius
        a, b, d = float(u[:, 0] @ u[:, 0]), float(u[:, 0] @ u[:, 1]), float(u[:, 1] @ u[:, 1])
        g0, g1 = float(u[:, 0] @ e), float(u[:, 1] @ e)
        det = a * d - b * b
        if det <= 1e-12:
            break
        c = c + np.array([d * g0 - b * g1, a * g1 - b * g0]) / det
    return c


def cluster_rays(position: np.ndarray, bearings: np.ndarray, ranges: np.ndarray,
                 limit: float, gap: float = 0.25, keep: np.ndarray | None = None
                 ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Hit points grouped by obstacle: runs of neighbouring rays with close hits.

    Args:
        position: (2,) robot centre.
        bearings: (R,) ray bearings in order around the robot.
        ranges: (R,) readings (-1: no hit).
        limit: hits at or beyond this range are ignored.
        gap: neighbouring hits farther apart than this start a new cluster.
        keep: (R,) optional mask of the rays to use.

    Returns:
        ``(ray indices, (K_i, 2) hit points)`` of each cluster.
    """
    valid = (ranges >= 0.0) & (ranges < limit)
    if keep is not None:
        valid &= keep
    if not valid.any():
        return []
    pts = position + ranges[:, None] * np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
    idx = np.flatnonzero(valid)
    jumps = np.linalg.norm(np.diff(pts[idx], axis=0), axis=1) > gap
    breaks = (np.diff(idx) > 1) | jumps
    groups = np.split(idx, np.flatnonzero(breaks) + 1)
    # a cluster that wraps past bearing 0 is one obstacle
    if len(groups) > 1 and groups[0][0] == 0 and groups[-1][-1] == len(ranges) - 1 and \
            np.linalg.norm(pts[groups[0][0]] - pts[groups[-1][-1]]) <= gap:
        groups = [np.concatenate([groups[-1], groups[0]])] + groups[1:-1]
    return [(g, pts[g]) for g in groups]


@dataclass(eq=False)  # tracks are told apart by identity, not by value
class Track:
    """One obstacle as the sensors have seen it.

    Attributes:
        times: fix times (s).
        centres: fitted centres.
        radius: fitted radius of the last fix (m).
    """

    times: list[float] = field(default_factory=list)
    centres: list[np.ndarray] = field(default_factory=list)
    radius: float = 0.0
    _velocities: dict = field(default_factory=dict, repr=False)

    def velocity(self, window: int) -> np.ndarray:
        """Least-squares velocity over the last ``window`` fixes (0 with fewer than 2).

        Computed once per fix and window (fixes are only ever appended).
        """
        key = (len(self.times), window)
        cached = self._velocities.get(key)
        if cached is not None:
            return cached.copy()
        if len(self.times) < 2:
            v = np.zeros(2)
        else:
            t = np.array(self.times[-window:])
            c = np.array(self.centres[-window:])
            n = len(t)
            tc = t - t.sum() / n  # the same sums as .mean(), without its overhead
            denom = float(tc @ tc)
            v = (tc @ (c - c.sum(axis=0) / n)) / denom if denom > 0 else np.zeros(2)
        if len(self._velocities) > 8:
            self._velocities.clear()
        self._velocities[key] = v
        return v.copy()
