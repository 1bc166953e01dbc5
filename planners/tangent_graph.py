"""The exact shortest path among circles: a tangent visibility graph and Dijkstra.

The shortest collision-free path from a point to a point among disjoint or
overlapping circles consists of straight segments tangent to circles and arcs along
their boundaries. The graph's nodes are the tangent points (from start and goal to each
circle, and the four bitangents of each pair) that no other circle covers; its edges
are the tangent segments that cross no circle and the arcs between consecutive tangent
points on a circle that no other circle covers. Built once, the graph answers the
shortest path and the shortest paths that keep off chosen circles (other homotopy
classes, :meth:`TangentGraph.routes`). This is the oracle of the benchmarks: for the
paper's static scene (circles inflated by r_MR = 0.5) it gives 14.5249 m.

The graph is built, searched and drawn by numba kernels (:func:`_build`,
:func:`_dijkstra`, :func:`_points`; the graph is a :class:`Graph` record): the global
planner builds up to ten graphs a plan. Their arithmetic is the closed form of each
tangent, point by point; ``tests/test_oracle.py`` checks the paths on worlds solved by
hand and the kernels run as plain Python (``NUMBA_DISABLE_JIT=1``) against compiled.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from psomfb.geometry import segments_clear_kernel

#: Arcs are drawn as chords of at most this angle (rad) in :attr:`ShortestPath.points`.
ARC_STEP = math.radians(2.0)
#: Samples along each arc tested against the other circles.
ARC_SAMPLES = 15
TWO_PI = 2.0 * math.pi


@dataclass
class ShortestPath:
    """The oracle's answer.

    Attributes:
        length: path length (m).
        points: (K, 2) polyline, arcs drawn as chords every ~2 degrees (so it cuts
            inside a circle by at most r (1 - cos 1 deg) = 1.5e-4 r).
        waypoints: (W, 2) the graph nodes visited, start and goal included.
        circles: indices of the circles the path touches, in order (repeats removed).
    """

    length: float
    points: np.ndarray
    waypoints: np.ndarray
    circles: tuple[int, ...] = ()


class Graph(NamedTuple):
    """The tangent graph's arrays (see :func:`_build`).

    Attributes:
        coords: (N, 2) each node's point (0 the start, 1 the goal).
        circle_of: (N,) its circle (-1: start or goal).
        angle_of: (N,) its angle on the circle.
        valid: (N,) no other circle covers it.
        blocked: (2,) start and goal lie inside a circle.
        indptr: (N + 1,) node u's adjacency entries are ``indptr[u]:indptr[u + 1]``.
        to: (E,) the node each entry reaches.
        weight: (E,) its length (m).
        arc_circle: (E,) for an arc its circle (-1: a segment).
        arc_from: (E,) the arc's starting angle.
        arc_span: (E,) its signed span (rad).
    """

    coords: np.ndarray
    circle_of: np.ndarray
    angle_of: np.ndarray
    valid: np.ndarray
    blocked: np.ndarray
    indptr: np.ndarray
    to: np.ndarray
    weight: np.ndarray
    arc_circle: np.ndarray
    arc_from: np.ndarray
    arc_span: np.ndarray


@numba.njit(cache=True)
def _inside_other(x: float, y: float, own: int, centers: np.ndarray, radii: np.ndarray,
                  tol: float) -> bool:
    """Whether (x, y) lies deeper than ``tol`` inside a circle other than ``own``."""
    for m in range(len(radii)):
        if m == own:
            continue
        dx, dy = x - centers[m, 0], y - centers[m, 1]
        if math.sqrt(dx * dx + dy * dy) - radii[m] < -tol:
            return True
    return False


@numba.njit(cache=True)
def _acos_ratio(num: float, den: float) -> float:
    """``arccos(clip(num / max(den, 1e-300), -1, 1))``."""
    return math.acos(min(max(num / max(den, 1e-300), -1.0), 1.0))


@numba.njit(cache=True)
def _build(ends: np.ndarray, c: np.ndarray, r: np.ndarray, tol: float) -> tuple:
    """The graph's nodes and its adjacency (compressed rows).

    Nodes: 0 the start, 1 the goal, then the tangent points from the start and the goal
    to each circle they are outside of (the left tangents, then the right), then the
    four bitangents of every pair (outer left, outer right, inner left, inner right),
    each block the first circle's points, then the second's. Edges, in this order: the
    tangent segments that enter no circle, the direct segment from start to goal, then
    the arcs between consecutive tangent points of each circle that no other circle
    covers. Each edge is two entries, one per direction, in the order the edges come.

    Returns:
        The fields of a :class:`Graph` (a plain tuple: numba boxes a NamedTuple it
        returns through a Python call).
    """
    m = len(r)
    n_max = 2 + 4 * m + 4 * m * (m - 1)
    circle_of = np.full(n_max, -1, dtype=np.int64)
    angle_of = np.zeros(n_max)
    seg_u = np.empty(n_max, dtype=np.int64)
    seg_v = np.empty(n_max, dtype=np.int64)
    n, n_seg = 2, 0
    for sign in (1.0, -1.0):  # tangents from start and goal
        for e in range(2):
            for i in range(m):
                rx, ry = ends[e, 0] - c[i, 0], ends[e, 1] - c[i, 1]
                d = math.sqrt(rx * rx + ry * ry)
                if d > r[i]:
                    circle_of[n] = i
                    angle_of[n] = math.atan2(ry, rx) + sign * _acos_ratio(r[i], d)
                    seg_u[n_seg], seg_v[n_seg] = e, n
                    n += 1
                    n_seg += 1
    n_pair = m * (m - 1) // 2
    pi_, pj = np.empty(n_pair, dtype=np.int64), np.empty(n_pair, dtype=np.int64)
    dd, bb = np.empty(n_pair), np.empty(n_pair)  # centre distance and bearing of each pair
    k = 0
    for i in range(m):
        for j in range(i + 1, m):
            dx, dy = c[j, 0] - c[i, 0], c[j, 1] - c[i, 1]
            pi_[k], pj[k] = i, j
            dd[k], bb[k] = math.sqrt(dx * dx + dy * dy), math.atan2(dy, dx)
            k += 1
    for kind in range(4):  # bitangents of every pair: outer left, outer right, inner l., r.
        ok = np.empty(n_pair, dtype=np.bool_)
        for k in range(n_pair):
            i, j = pi_[k], pj[k]
            ok[k] = dd[k] > abs(r[i] - r[j]) if kind < 2 else dd[k] > r[i] + r[j]
        first, count = n, int(np.count_nonzero(ok))
        at = 0
        for k in range(n_pair):
            if not ok[k]:
                continue
            i, j = pi_[k], pj[k]
            if kind < 2:
                phi = _acos_ratio(r[i] - r[j], dd[k])
                a1 = bb[k] + phi if kind == 0 else bb[k] - phi
                a2 = a1
            else:
                phi = _acos_ratio(r[i] + r[j], dd[k])
                a1 = bb[k] + phi if kind == 2 else bb[k] - phi
                a2 = a1 + math.pi
            circle_of[first + at], angle_of[first + at] = i, a1
            circle_of[first + count + at], angle_of[first + count + at] = j, a2
            seg_u[n_seg], seg_v[n_seg] = first + at, first + count + at
            n_seg += 1
            at += 1
        n = first + 2 * count
    seg_u[n_seg], seg_v[n_seg] = 0, 1
    n_seg += 1
    circle_of, angle_of = circle_of[:n].copy(), angle_of[:n].copy()
    coords = np.empty((n, 2))
    coords[:2] = ends
    for u in range(2, n):
        i = circle_of[u]
        coords[u, 0] = c[i, 0] + r[i] * math.cos(angle_of[u])
        coords[u, 1] = c[i, 1] + r[i] * math.sin(angle_of[u])
    valid = np.ones(n, dtype=np.bool_)
    for u in range(2, n):
        valid[u] = not _inside_other(coords[u, 0], coords[u, 1], circle_of[u], c, r, tol)
    blocked = np.zeros(2, dtype=np.bool_)
    for e in range(2):
        blocked[e] = _inside_other(ends[e, 0], ends[e, 1], -1, c, r, tol)
    # undirected edges: the clear segments, then the free arcs
    e_max = n_seg + 2 * n
    eu, ev = np.empty(e_max, dtype=np.int64), np.empty(e_max, dtype=np.int64)
    ew, e_circle = np.empty(e_max), np.full(e_max, -1, dtype=np.int64)
    e_from, e_to_angle, e_span = np.zeros(e_max), np.zeros(e_max), np.zeros(e_max)
    n_edge = 0
    # A tangent segment touches its circles: it is clear when it meets no circle
    # shrunk by the tangency slack (psomfb.geometry's segment-circle test, eq. 22-24).
    candidate = np.empty(n_seg, dtype=np.int64)
    n_cand = 0
    for s in range(n_seg):
        if valid[seg_u[s]] and valid[seg_v[s]]:
            candidate[n_cand] = s
            n_cand += 1
    seg_from, seg_to = np.empty((n_cand, 2)), np.empty((n_cand, 2))
    for k in range(n_cand):
        seg_from[k] = coords[seg_u[candidate[k]]]
        seg_to[k] = coords[seg_v[candidate[k]]]
    clear = segments_clear_kernel(seg_from, seg_to, c, np.maximum(r - tol, 0.0))
    for k in range(n_cand):
        if not clear[k]:
            continue
        a, b = seg_u[candidate[k]], seg_v[candidate[k]]
        dx, dy = coords[a, 0] - coords[b, 0], coords[a, 1] - coords[b, 1]
        eu[n_edge], ev[n_edge], ew[n_edge] = a, b, math.sqrt(dx * dx + dy * dy)
        n_edge += 1
    # arcs: each circle's valid tangent points in angular order (ties by index)
    on = np.empty(n, dtype=np.int64)
    ang = np.empty(n)
    for i in range(m):
        g = 0
        for u in range(2, n):
            if circle_of[u] == i and valid[u]:
                a = angle_of[u] % TWO_PI
                p = g
                while p > 0 and ang[p - 1] > a:  # stable insertion
                    on[p], ang[p] = on[p - 1], ang[p - 1]
                    p -= 1
                on[p], ang[p] = u, a
                g += 1
        if g < 2:
            continue
        for p in range(g):
            q = p + 1 if p + 1 < g else 0
            span = (ang[q] - ang[p]) % TWO_PI
            free = True
            for s in range(1, ARC_SAMPLES + 1):
                th = ang[p] + span * (s / (ARC_SAMPLES + 1))
                if _inside_other(c[i, 0] + r[i] * math.cos(th), c[i, 1] + r[i] * math.sin(th),
                                 i, c, r, tol):
                    free = False
                    break
            if free:
                eu[n_edge], ev[n_edge], ew[n_edge] = on[p], on[q], r[i] * span
                e_circle[n_edge], e_from[n_edge], e_to_angle[n_edge] = i, ang[p], ang[q]
                e_span[n_edge] = span
                n_edge += 1
    # compressed rows: each edge's two directions, in edge order
    indptr = np.zeros(n + 1, dtype=np.int64)
    for e in range(n_edge):
        indptr[eu[e] + 1] += 1
        indptr[ev[e] + 1] += 1
    for u in range(n):
        indptr[u + 1] += indptr[u]
    fill = indptr[:-1].copy()
    to = np.empty(2 * n_edge, dtype=np.int64)
    weight = np.empty(2 * n_edge)
    arc_circle = np.empty(2 * n_edge, dtype=np.int64)
    arc_from, arc_span = np.empty(2 * n_edge), np.empty(2 * n_edge)
    for e in range(n_edge):
        for a, b, a0, span in ((eu[e], ev[e], e_from[e], e_span[e]),
                               (ev[e], eu[e], e_to_angle[e], -e_span[e])):
            k = fill[a]
            fill[a] += 1
            to[k], weight[k], arc_circle[k] = b, ew[e], e_circle[e]
            arc_from[k], arc_span[k] = a0, span
    return (coords, circle_of, angle_of, valid, blocked, indptr, to, weight, arc_circle,
            arc_from, arc_span)


@numba.njit(cache=True)
def _dijkstra(indptr: np.ndarray, to: np.ndarray, weight: np.ndarray,
              circle_of: np.ndarray, avoid: np.ndarray) -> tuple[float, np.ndarray]:
    """Dijkstra from node 0 to node 1, never entering a node of an avoided circle.

    Takes the :class:`Graph`'s arrays it reads, not the record: numba's dispatcher
    types plain arrays in C, a NamedTuple field by field in Python.

    Returns:
        ``(length, entries)``: the path's length (inf: none) and the adjacency entries
        it takes, from the start.
    """
    n = len(indptr) - 1
    dist = np.full(n, np.inf)
    prev = np.full(n, -1, dtype=np.int64)  # the node and the entry that reached each node
    via = np.full(n, -1, dtype=np.int64)
    dist[0] = 0.0
    heap = [(0.0, 0)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == 1:
            break
        if d > dist[u]:
            continue
        for k in range(indptr[u], indptr[u + 1]):
            v = to[k]
            if circle_of[v] >= 0 and avoid[circle_of[v]]:
                continue
            nd = d + weight[k]
            if nd < dist[v] - 1e-12:
                dist[v] = nd
                prev[v], via[v] = u, k
                heapq.heappush(heap, (nd, v))
    if not np.isfinite(dist[1]):
        return np.inf, np.zeros(0, dtype=np.int64)
    count, u = 0, 1
    while u != 0:
        count += 1
        u = prev[u]
    entries = np.empty(count, dtype=np.int64)
    u = 1
    for p in range(count - 1, -1, -1):
        entries[p] = via[u]
        u = prev[u]
    return dist[1], entries


@numba.njit(cache=True)
def _points(entries: np.ndarray, to: np.ndarray, arc_circle: np.ndarray,
            arc_from: np.ndarray, arc_span: np.ndarray, coords: np.ndarray,
            centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(K, 2) polyline of a path: its nodes, and its arcs as chords (the :class:`Graph`'s).

    Each arc is drawn as chords of at most ``ARC_STEP``, at the angles ``np.linspace``
    gives between the arc's ends.
    """
    steps = np.empty(len(entries), dtype=np.int64)
    total = 1
    for p in range(len(entries)):
        k = entries[p]
        steps[p] = max(2, math.ceil(abs(arc_span[k]) / ARC_STEP) + 1) if arc_circle[k] >= 0 else 2
        total += steps[p] - 1
    out = np.empty((total, 2))
    out[0] = coords[0]
    at = 1
    for p in range(len(entries)):
        k = entries[p]
        i = arc_circle[k]
        if i >= 0:  # a chord between two points of one circle is never clear
            a0 = arc_from[k]
            step = ((a0 + arc_span[k]) - a0) / (steps[p] - 1)
            for q in range(1, steps[p] - 1):
                th = q * step + a0
                out[at, 0] = centers[i, 0] + radii[i] * math.cos(th)
                out[at, 1] = centers[i, 1] + radii[i] * math.sin(th)
                at += 1
        out[at] = coords[to[k]]
        at += 1
    return out


