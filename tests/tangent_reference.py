"""A NumPy construction of the tangent graph, the reference for the compiled one.

``planners/tangent_graph.py`` builds the same graph in numba kernels, point by point;
``tests/test_oracle.py`` holds the two to the same nodes, edges and shortest paths. This
form computes each kind of node and each test for all candidates at once.
"""

import heapq
import math
from collections.abc import Callable

import numpy as np

from planners.tangent_graph import ARC_SAMPLES
from psomfb.geometry import point_segment_distance


# libm's atan2, acos, cos and sin, element by element. The compiled graph calls libm;
# NumPy's own vectorised arctan2, arccos, cos and sin are other implementations on CPUs
# with AVX-512, which differ from libm's in the last bit on some inputs.
def _libm(f: Callable[..., float], arity: int) -> Callable[..., np.ndarray]:
    each = np.frompyfunc(f, arity, 1)
    return lambda *x: np.asarray(each(*x), dtype=float)


_atan2, _acos, _cos, _sin = (_libm(math.atan2, 2), _libm(math.acos, 1), _libm(math.cos, 1),
                             _libm(math.sin, 1))


def _inside_others(p: np.ndarray, own: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                   tol: float) -> np.ndarray:
    """(N,) True where point p[n] lies inside a circle other than ``own[n]``."""
    if len(radii) == 0:
        return np.zeros(len(p), dtype=bool)
    d = np.linalg.norm(p[:, None, :] - centers[None], axis=-1) - radii[None]
    rows = np.flatnonzero(own >= 0)
    d[rows, own[rows]] = np.inf
    return np.any(d < -tol, axis=1)


def _clear(a: np.ndarray, b: np.ndarray, centers: np.ndarray, radii: np.ndarray,
           tol: float) -> np.ndarray:
    """(E,) True where segment a[e]-b[e] enters no circle."""
    if len(radii) == 0 or len(a) == 0:
        return np.ones(len(a), dtype=bool)
    d = point_segment_distance(centers[None], a[:, None], b[:, None])  # (E, M)
    return np.all(d >= radii[None] - tol, axis=1)


