"""The pieces of tracking obstacles from rangefinder readings alone.

A circle fitted to the hits of a cluster of rays (algebraic least squares,
:func:`fit_circle`, or with its radius known, :func:`fit_centre`; both compiled with
numba, being on the belief map's per-tick path), and a track of fixes whose velocity is
the least-squares slope of its centre over its last fixes (:class:`Track`).
:mod:`perception.scan` clusters a scan's hits and fits them; :mod:`perception.belief`
puts the pieces together. Nothing here reads the simulator's state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np


@numba.njit(cache=True)
def fit_circle_span(points: np.ndarray, lo: int, n: int) -> tuple[float, float, float]:
    """Least-squares circle (Kasa) through ``points[lo:lo + n]``; see :func:`fit_circle`.

    Args:
        points: (K, 2) hit points.
        lo: the first point used.
        n: how many points, n >= 3.

    Returns:
        ``(centre x, centre y, radius)``; all inf if the points lie on a line.
    """
    # Centred, the normal equations of the least-squares problem decouple: the column
    # of ones is orthogonal to the centred coordinates, so F comes alone and (D, E)
    # from a 2x2 system, solved in closed form.
    mx, my = 0.0, 0.0
    for i in range(lo, lo + n):
        mx += points[i, 0]
        my += points[i, 1]
    mx, my = mx / n, my / n
    sxx = sxy = syy = sxb = syb = sb = 0.0
    for i in range(lo, lo + n):
        x, y = points[i, 0] - mx, points[i, 1] - my
        b = -(x * x + y * y)
        sxx += x * x
        sxy += x * y
        syy += y * y
        sxb += x * b
        syb += y * b
        sb += b
    det = sxx * syy - sxy * sxy
    if abs(det) <= 1e-18 * max(sxx * syy, 1e-300):
        return np.inf, np.inf, np.inf  # collinear: a line, not a circle
    d = (syy * sxb - sxy * syb) / det
    e = (sxx * syb - sxy * sxb) / det
    f = sb / n
    cx, cy = -d / 2.0, -e / 2.0
    return cx + mx, cy + my, math.sqrt(max(cx * cx + cy * cy - f, 0.0))


@numba.njit(cache=True)
def circle_rms(points: np.ndarray, lo: int, n: int, cx: float, cy: float,
               radius: float) -> float:
    """RMS distance (m) of ``points[lo:lo + n]`` to a circle.

    Args:
        points: (K, 2) points.
        lo: the first point used.
        n: how many points, n >= 1.
        cx: the circle's centre x.
        cy: the circle's centre y.
        radius: its radius.

    Returns:
        The RMS distance.
    """
    total = 0.0
    for i in range(lo, lo + n):
        dx, dy = points[i, 0] - cx, points[i, 1] - cy
        e = math.sqrt(dx * dx + dy * dy) - radius
        total += e * e
    return math.sqrt(total / n)


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle through points (Kasa): ``x^2 + y^2 + D x + E y + F = 0``.

    Args:
        points: (K, 2), K >= 3.

    Returns:
        ``(centre, radius)``; centre and radius inf if the points lie on a line.
    """
    pts = np.ascontiguousarray(points, dtype=float)
    cx, cy, radius = fit_circle_span(pts, 0, len(pts))
    return np.array([cx, cy]), radius


@numba.njit(cache=True)
def _fit_centre(points: np.ndarray, radius: float, vx: float, vy: float,
                iterations: int) -> tuple[float, float]:
    """Gauss-Newton for :func:`fit_centre`."""
    n = len(points)
    mx, my = 0.0, 0.0
    for i in range(n):
        mx += points[i, 0]
        my += points[i, 1]
    mx, my = mx / n, my / n
    lx, ly = mx - vx, my - vy
    look = max(math.hypot(lx, ly), 1e-9)
    cx, cy = mx + radius * lx / look, my + radius * ly / look
    for _ in range(iterations):
        a = b = d = g0 = g1 = 0.0
        for i in range(n):
            dx, dy = points[i, 0] - cx, points[i, 1] - cy
            dist = max(math.hypot(dx, dy), 1e-12)
            ux, uy = dx / dist, dy / dist  # -Jacobian of the residual dist - radius
            e = dist - radius
            a += ux * ux
            b += ux * uy
            d += uy * uy
            g0 += ux * e
            g1 += uy * e
        det = a * d - b * b
        if det <= 1e-12:
            break
        cx += (d * g0 - b * g1) / det
        cy += (a * g1 - b * g0) / det
    return cx, cy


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
    pts = np.ascontiguousarray(points, dtype=float)
    cx, cy = _fit_centre(pts, float(radius), float(viewpoint[0]), float(viewpoint[1]),
                         int(iterations))
    return np.array([cx, cy])


@numba.njit(cache=True)
def _slope(ts: np.ndarray, xs: np.ndarray, ys: np.ndarray, lo: int, hi: int
           ) -> tuple[float, float]:
    """Least-squares slope of x(t) and y(t) over entries ``lo:hi``; see :meth:`Track.velocity`.

    Sums run left to right from 0.0, each term as written: the arithmetic of the plain
    float loop it replaced, to the bit.
    """
    n = hi - lo
    tm = 0.0
    mx = 0.0
    my = 0.0
    for i in range(lo, hi):
        tm += ts[i]
        mx += xs[i]
        my += ys[i]
    tm, mx, my = tm / n, mx / n, my / n
    denom = 0.0
    sx = 0.0
    sy = 0.0
    for i in range(lo, hi):
        d = ts[i] - tm
        denom += d * d
        sx += d * (xs[i] - mx)
        sy += d * (ys[i] - my)
    if denom > 0.0:
        return sx / denom, sy / denom
    return 0.0, 0.0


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
    # the fixes again as growing arrays, for the compiled slope
    _fix: np.ndarray = field(default_factory=lambda: np.empty((3, 16)), repr=False)
    _velocities: dict = field(default_factory=dict, repr=False)

    def add(self, t: float, centre: np.ndarray) -> None:
        """Append a fix.

        Args:
            t: its time (s).
            centre: (2,) its fitted centre.
        """
        n = len(self.times)
        if n == self._fix.shape[1]:
            self._fix = np.concatenate([self._fix, np.empty_like(self._fix)], axis=1)
        self._fix[0, n] = t
        self._fix[1, n] = centre[0]
        self._fix[2, n] = centre[1]
        self.times.append(t)
        self.centres.append(centre)

    def velocity(self, window: int) -> tuple[float, float]:
        """Least-squares velocity over the last ``window`` fixes (0 with fewer than 2).

        Computed once per fix and window (fixes are only ever appended), compiled.

        Args:
            window: how many of the last fixes.

        Returns:
            ``(vx, vy)`` (m/s).
        """
        n = len(self.times)
        key = (n, window)
        cached = self._velocities.get(key)
        if cached is None:
            cached = (0.0, 0.0)
            if n >= 2:
                fix = self._fix
                cached = _slope(fix[0], fix[1], fix[2], max(n - window, 0), n)
            if len(self._velocities) > 8:
                self._velocities.clear()
            self._velocities[key] = cached
        return cached