class TangentGraph:
    """The tangent visibility graph of start, goal and circles."""

    def __init__(self, start: np.ndarray, goal: np.ndarray, centers: np.ndarray,
                 radii: np.ndarray, tol: float = 1e-7) -> None:
        """Build the graph.

        Args:
            start: (2,) start point.
            goal: (2,) goal point.
            centers: (M, 2) circle centres.
            radii: (M,) radii (already inflated by the robot radius).
            tol: slack allowed for tangency (m).
        """
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        self.centers = np.ascontiguousarray(centers, dtype=float).reshape(-1, 2)
        self.radii = np.ascontiguousarray(radii, dtype=float).reshape(-1)
        self.tol = tol
        self.graph = Graph(*_build(np.stack([self.start, self.goal]), self.centers,
                                   self.radii, float(tol)))
        self.coords, self.circle_of = self.graph.coords, self.graph.circle_of
        self.blocked_ends = self.graph.blocked

    def shortest(self, avoid: frozenset[int] = frozenset()) -> ShortestPath | None:
        """Dijkstra from start to goal.

        Args:
            avoid: circles whose tangent points the path may not use (it keeps off them,
                passing them on either side at a distance or going round another way).

        Returns:
            The path, or None where none exists (or start or goal lies in a circle).
        """
        if self.blocked_ends.any():
            return None
        mask = np.zeros(len(self.radii), dtype=bool)
        mask[list(avoid)] = True
        g = self.graph
        length, entries = _dijkstra(g.indptr, g.to, g.weight, g.circle_of, mask)
        if not np.isfinite(length):
            return None
        return self._path(entries, float(length))

    def _path(self, entries: np.ndarray, length: float) -> ShortestPath:
        """The path that takes these adjacency entries from the start."""
        order = np.concatenate([np.zeros(1, dtype=np.int64), self.graph.to[entries]])
        g = self.graph
        points = _points(entries, g.to, g.arc_circle, g.arc_from, g.arc_span, g.coords,
                         self.centers, self.radii)
        touched: list[int] = []
        for ci in self.circle_of[order].tolist():
            if ci >= 0 and (not touched or touched[-1] != ci):
                touched.append(ci)
        return ShortestPath(length, points, self.coords[order], tuple(touched))

    def routes(self, k: int) -> list[ShortestPath]:
        """Up to k short routes in different homotopy classes, shortest first.

        The shortest path, then, for every circle it touches, the shortest path that
        keeps off that circle (passing it on the other side or round another
        obstacle), then the same for the new routes, until k distinct routes are found.

        Args:
            k: most routes returned.

        Returns:
            Routes ordered by length (empty if none exists).
        """
        best = self.shortest()
        if best is None:
            return []
        found = [best]
        frontier = [(frozenset(), best)]
        tried: set[frozenset[int]] = {frozenset()}
        while frontier and len(found) < k:
            avoid, route = frontier.pop(0)
            for ci in route.circles:
                key = avoid | {ci}
                if key in tried:
                    continue
                tried.add(key)
                alt = self.shortest(key)
                if alt is None:
                    continue
                if all(abs(alt.length - f.length) > 1e-6 for f in found):
                    found.append(alt)
                    frontier.append((key, alt))
                if len(found) >= k:
                    break
        return sorted(found, key=lambda s: s.length)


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
    return TangentGraph(start, goal, centers, radii, tol).shortest()