class ReferenceGraph:
    """The tangent visibility graph, built with NumPy: nodes, ``adj`` lists and ``arcs``."""

    def __init__(self, start: np.ndarray, goal: np.ndarray, centers: np.ndarray,
                 radii: np.ndarray, tol: float = 1e-7) -> None:
        """Build it from the arguments of :class:`planners.tangent_graph.TangentGraph`."""
        c = np.asarray(centers, dtype=float).reshape(-1, 2)
        r = np.asarray(radii, dtype=float).reshape(-1)
        self.start, self.goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
        self.centers, self.radii, self.tol = c, r, tol
        m = len(r)
        ends = np.stack([self.start, self.goal])
        self.blocked_ends = _inside_others(ends, np.array([-1, -1]), c, r, tol)
        circle = [np.array([-1, -1])]
        angle = [np.zeros(2)]
        seg_u: list[np.ndarray] = []  # candidate straight edges, as node indices
        seg_v: list[np.ndarray] = []
        n = 2
        # Tangents from start and goal to every circle they are outside of.
        if m:
            rel = ends[:, None, :] - c[None]  # (2, M, 2)
            d = np.linalg.norm(rel, axis=-1)
            out = d > r[None]
            base = _atan2(rel[..., 1], rel[..., 0])
            off = _acos(np.clip(r[None] / np.maximum(d, 1e-300), -1.0, 1.0))
            e_idx, i_idx = np.nonzero(out)
            for sign in (1.0, -1.0):
                a = base[e_idx, i_idx] + sign * off[e_idx, i_idx]
                circle.append(i_idx)
                angle.append(a)
                seg_u.append(e_idx)
                seg_v.append(n + np.arange(len(a)))
                n += len(a)
            # Bitangents of every pair.
            i, j = np.triu_indices(m, 1)
            dc = c[j] - c[i]
            dd = np.linalg.norm(dc, axis=1)
            bb = _atan2(dc[:, 1], dc[:, 0])
            ext = dd > np.abs(r[i] - r[j])
            phi_e = _acos(np.clip((r[i] - r[j]) / np.maximum(dd, 1e-300), -1.0, 1.0))
            inn = dd > r[i] + r[j]
            phi_i = _acos(np.clip((r[i] + r[j]) / np.maximum(dd, 1e-300), -1.0, 1.0))
            for ok, a1, a2 in ((ext, bb + phi_e, bb + phi_e), (ext, bb - phi_e, bb - phi_e),
                               (inn, bb + phi_i, bb + phi_i + math.pi),
                               (inn, bb - phi_i, bb - phi_i + math.pi)):
                k = np.flatnonzero(ok)
                circle += [i[k], j[k]]
                angle += [a1[k], a2[k]]
                seg_u.append(n + np.arange(len(k)))
                seg_v.append(n + len(k) + np.arange(len(k)))
                n += 2 * len(k)
        self.circle_of = np.concatenate(circle).astype(int)
        self.angle_of = np.concatenate(angle)
        cc = c[np.maximum(self.circle_of, 0)] if m else np.zeros((n, 2))
        unit = np.stack([_cos(self.angle_of), _sin(self.angle_of)], axis=1)
        coords = cc + (r[np.maximum(self.circle_of, 0)] if m else np.zeros(n))[:, None] * unit
        coords[:2] = ends
        self.coords = coords
        self.valid = ~_inside_others(coords, self.circle_of, c, r, tol)
        self.valid[:2] = True
        self.adj: list[list[tuple[int, float]]] = [[] for _ in range(n)]
        self.arcs: dict[tuple[int, int], tuple[int, float, float]] = {}
        u = np.concatenate(seg_u + [np.array([0])]).astype(int)
        v = np.concatenate(seg_v + [np.array([1])]).astype(int)
        keep = self.valid[u] & self.valid[v]
        u, v = u[keep], v[keep]
        ok = _clear(coords[u], coords[v], c, r, tol)
        w = np.linalg.norm(coords[u] - coords[v], axis=1)
        for a, b, length in zip(u[ok].tolist(), v[ok].tolist(), w[ok].tolist(), strict=True):
            self.adj[a].append((b, length))
            self.adj[b].append((a, length))
        self._add_arcs()

    def _add_arcs(self) -> None:
        """Edges along each circle between consecutive tangent points."""
        nodes = np.flatnonzero(self.valid & (self.circle_of >= 0))
        if len(nodes) == 0:
            return
        two_pi = 2.0 * math.pi
        ang = self.angle_of[nodes] % two_pi
        order = np.lexsort((ang, self.circle_of[nodes]))
        nodes, ang = nodes[order], ang[order]
        circ = self.circle_of[nodes]
        # successor on the same circle (wrapping around)
        first = np.r_[True, circ[1:] != circ[:-1]]
        group_start = np.maximum.accumulate(np.where(first, np.arange(len(nodes)), 0))
        last = np.r_[circ[1:] != circ[:-1], True]
        nxt = np.where(last, group_start, np.arange(len(nodes)) + 1)
        pair = nxt != np.arange(len(nodes))
        a_idx = np.flatnonzero(pair)
        b_idx = nxt[a_idx]
        span = (ang[b_idx] - ang[a_idx]) % two_pi
        ci = circ[a_idx]
        frac = np.linspace(0.0, 1.0, ARC_SAMPLES + 2)[1:-1]
        th = ang[a_idx, None] + span[:, None] * frac[None]  # (A, S)
        pts = self.centers[ci][:, None, :] + self.radii[ci][:, None, None] * np.stack(
            [_cos(th), _sin(th)], axis=-1)
        covered = _inside_others(pts.reshape(-1, 2), np.repeat(ci, ARC_SAMPLES),
                                 self.centers, self.radii, self.tol).reshape(len(ci), -1)
        free = ~covered.any(axis=1)
        for k in np.flatnonzero(free).tolist():
            uu, vv = int(nodes[a_idx[k]]), int(nodes[b_idx[k]])
            length = float(self.radii[ci[k]] * span[k])
            self.adj[uu].append((vv, length))
            self.adj[vv].append((uu, length))
            self.arcs[(uu, vv)] = (int(ci[k]), float(ang[a_idx[k]]), float(span[k]))
            self.arcs[(vv, uu)] = (int(ci[k]), float(ang[b_idx[k]]), -float(span[k]))

    def shortest(self, avoid: frozenset[int] = frozenset()) -> tuple[float, list[int]] | None:
        """Dijkstra (dicts and heapq) from start to goal: ``(length, nodes)``."""
        if self.blocked_ends.any():
            return None
        dist = {0: 0.0}
        prev: dict[int, int] = {}
        heap = [(0.0, 0)]
        while heap:
            d, u = heapq.heappop(heap)
            if u == 1:
                break
            if d > dist.get(u, math.inf):
                continue
            for v, w in self.adj[u]:
                if self.circle_of[v] in avoid:
                    continue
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
        return dist[1], order[::-1]
