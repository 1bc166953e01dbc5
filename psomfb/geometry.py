"""Plane geometry on circles: the segment-circle quadratic of eq. 22-24, written once.

The paper writes a segment as ``y = m x + q`` (eq. 22), which fails on vertical
segments; here the point is ``p + s (q - p)``, s in [0, 1], and
``|p + s u - c|^2 = r^2`` is solved for s (eq. 23-24): ``a s^2 + b s + c = 0`` with
``a = |u|^2``, ``b = 2 u.w``, ``c = |w|^2 - r^2``, ``w = p - centre``
(:func:`segment_circle_roots`). It is read two ways:

- :func:`segment_meets`: the segment meets the closed disc (tangency included, a
  segment starting inside meets it at once). ODA's body check and the planners'
  motion checks use it.
- :func:`segment_enters`: the segment, from a start outside the circle, enters it
  (tangency included). Local Search and :func:`psomfb.local_search.clear_from` use it:
  their start is the robot, outside every planning circle by construction, and a circle
  shrunk onto the robot (radius 0 at its centre) must not block every move.

Both agree whenever the start is outside the circle.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

TWO_PI = 2.0 * math.pi


class Circles(NamedTuple):
    """Circles as the compiled functions take them.

    Attributes:
        centers: (M, 2) centres, C-contiguous float64.
        radii: (M,) radii, float64.
    """

    centers: np.ndarray
    radii: np.ndarray


def circles(centers: np.ndarray, radii: np.ndarray) -> Circles:
    """The :class:`Circles` record of any centres and radii (copied only if needed).

    Args:
        centers: (M, 2) centres (any array-like).
        radii: (M,) radii.

    Returns:
        The record, contiguous float64.
    """
    return Circles(np.ascontiguousarray(centers, dtype=float).reshape(-1, 2),
                   np.ascontiguousarray(radii, dtype=float).reshape(-1))


def row_norms(v: np.ndarray) -> np.ndarray:
    """Euclidean length along the last axis: ``sqrt(x^2 + y^2)`` row by row.

    Args:
        v: (..., 2) vectors.

    Returns:
        (...) lengths.
    """
    return np.sqrt(np.add.reduce(v * v, axis=-1))


@numba.njit(cache=True)
def clip(v: float, lo: float, hi: float) -> float:
    """``v`` clipped into [lo, hi] (NaN stays NaN).

    Args:
        v: the value.
        lo: the lowest allowed.
        hi: the highest allowed.

    Returns:
        The clipped value.
    """
    if v < lo:
        v = lo
    if v > hi:
        v = hi
    return v


@numba.njit(cache=True)
def wrap_angle(angle: float) -> float:
    """Wrap an angle (or an array of them) to [-pi, pi).

    Args:
        angle: radians.

    Returns:
        The same angle wrapped to [-pi, pi).
    """
    return (angle + math.pi) % TWO_PI - math.pi


@numba.njit(cache=True)
def segment_circle_roots(px: float, py: float, qx: float, qy: float, cx: float, cy: float,
                         r: float) -> tuple[float, float, float, float]:
    """Eq. 22-24 in the segment's parameter: ``a s^2 + b s + c = 0`` for p -> q and a circle.

    Args:
        px: segment start x.
        py: segment start y.
        qx: segment end x.
        qy: segment end y.
        cx: circle centre x.
        cy: circle centre y.
        r: circle radius.

    Returns:
        ``(a, b, c, disc)``, ``disc = b^2 - 4 a c`` (eq. 24's discriminant).
    """
    ux, uy = qx - px, qy - py
    wx, wy = px - cx, py - cy
    a = ux * ux + uy * uy
    b = 2.0 * (ux * wx + uy * wy)
    c = (wx * wx + wy * wy) - r * r
    return a, b, c, b * b - 4.0 * a * c


@numba.njit(cache=True)
def segment_meets(px: float, py: float, qx: float, qy: float, cx: float, cy: float,
                  r: float) -> float:
    """Where the segment p -> q first meets the closed disc: s in [0, 1], or inf.

    A tangent segment (discriminant 0) meets the circle, as the paper says; a segment
    starting inside the disc meets it at s = 0; a zero-length segment is a point.

    Args:
        px: segment start x.
        py: segment start y.
        qx: segment end x.
        qy: segment end y.
        cx: circle centre x.
        cy: circle centre y.
        r: circle radius.

    Returns:
        The first contact's parameter, ``inf`` where they do not meet.
    """
    a, b, c, disc = segment_circle_roots(px, py, qx, qy, cx, cy, r)
    if a <= 1e-18:  # a point: it meets a disc it lies in
        return 0.0 if c <= 0.0 else math.inf
    if disc < 0.0:
        return math.inf
    root = math.sqrt(disc)
    s1 = (-b - root) / (2.0 * a)  # eq. 24, both roots
    s2 = (-b + root) / (2.0 * a)
    if s1 <= 1.0 and s2 >= 0.0:
        return max(s1, 0.0)
    return math.inf


@numba.njit(cache=True)
def segment_enters(px: float, py: float, qx: float, qy: float, cx: float, cy: float,
                   r: float) -> float:
    """Where the segment p -> q, from p outside the circle, enters it: s in [0, 1], or inf.

    With p outside (``c > 0``) both roots of eq. 24 have the sign of ``-b``, so the
    segment enters when it heads toward the centre (``b < 0``) and the first root is
    within reach. A circle p lies on or in is met only by a segment heading inward; a
    zero-length segment (under 1 nm) enters none.

    Args:
        px: segment start x.
        py: segment start y.
        qx: segment end x.
        qy: segment end y.
        cx: circle centre x.
        cy: circle centre y.
        r: circle radius.

    Returns:
        The entry's parameter s1, ``inf`` where the segment does not enter.
    """
    a, b, _, disc = segment_circle_roots(px, py, qx, qy, cx, cy, r)
    if a <= 1e-18 or disc < 0.0 or b >= 0.0:  # a point enters nothing
        return math.inf
    s1 = (-b - math.sqrt(disc)) / (2.0 * a)
    return s1 if s1 <= 1.0 else math.inf


@numba.njit(cache=True)
def ray_entry(px: float, py: float, dx: float, dy: float, cx: float, cy: float,
              radius: float) -> float:
    """Distance along a ray from (px, py) to where it enters a circle: a rangefinder's reading.

    ``|p + s u - c|^2 = r^2`` with ``|u| = 1``: ``s^2 - 2 b s + c = 0``, ``b = u.(c - p)``,
    ``c = |c - p|^2 - r^2``, so ``s = b - sqrt(b^2 - c)``. Tangency rule: a ray that only
    touches the circle (``b^2 - c == 0``) misses it, and a ray from on or inside the
    circle (``c <= 0``) reads nothing of it; an entry must lie ahead (``s > 0``).

    Args:
        px: ray origin x.
        py: ray origin y.
        dx: unit direction x.
        dy: unit direction y.
        cx: circle centre x.
        cy: circle centre y.
        radius: circle radius.

    Returns:
        The distance s to the entry, ``inf`` where the ray misses.
    """
    rx, ry = cx - px, cy - py
    b = dx * rx + dy * ry
    c = (rx * rx + ry * ry) - radius * radius
    disc = b * b - c
    if disc > 0.0 and c > 0.0:
        entry = b - math.sqrt(disc)
        if entry > 0.0:
            return entry
    return math.inf


def segments_clear(
    start: np.ndarray, end: np.ndarray, centers: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """Whether each segment stays strictly outside every circle.

    Args:
        start: (2,) or (N, 2) segment starts.
        end: (N, 2) segment ends.
        centers: (M, 2) circle centres.
        radii: (M,) circle radii.

    Returns:
        (N,) True where the segment meets no circle (tangency counts as meeting).
    """
    end = np.ascontiguousarray(np.atleast_2d(end), dtype=float)
    if len(centers) == 0:
        return np.ones(len(end), dtype=bool)
    start = np.ascontiguousarray(start, dtype=float).reshape(-1, 2)  # one, or one per end
    c = circles(centers, radii)
    return segments_clear_kernel(start, end, c.centers, c.radii)


@numba.njit(cache=True)
def segments_clear_kernel(start: np.ndarray, end: np.ndarray, centers: np.ndarray,
                          radii: np.ndarray) -> np.ndarray:
    """:func:`segments_clear` for compiled callers (every array C-contiguous float64).

    Args:
        start: (1, 2) or (N, 2) segment starts: one shared by all ends, or one per end.
        end: (N, 2) segment ends.
        centers: (M, 2) circle centres.
        radii: (M,) circle radii.

    Returns:
        (N,) True where the segment meets no circle.
    """
    out = np.ones(len(end), dtype=np.bool_)
    shared = len(start) == 1
    for n in range(len(end)):
        k = 0 if shared else n
        for m in range(len(radii)):
            if segment_meets(start[k, 0], start[k, 1], end[n, 0], end[n, 1], centers[m, 0],
                             centers[m, 1], radii[m]) < math.inf:
                out[n] = False
                break
    return out


@numba.njit(cache=True)
def point_segment_gap(x: float, y: float, ax: float, ay: float, bx: float,
                      by: float) -> float:
    """Distance from the point (x, y) to the segment a -> b.

    Args:
        x: point x.
        y: point y.
        ax: segment start x.
        ay: segment start y.
        bx: segment end x.
        by: segment end y.

    Returns:
        The distance.
    """
    ux, uy = bx - ax, by - ay
    uu = ux * ux + uy * uy
    s = ((x - ax) * ux + (y - ay) * uy) / uu if uu > 0 else 0.0
    s = min(max(s, 0.0), 1.0)
    dx = x - (ax + s * ux)
    dy = y - (ay + s * uy)
    return math.sqrt(dx * dx + dy * dy)
