"""Plane geometry on circles, vectorised over points, segments and circles."""

from __future__ import annotations

import math

import numba
import numpy as np

TWO_PI = 2.0 * np.pi


def row_norms(v: np.ndarray) -> np.ndarray:
    """Euclidean length along the last axis: ``np.linalg.norm(v, axis=-1)``, the same sums.

    Without ``norm``'s argument handling, which costs more than the arithmetic on the
    few points of a control tick.

    Args:
        v: (..., 2) vectors.

    Returns:
        (...) lengths.
    """
    return np.sqrt(np.add.reduce(v * v, axis=-1))


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap angles to [-pi, pi).

    Args:
        angle: angles in radians, any shape.

    Returns:
        The same angles wrapped to [-pi, pi).
    """
    return (np.asarray(angle) + np.pi) % TWO_PI - np.pi


def segment_circle_entry(
    start: np.ndarray, end: np.ndarray, centers: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """Where segments first meet circles, by the quadratic of eq. 22-24 in parametric form.

    The paper writes the segment as ``y = m x + q`` (eq. 22), which fails on vertical
    segments; here the point is ``start + s (end - start)``, s in [0, 1], and
    ``|start + s u - c|^2 = r^2`` is solved for s (eq. 23-24). A tangent segment
    (discriminant 0) meets the circle, as the paper says.

    Args:
        start: (2,) or (N, 2) segment starts.
        end: (N, 2) segment ends.
        centers: (M, 2) circle centres.
        radii: (M,) circle radii.

    Returns:
        (N, M) parameter s in [0, 1] of the first contact, ``inf`` where the segment
        and circle do not meet. A segment starting inside a circle meets it at s = 0.
    """
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    u = end - start  # (N, 2)
    if start.ndim == 1:
        start = np.broadcast_to(start, u.shape)
    w = start[:, None, :] - centers[None, :, :]  # (N, M, 2)
    a = np.einsum("ni,ni->n", u, u)[:, None]  # (N, 1)
    b = 2.0 * np.einsum("ni,nmi->nm", u, w)  # (N, M)
    c = np.einsum("nmi,nmi->nm", w, w) - radii[None, :] ** 2  # (N, M)
    disc = b * b - 4.0 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(np.maximum(disc, 0.0))
        s1 = (-b - root) / (2.0 * a)
        s2 = (-b + root) / (2.0 * a)
    meets = (disc >= 0.0) & (s1 <= 1.0) & (s2 >= 0.0)
    degenerate = a <= 1e-18  # zero-length segment: it meets a circle it lies in
    meets = np.where(degenerate, c <= 0.0, meets)
    entry = np.where(degenerate, 0.0, np.clip(s1, 0.0, 1.0))
    return np.where(meets, entry, np.inf)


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
    return segments_clear_kernel(start, end, np.ascontiguousarray(centers, dtype=float),
                           np.ascontiguousarray(radii, dtype=float))


@numba.njit(cache=True)
def segments_clear_kernel(start: np.ndarray, end: np.ndarray, centers: np.ndarray,
                          radii: np.ndarray) -> np.ndarray:
    """:func:`segments_clear` compiled (callable from other kernels).

    :func:`segment_circle_entry`'s test, pair by pair. ``start`` holds one start per
    end, or one shared by all; every array C-contiguous float64.

    Args:
        start: (1, 2) or (N, 2) segment starts.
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
        ux, uy = end[n, 0] - start[k, 0], end[n, 1] - start[k, 1]
        a = ux * ux + uy * uy
        for m in range(len(radii)):
            wx, wy = start[k, 0] - centers[m, 0], start[k, 1] - centers[m, 1]
            c = (wx * wx + wy * wy) - radii[m] ** 2
            if a <= 1e-18:  # zero-length segment: it meets a circle it lies in
                meets = c <= 0.0
            else:
                b = 2.0 * (ux * wx + uy * wy)
                disc = b * b - 4.0 * a * c
                root = math.sqrt(max(disc, 0.0))
                meets = (disc >= 0.0 and (-b - root) / (2.0 * a) <= 1.0
                         and (-b + root) / (2.0 * a) >= 0.0)
            if meets:
                out[n] = False
                break
    return out


def point_segment_distance(point: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Distance from points to segments.

    Args:
        point: (..., 2) points.
        start: (..., 2) segment starts (broadcast against ``point``).
        end: (..., 2) segment ends.

    Returns:
        (...) distances.
    """
    u = end - start
    uu = np.sum(u * u, axis=-1)
    s = np.where(uu > 0, np.sum((point - start) * u, axis=-1) / np.where(uu > 0, uu, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    closest = start + s[..., None] * u
    return np.linalg.norm(point - closest, axis=-1)


def path_min_clearance(path: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> float:
    """Smallest distance from a polyline to the boundary of any circle (negative inside).

    Args:
        path: (K, 2) polyline vertices, K >= 1.
        centers: (M, 2) circle centres.
        radii: (M,) circle radii.

    Returns:
        min over segments and circles of ``distance(centre, segment) - radius``;
        ``inf`` with no circles.
    """
    path = np.asarray(path, dtype=float)
    if len(centers) == 0:
        return float("inf")
    if len(path) == 1:
        return float(np.min(np.linalg.norm(path[0] - centers, axis=1) - radii))
    a = path[:-1, None, :]
    b = path[1:, None, :]
    d = point_segment_distance(centers[None, :, :], a, b)  # (K-1, M)
    return float(np.min(d - radii[None, :]))
