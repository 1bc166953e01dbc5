"""The exact shortest path among circles: a tangent visibility graph and Dijkstra.

The shortest collision-free path from a point to a point among disjoint or
overlapping circles consists of straight segments tangent to circles and arcs along
their boundaries. The graph's nodes are the tangent points (from start and goal to each
circle, and the four bitangents of each pair); its edges are the tangent segments that
cross no circle and the arcs between consecutive tangent points on a circle that no
other circle covers. This is the oracle of the benchmarks: for the paper's static
scene (circles inflated by r_MR = 0.5) it gives 14.5249 m.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from psomfb.geometry import point_segment_distance

_EPS = 1e-9


@dataclass
class ShortestPath:
    """The oracle's answer.

    Attributes:
        length: path length (m).
        points: (K, 2) polyline, arcs drawn as chords every ~2 degrees (so it cuts
            inside a circle by at most r (1 - cos 1 deg) = 1.5e-4 r).
        waypoints: (W, 2) the graph nodes visited, start and goal included.
    """

    length: float
    points: np.ndarray
    waypoints: np.ndarray


def _segment_clear(a: np.ndarray, b: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                   tol: float) -> bool:
    if len(radii) == 0:
        return True
    d = point_segment_distance(centers, a[None, :], b[None, :])
    return bool(np.all(d >= radii - tol))


def _inside_any(p: np.ndarray, centers: np.ndarray, radii: np.ndarray, skip: int,
                tol: float) -> bool:
    if len(radii) == 0:
        return False
    d = np.linalg.norm(centers - p, axis=1) - radii
    if skip >= 0:
        d[skip] = np.inf
    return bool(np.any(d < -tol))


def _point_tangents(p: np.ndarray, c: np.ndarray, r: float) -> list[float]:
    """Angles (on the circle) of the tangent points from p; [] if p is inside."""
    d = float(np.hypot(*(p - c)))
    if d <= r:
        return []
    base = math.atan2(p[1] - c[1], p[0] - c[0])
    off = math.acos(r / d)
    return [base + off, base - off]


def _bitangents(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float
                ) -> list[tuple[float, float]]:
    """(angle on circle 1, angle on circle 2) of the (up to four) common tangents."""
    d = float(np.hypot(*(c2 - c1)))
    if d <= _EPS:
        return []
    base = math.atan2(c2[1] - c1[1], c2[0] - c1[0])
    out = []
    if d > abs(r1 - r2):  # external tangents
        phi = math.acos((r1 - r2) / d)
        out += [(base + phi, base + phi), (base - phi, base - phi)]
    if d > r1 + r2:  # internal tangents
        phi = math.acos((r1 + r2) / d)
        out += [(base + phi, base + phi + math.pi), (base - phi, base - phi + math.pi)]
    return out


def shortest_path(start: np.ndarray, goal: np.ndarray, centers: np.ndarray,
                  radii: np.ndarray, tol: float = 1e-7) -> ShortestPath | None:
    """The shortest path from start to goal that never enters a circle.

    Args:
        start: (2,) start point, outside every circle.
        goal: (2,) goal point, outside every circle.
        centers: (M, 2) circle centres.
        radii: (M,) radii (already inflated by the robot radius).
        tol: slack allowed for tangency (m).

    Returns:
        The path, or None where no path exists (or start/goal lie inside a circle).
    """
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    if _inside_any(start, centers, radii, -1, tol) or _inside_any(goal, centers, radii, -1, tol):
        return None
    if _segment_clear(start, goal, centers, radii, tol):
        pts = np.array([start, goal])
        return ShortestPath(float(np.hypot(*(goal - start))), pts, pts)

    # nodes: 0 = start, 1 = goal, then tangent points (circle index, angle)
    coords: list[np.ndarray] = [start, goal]
    circle_of: list[int] = [-1, -1]
    angle_of: list[float] = [0.0, 0.0]
    edges: dict[int, list[tuple[int, float]]] = {0: [], 1: []}

    def add_node(i: int, a: float) -> int | None:
        p = centers[i] + radii[i] * np.array([math.cos(a), math.sin(a)])
        if _inside_any(p, centers, radii, i, tol):
            return None
        coords.append(p)
        circle_of.append(i)
        angle_of.append(a)
        edges[len(coords) - 1] = []
        return len(coords) - 1

    def link(u: int, v: int) -> None:
        if _segment_clear(coords[u], coords[v], centers, radii, tol):
            w = float(np.hypot(*(coords[u] - coords[v])))
            edges[u].append((v, w))
            edges[v].append((u, w))

    m = len(radii)
    for i in range(m):
        for end in (0, 1):
            for a in _point_tangents(coords[end], centers[i], radii[i]):
                k = add_node(i, a)
                if k is not None:
                    link(end, k)
    for i in range(m):
        for j in range(i + 1, m):
            for a1, a2 in _bitangents(centers[i], radii[i], centers[j], radii[j]):
                u = add_node(i, a1)
                v = add_node(j, a2)
                if u is not None and v is not None:
                    link(u, v)
    # arcs between consecutive tangent points on each circle
    arcs: dict[tuple[int, int], tuple[int, float, float]] = {}
    by_circle: dict[int, list[int]] = {}
    for k in range(2, len(coords)):
        by_circle.setdefault(circle_of[k], []).append(k)
    for i, nodes in by_circle.items():
        nodes.sort(key=lambda k: angle_of[k] % (2 * math.pi))
        for a_idx in range(len(nodes)):
            u, v = nodes[a_idx], nodes[(a_idx + 1) % len(nodes)]
            if u == v:
                continue
            a0 = angle_of[u] % (2 * math.pi)
            a1 = angle_of[v] % (2 * math.pi)
            span = (a1 - a0) % (2 * math.pi)
            samples = a0 + np.linspace(0.0, span, 17)[1:-1]
            arc = centers[i] + radii[i] * np.stack([np.cos(samples), np.sin(samples)], axis=1)
            if len(samples) and any(_inside_any(q, centers, radii, i, tol) for q in arc):
                continue
            w = radii[i] * span
            edges[u].append((v, w))
            edges[v].append((u, w))
            arcs[(u, v)] = (i, a0, span)
            arcs[(v, u)] = (i, a1, -span)

    # Dijkstra
    dist = {0: 0.0}
    prev: dict[int, int] = {}
    heap = [(0.0, 0)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == 1:
            break
        if d > dist.get(u, math.inf):
            continue
        for v, w in edges[u]:
            nd = d + w
            if nd < dist.get(v, math.inf) - 1e-12:
                dist[v] = nd
                prev[v] = u
                heapq.heappush(heap, (nd, v))
    if 1 not in dist:
        return None
    order = [1]
    while order[-1] != 0:
        order.append(prev[order[-1]])
    order.reverse()
    points = [coords[order[0]]]
    for u, v in zip(order, order[1:], strict=False):
        arc = arcs.get((u, v))  # a chord between two points of one circle is never clear
        if arc is not None:
            i, a0, span = arc
            steps = max(2, int(abs(span) / math.radians(2)) + 1)
            for a in np.linspace(a0, a0 + span, steps)[1:]:
                points.append(centers[i] + radii[i] * np.array([math.cos(a), math.sin(a)]))
            points[-1] = coords[v]
        else:
            points.append(coords[v])
    return ShortestPath(dist[1], np.array(points), np.array([coords[k] for k in order]))
