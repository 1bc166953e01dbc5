"""The clairvoyant planner: every obstacle's future known, a timed path at max speed.

A declared oracle (contract section 9): it is handed every obstacle's future as a
callable ``track(times) -> (T, M, 2)`` (the motion laws, closed-form and precomputed:
static, linear, circular, waypoints, bounce, random-walk). Pedestrians react to the robot,
so their future is not a function of time: they are planned against where they are now
(``reactive``), and the plan is redone every :data:`REACTIVE_REPLAN` seconds.

Method (docs/clairvoyant.md gives the reasoning and the bounds): safe-interval path
planning (SIPP, Phillips and Likhachev, ICRA 2011) with A* over a roadmap of the
free plane: a square lattice of spacing ``h``, the start, the goal and a ring of
``RING`` points around every static circle (a circumscribed polygon, so its sides never
enter the circle), each vertex joined to every vertex within ``CONNECT h`` and to the
goal where the segment misses the static circles. The robot is a holonomic point at
``max_speed`` (a relaxation of any drive with acceleration limits) that may wait at a
vertex; the obstacles are inflated by the clearance the path planners keep (``r_MR +
CLEARANCE``, bench/suites.py). Movers are sampled on a time grid of step ``dt``; a
sample counts as clear only with the extra margin ``(v_robot + v_mover) dt / 2`` (half
the relative motion between samples), so the plan is collision-free in continuous time.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np

from planners.tangent_graph import shortest_path
from psomfb.navigator import (
    Command,
    Decision,
    Navigator,
    NavigatorConfig,
    Observation,
    ObstacleMap,
)
from psomfb.params import PlannerParams

#: Clearance (m) beyond r_MR the path planners keep (bench/suites.py's CLEARANCE).
CLEARANCE = 0.05
#: Points of the circumscribed polygon around each static inflated circle.
RING = 36
#: Vertices within ``CONNECT`` lattice spacings are joined (directions every <= 18.4 deg).
CONNECT = 3.2
#: Seconds a mover must stand still for its place to get a ring of vertices.
REST = 1.0
#: A robot this far (m) from where its plan has it now plans afresh.
DRIFT = 0.25
#: Seconds between re-plans while pedestrians (planned at their present places) are about.
REACTIVE_REPLAN = 1.0

Track = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Settings:
    """The planner's resolution.

    Attributes:
        spacing: lattice spacing h (m).
        dt: time step of the movers' samples (s).
    """

    spacing: float = 0.2
    dt: float = 0.05


class FutureWorld(NamedTuple):
    """What the clairvoyant planner needs of a world (a scenario's fields).

    Attributes:
        start: (2,) start point.
        goal: (2,) goal point.
        track: ``times (T,) -> (T, M, 2)`` every obstacle's centre (the motion laws).
        radii: (M,) physical radii.
        reactive: (M,) True for obstacles that react (pedestrians): planned where
            ``track`` puts them at the start time, standing still.
        bounds: (4,) ``[xmin, ymin, xmax, ymax]``, the arena (the robot's centre stays
            inside it, as the planners' does: it is where they fly and step, not a wall
            in the physics), or None in an open plane: then the box around the start,
            the goal and every obstacle's whole track, one inflated radius wider (a path
            leaving it is no shorter projected back onto it, so nothing is lost).
        max_speed: the robot's speed cap (m/s).
        robot_radius: r_MR (m).
        goal_tolerance: arrived within this distance of the goal (m).
        horizon: the last time considered (s, the episode's time limit).
    """

    start: np.ndarray
    goal: np.ndarray
    track: Track
    radii: np.ndarray
    reactive: np.ndarray
    bounds: np.ndarray | None
    max_speed: float
    robot_radius: float
    goal_tolerance: float
    horizon: float


@dataclass
class TimedPath:
    """A plan: where the robot is when (piecewise linear, waits as repeated points).

    Attributes:
        times: (K,) increasing times (s).
        points: (K, 2) positions at those times.
        arrival: the first time within the goal tolerance (s).
        lower_bound: a time no planner can beat: the exact shortest path among the
            static inflated circles over ``max_speed``, less the tolerance (s).
        certified: ``arrival <= 1.01 lower_bound`` (within 1 % of optimal, proved).
    """

    times: np.ndarray
    points: np.ndarray
    arrival: float
    lower_bound: float
    certified: bool = field(default=False)

    def at(self, t: float) -> np.ndarray:
        """The planned position at time t (the ends held before and after).

        Args:
            t: time (s).

        Returns:
            (2,) position.
        """
        return np.array([np.interp(t, self.times, self.points[:, 0]),
                         np.interp(t, self.times, self.points[:, 1])])


def _segment_clear(a: np.ndarray, b: np.ndarray, centers: np.ndarray,
                   radii: np.ndarray) -> np.ndarray:
    """Whether segments a[k] -> b[k] miss every circle (closest-point distance > radius).

    Args:
        a: (E, 2) segment starts.
        b: (E, 2) segment ends.
        centers: (S, 2) circle centres.
        radii: (S,) radii.

    Returns:
        (E,) bool.
    """
    if len(centers) == 0:
        return np.ones(len(a), dtype=bool)
    d = b - a
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    rel = centers[None] - a[:, None]
    s = np.clip(np.einsum("ijk,ik->ij", rel, d) / dd[:, None], 0.0, 1.0)
    close = a[:, None] + s[..., None] * d[:, None]
    gap = np.hypot(*(close - centers[None]).transpose(2, 0, 1)) - radii[None]
    return np.all(gap > 0.0, axis=1)


def _pairs_within(pts: np.ndarray, radius: float) -> np.ndarray:
    """Every pair ``i < j`` of points at most ``radius`` apart, (P, 2) (rows in chunks)."""
    found = []
    for i0 in range(0, len(pts), 512):
        d2 = ((pts[i0:i0 + 512, None] - pts[None]) ** 2).sum(axis=2)
        i, j = np.nonzero(d2 <= radius * radius)
        i = i + i0
        keep = j > i
        found.append(np.column_stack([i[keep], j[keep]]))
    return np.vstack(found) if found else np.zeros((0, 2), dtype=int)


class Grid(NamedTuple):
    """Candidate departures ``first + c dt`` (c < count) on the samples ``t0 + k dt``."""

    first: float
    count: int
    t0: float
    dt: float


@numba.njit(cache=True)
def _first_clear_kernel(ax: float, ay: float, bx: float, by: float, tau: float, grid: Grid,
                        centres: np.ndarray, radii: np.ndarray, near: np.ndarray) -> int:
    """The first candidate departure whose crossing a -> b at speed is clear, or -1.

    The robot leaves a at ``first + c dt`` and is at ``a + (t - dep) / tau (b - a)`` at
    every sample time ``t0 + k dt`` up to its arrival; the crossing is clear where at
    every such sample its distance to every mover in ``near`` exceeds that sample's
    radius (inflated and margined). Samples past the horizon take the last one.

    Args:
        ax, ay, bx, by: the segment's ends.
        tau: the crossing's duration (s).
        grid: the candidates and the sample grid.
        centres: (T, D, 2) the movers' sampled centres.
        radii: (T, D) their radii at each sample.
        near: (D,) bool, the movers that may come near the segment.

    Returns:
        The index c of the first clear candidate, or -1.
    """
    last_k = centres.shape[0] - 1
    for c in range(grid.count):
        dep = grid.first + grid.dt * c
        k = int(math.ceil((dep - grid.t0) / grid.dt - 1e-9))
        clear = True
        while clear:
            t = grid.t0 + grid.dt * k
            if t > dep + tau + 1e-12:
                break
            f = min(max((t - dep) / tau, 0.0), 1.0) if tau > 1e-12 else 1.0
            px, py = ax + f * (bx - ax), ay + f * (by - ay)
            ks = min(k, last_k)
            for n in range(len(near)):
                if not near[n]:
                    continue
                dx, dy = centres[ks, n, 0] - px, centres[ks, n, 1] - py
                r = radii[ks, n]
                if dx * dx + dy * dy <= r * r:
                    clear = False
                    break
            k += 1
        if clear:
            return c
    return -1


class _Problem:
    """One planning problem: the roadmap, the movers' samples and the SIPP search."""

    def __init__(self, world: FutureWorld, t0: float, settings: Settings) -> None:
        self.w, self.t0, self.dt = world, t0, settings.dt
        self.v = float(world.max_speed)
        inflate = np.asarray(world.radii, dtype=float) + world.robot_radius + CLEARANCE
        n_t = max(int(math.ceil((world.horizon - t0) / self.dt)) + 1, 2)
        self.times = t0 + self.dt * np.arange(n_t)
        c = np.asarray(world.track(self.times), dtype=float).reshape(n_t, -1, 2)
        reactive = np.asarray(world.reactive, dtype=bool).reshape(-1)
        c[:, reactive] = c[0, reactive]  # pedestrians: where they are now
        still = np.all(np.abs(c - c[:1]).max(axis=0) < 1e-9, axis=1)
        self.s_c, self.s_r = c[0, still], inflate[still]
        self.m_c = c[:, ~still]  # (T, D, 2) the movers' samples
        speed = np.linalg.norm(np.diff(self.m_c, axis=0), axis=2).max(axis=0, initial=0.0)
        speed = speed / self.dt if n_t > 1 else speed
        # a sample clear by this margin is clear between the samples: half the motion
        # a sample clear by half its step's motion is clear between the samples; a mover
        # at rest on both sides of a sample (parked) needs no margin there
        step = np.linalg.norm(np.diff(self.m_c, axis=0), axis=2) > 0.0  # (T - 1, D)
        pad = np.zeros((1, step.shape[1]), dtype=bool)
        moves = np.vstack([step, pad]) | np.vstack([pad, step])  # (T, D)
        self.vert_r = inflate[~still] + moves * (speed * self.dt / 2.0)  # (T, D)
        self.edge_r = self.vert_r + self.v * self.dt / 2.0
        lo, hi = self.m_c.min(axis=0), self.m_c.max(axis=0)  # (D, 2) each mover's box
        reach = self.edge_r.max(axis=0, initial=0.0)
        self.box_lo = lo - reach[:, None]
        self.box_hi = hi + reach[:, None]
        start, goal = np.asarray(world.start, dtype=float), np.asarray(world.goal, float)
        if world.bounds is None:  # open plane: the box of everything, one radius wider
            pad = float(inflate.max(initial=0.0)) + 2.0 * settings.spacing
            every = np.vstack([c.reshape(-1, 2), start, goal])
            bounds = np.concatenate([every.min(axis=0) - pad - world.robot_radius,
                                     every.max(axis=0) + pad + world.robot_radius])
        else:
            bounds = np.asarray(world.bounds, dtype=float)
        self._roadmap(start, goal, bounds, settings.spacing)
        self._intervals: dict[int, list[tuple[float, float]]] = {}

    def _roadmap(self, start: np.ndarray, goal: np.ndarray, bounds: np.ndarray,
                 h: float) -> None:
        """Vertices (start 0, goal 1, lattice, rings) and the statically clear edges."""
        # the robot's centre stays in the arena, as the planners' does (the arena is
        # where they fly and step, no wall in the physics: the paper's robot starts on
        # its corner)
        xs = np.arange(bounds[0], bounds[2] + 1e-9, h)
        ys = np.arange(bounds[1], bounds[3] + 1e-9, h)
        grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        ang = 2.0 * np.pi * np.arange(RING) / RING
        centres, radii = self._rests()
        centres = np.vstack([self.s_c, centres])
        radii = np.concatenate([self.s_r, radii])
        ring_r = radii / math.cos(math.pi / RING) + 1e-6  # sides tangent-or-outside
        rings = (centres[:, None] + ring_r[:, None, None]
                 * np.stack((np.cos(ang), np.sin(ang)), axis=-1)[None]).reshape(-1, 2)
        pts = np.vstack([start, goal, grid, rings])
        inside = np.zeros(len(pts), dtype=bool)
        if len(self.s_c):
            gap = np.linalg.norm(pts[:, None] - self.s_c[None], axis=2) - self.s_r[None]
            inside = (gap <= 0.0).any(axis=1)
        inside |= np.any(pts < bounds[:2] - 1e-9, axis=1)  # beyond the walls
        inside |= np.any(pts > bounds[2:] + 1e-9, axis=1)
        inside[:2] = False  # the ends stay (the search finds them blocked if they are)
        keep = np.flatnonzero(~inside)
        self.pts = pts[keep]
        pairs = _pairs_within(self.pts, CONNECT * h + 1e-9)
        ok = _segment_clear(self.pts[pairs[:, 0]], self.pts[pairs[:, 1]], self.s_c, self.s_r)
        pairs = pairs[ok]
        both = np.vstack([pairs, pairs[:, ::-1]])
        order = np.argsort(both[:, 0], kind="stable")
        both = both[order]
        self.nbr_ptr = np.searchsorted(both[:, 0], np.arange(len(self.pts) + 1))
        self.nbr = both[:, 1]
        to_goal = _segment_clear(self.pts, np.repeat(self.pts[1:2], len(self.pts), axis=0),
                                 self.s_c, self.s_r)
        self.sees_goal = to_goal

    def _rests(self) -> tuple[np.ndarray, np.ndarray]:
        """Where movers stand still for :data:`REST` seconds or more, and their margins.

        A mover parked (a ``once`` patrol arrived) is a static circle for that while: it
        gets a ring of vertices as the static circles do, so that paths round it are
        tangent-close rather than lattice-close.
        """
        run = max(int(round(REST / self.dt)), 1)
        still = np.vstack([np.linalg.norm(np.diff(self.m_c, axis=0), axis=2) == 0.0,
                           np.zeros((1, self.m_c.shape[1]), dtype=bool)])  # (T, D)
        found, radii = [], []
        for d in range(still.shape[1]):
            edges = np.diff(np.concatenate([[0], still[:, d].astype(np.int8), [0]]))
            a, b = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
            for i in a[b - a >= run]:
                found.append(self.m_c[i, d])
                radii.append(self.edge_r[i, d])
        return np.array(found).reshape(-1, 2), np.array(radii)

    def _movers_near(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Indices of the movers whose swept box meets the box [lo, hi]."""
        hit = np.all((self.box_lo <= hi) & (self.box_hi >= lo), axis=1)
        return np.flatnonzero(hit)

    def intervals(self, v: int) -> list[tuple[float, float]]:
        """Vertex v's safe intervals ``(start, end)`` in time, from the movers' samples."""
        if v in self._intervals:
            return self._intervals[v]
        p = self.pts[v]
        near = self._movers_near(p, p)
        end = float(self.times[-1])
        if len(near) == 0:
            out = [(self.t0, end)]
        else:
            gap = np.linalg.norm(self.m_c[:, near] - p, axis=2) - self.vert_r[:, near]
            free = np.all(gap > 0.0, axis=1)
            edges = np.diff(np.concatenate([[0], free.astype(np.int8), [0]]))
            a, b = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
            half = self.dt / 2.0
            out = [(max(self.t0, float(self.times[i]) - half),
                    end if j == len(free) - 1 else float(self.times[j]) + half)
                   for i, j in zip(a, b, strict=True)]
        self._intervals[v] = out
        return out

    def point_clear(self, p: np.ndarray, first: float, last: float) -> bool:
        """Whether a robot standing at p over ``[first, last]`` stays clear of the movers."""
        near = self._movers_near(p, p)
        if len(near) == 0 or last < first:
            return last >= first
        k0 = max(int(math.floor((first - self.t0) / self.dt)), 0)
        k1 = min(int(math.ceil((last - self.t0) / self.dt)), len(self.times) - 1)
        gap = (np.linalg.norm(self.m_c[k0:k1 + 1, near] - p, axis=2)
               - self.vert_r[k0:k1 + 1, near])
        return bool(np.all(gap > 0.0))

    def first_clear(self, a: np.ndarray, b: np.ndarray, first: float,
                    last: float) -> float | None:
        """The earliest departure in ``first + k dt <= last`` crossing a -> b untouched.

        Args:
            a: (2,) where the robot leaves.
            b: (2,) where it arrives, at ``max_speed`` on the straight segment.
            first: the earliest departure (s).
            last: the latest departure (s).

        Returns:
            The departure time, or None where every candidate meets a mover.
        """
        near = self._boxes_meet(np.minimum(a, b)[None], np.maximum(a, b)[None])[0]
        return self._first_clear_near(a, b, float(np.hypot(*(b - a))) / self.v, first, last,
                                      near)

    def _boxes_meet(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(E, D) whether each box [lo[e], hi[e]] meets each mover's swept box."""
        return np.all((self.box_lo[None] <= hi[:, None]) & (self.box_hi[None] >= lo[:, None]),
                      axis=2)

    def _first_clear_near(self, a: np.ndarray, b: np.ndarray, tau: float, first: float,
                          last: float, near: np.ndarray) -> float | None:
        """:meth:`first_clear` given the crossing's duration and the movers that matter."""
        if not near.any():
            return first
        n_cand = int(math.floor((last - first) / self.dt + 1e-9)) + 1
        c = _first_clear_kernel(float(a[0]), float(a[1]), float(b[0]), float(b[1]), tau,
                                Grid(first, n_cand, self.t0, self.dt), self.m_c, self.edge_r,
                                near)
        return None if c < 0 else first + self.dt * c

    def search(self) -> list[tuple[int, float, float]] | None:
        """SIPP with A*: ``[(vertex, arrival, departure), ...]`` start to goal, or None."""
        start_iv = self.intervals(0)
        if not start_iv or start_iv[0][0] > self.t0 + 1e-9:
            return None  # a mover covers the start now
        goal = self.pts[1]
        h = np.hypot(*(self.pts - goal).T) / self.v
        best: dict[tuple[int, int], float] = {(0, 0): self.t0}
        parent: dict[tuple[int, int], tuple[tuple[int, int], float] | None] = {(0, 0): None}
        heap = [(self.t0 + h[0], self.t0, 0, 0)]
        closed: set[tuple[int, int]] = set()
        while heap:
            _, t, u, i = heapq.heappop(heap)
            if (u, i) in closed:
                continue
            closed.add((u, i))
            if u == 1:
                return self._unwind((u, i), t, parent, best)
            end_i = self.intervals(u)[i][1]
            nbrs = self.nbr[self.nbr_ptr[u]:self.nbr_ptr[u + 1]].tolist()
            if self.sees_goal[u] and 1 not in nbrs and u != 1 and not self._boxes_meet(
                    np.minimum(self.pts[u], goal)[None],
                    np.maximum(self.pts[u], goal)[None]).any():
                # straight to the goal where no mover comes near (elsewhere the lattice
                # gets there, and the string-pulling straightens it)
                nbrs.append(1)
            a, ends = self.pts[u], self.pts[nbrs]
            taus = (np.hypot(*(ends - a).T) / self.v).tolist()
            near = self._boxes_meet(np.minimum(a, ends), np.maximum(a, ends))
            for w, tau, mask in zip(nbrs, taus, near, strict=True):
                for j, (s_j, e_j) in enumerate(self.intervals(w)):
                    if e_j < t + tau or s_j > end_i + tau:
                        continue
                    if (w, j) in closed:
                        continue
                    first = max(t, s_j - tau)
                    last = min(end_i, e_j - tau)
                    if first > last + 1e-12:
                        continue
                    dep = self._first_clear_near(a, self.pts[w], tau, first, last, mask)
                    if dep is None:
                        continue
                    arr = dep + tau
                    if arr < best.get((w, j), np.inf) - 1e-12:
                        best[(w, j)] = arr
                        parent[(w, j)] = ((u, i), dep)
                        heapq.heappush(heap, (arr + h[w], arr, w, j))
        return None

    def _unwind(self, state: tuple[int, int], t: float, parent: dict,
                best: dict) -> list[tuple[int, float, float]]:
        """The visited vertices with their arrival and departure times."""
        out = [(state[0], t, t)]
        while parent[state] is not None:
            prev, dep = parent[state]
            out.append((prev[0], best[prev], dep))
            state = prev
        return out[::-1]


def static_lower_bound(world: FutureWorld, start: np.ndarray, t0: float = 0.0) -> float | None:
    """A time no planner keeping the clearance beats: the static obstacles alone.

    Leaving the movers out only removes constraints, and the tangent graph's shortest
    path among the static circles is exact, so its length over ``max_speed`` (less the
    goal tolerance, which ends the episode early) is a lower bound on any arrival.

    Args:
        world: the world.
        start: (2,) where the robot is at ``t0``.
        t0: the time (s).

    Returns:
        The bound (s), or None where the static circles alone leave no way.
    """
    c = np.asarray(world.track(np.array([t0])), dtype=float).reshape(-1, 2)
    later = np.asarray(world.track(np.array([t0 + 1.0, world.horizon])), float).reshape(2, -1, 2)
    still = np.all(np.abs(later - c[None]).max(axis=0) < 1e-9, axis=1)
    still |= np.asarray(world.reactive, dtype=bool).reshape(-1)
    r = np.asarray(world.radii, dtype=float)[still] + world.robot_radius + CLEARANCE
    sp = shortest_path(start, np.asarray(world.goal, float), c[still], r)
    if sp is None:
        return None
    return t0 + max(sp.length - world.goal_tolerance, 0.0) / world.max_speed


def plan(world: FutureWorld, start: np.ndarray | None = None, t0: float = 0.0,
         settings: Settings = Settings()) -> TimedPath | None:
    """The clairvoyant timed path from ``start`` at ``t0`` to the goal.

    Args:
        world: the world and its future.
        start: (2,) where the robot is at ``t0`` (default: the world's start).
        t0: the time the plan starts (s).
        settings: the roadmap's spacing and the time step.

    Returns:
        The timed path, or None where the roadmap holds no way before the horizon.
    """
    p0 = np.asarray(world.start if start is None else start, dtype=float)
    world = world._replace(start=p0)
    problem = _Problem(world, t0, settings)
    found = problem.search()
    if found is None:
        return None
    times, points = [], []
    for p, arr, dep in _shortcut(problem, found):
        times.append(arr)
        points.append(p)
        if dep > arr + 1e-12:
            times.append(dep)
            points.append(p)
    t = np.array(times)
    pts = np.array(points)
    arrival = _entry_time(t, pts, np.asarray(world.goal, float), world.goal_tolerance)
    bound = static_lower_bound(world, p0, t0)
    lower = t0 if bound is None else bound
    return TimedPath(t, pts, arrival, lower, arrival - t0 <= 1.01 * (lower - t0) + 1e-9)


def _shortcut(problem: _Problem, found: list[tuple[int, float, float]]
              ) -> list[tuple[np.ndarray, float, float]]:
    """String-pull the roadmap's timed path, never arriving anywhere later.

    From each kept vertex (at the time the robot is there), the farthest later vertex of
    the path whose straight segment misses the static circles, is crossed clear of the
    movers at ``max_speed`` leaving now (or after the original wait), arrives no later
    than the original path did, and where the robot may then wait until the original
    departure: the original path from there on stays valid, so the result is feasible
    and never later (the lattice's directions leave open-plane paths up to 1.3 %
    long; pulled, they are straight between the turns the obstacles force).

    Args:
        problem: the search's problem.
        found: ``[(vertex, arrival, departure), ...]`` from the search.

    Returns:
        ``[(point, arrival, departure), ...]``.
    """
    pts = problem.pts[[v for v, _, _ in found]]
    arr = np.array([a for _, a, _ in found])
    dep = np.array([d for _, _, d in found])
    out = [(pts[0], arr[0], dep[0])]
    i, t = 0, arr[0]
    n = len(found)
    while i < n - 1:
        later = np.arange(n - 1, i, -1)
        clear = _segment_clear(np.repeat(pts[i:i + 1], len(later), axis=0), pts[later],
                               problem.s_c, problem.s_r)
        step = None
        for j in later[clear]:
            tau = float(np.hypot(*(pts[j] - pts[i]))) / problem.v
            for leave in (t, dep[i]) if dep[i] > t else (t,):
                if leave + tau > arr[j] + 1e-9 or not problem.point_clear(pts[i], t, leave):
                    continue
                if problem.first_clear(pts[i], pts[j], leave, leave) is None:
                    continue
                if not problem.point_clear(pts[j], leave + tau, dep[j]):
                    continue
                step = (int(j), leave, leave + tau)
                break
            if step is not None:
                break
        if step is None:  # the original edge, after the original wait
            j, leave, reach = i + 1, max(t, dep[i]), arr[i + 1]
        else:
            j, leave, reach = step
        out[-1] = (out[-1][0], out[-1][1], leave)
        out.append((pts[j], reach, reach if j == n - 1 else reach))
        i, t = j, reach
    return out


def _entry_time(t: np.ndarray, pts: np.ndarray, goal: np.ndarray, tol: float) -> float:
    """The first time the piecewise-linear timed path comes within ``tol`` of the goal."""
    for k in range(len(t)):
        if np.hypot(*(pts[k] - goal)) <= tol:
            if k == 0:
                return float(t[0])
            a, b = pts[k - 1], pts[k]
            d = b - a
            f = a - goal
            # |f + s d| = tol, the smaller root in [0, 1]
            qa, qb, qc = d @ d, 2.0 * f @ d, f @ f - tol * tol
            s = (-qb - math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa)
            return float(t[k - 1] + np.clip(s, 0.0, 1.0) * (t[k] - t[k - 1]))
    return float(t[-1])


def clairvoyant_arrival(world: FutureWorld, settings: Settings = Settings()) -> float | None:
    """The clairvoyant planner's arrival time on a world, without running an episode.

    Args:
        world: the world (a scenario's start, goal, ``motion.track``, radii,
            ``motion.pedestrian``, ``known_bounds()``, max speed, robot radius, goal
            tolerance, time limit).
        settings: the roadmap's resolution.

    Returns:
        The time (s) the plan first comes within the goal tolerance, or None where it
        finds no way.
    """
    path = plan(world, settings=settings)
    return None if path is None else path.arrival


class FutureMap:
    """The clairvoyant planner's world model: the obstacles' future, and their present."""

    def __init__(self) -> None:
        """Start knowing nothing."""
        self.reset()

    def reset(self) -> None:
        """Forget the future and the truth."""
        self.track: Track | None = None
        self.horizon = 120.0
        self.arena: np.ndarray | None = None
        self.radii = np.zeros(0)
        self.moving = np.zeros(0, dtype=bool)
        self.reactive = np.zeros(0, dtype=bool)
        self.truth = ObstacleMap.given(np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool))

    def observe_future(self, track: Track, radii: np.ndarray, moving: np.ndarray,
                       reactive: np.ndarray, horizon: float,
                       arena: np.ndarray | None) -> None:
        """The future channel: every obstacle's centres at any times.

        Args:
            track: ``times (T,) -> (T, M, 2)`` centres (the motion laws).
            radii: (M,) physical radii.
            moving: (M,) moving flags.
            reactive: (M,) obstacles whose law is not a function of time (pedestrians).
            horizon: the last time worth planning for (s: the episode's time limit).
            arena: ``[xmin, ymin, xmax, ymax]`` of the arena's walls, or None (open).
        """
        self.arena = arena
        self.horizon = float(horizon)
        self.track = track
        self.radii = np.asarray(radii, dtype=float)
        self.moving = np.asarray(moving, dtype=bool)
        self.reactive = np.asarray(reactive, dtype=bool)

    def observe_truth(self, truth: ObstacleMap) -> None:
        """The truth channel: every obstacle's true state at this tick.

        Args:
            truth: the true obstacles.
        """
        self.truth = truth

    def future(self) -> Track:
        """The track to plan on: the laws, with reactive obstacles where they are now.

        Returns:
            ``times -> (T, M, 2)`` centres.

        Raises:
            RuntimeError: no future was handed over.
        """
        track, now, reactive = self.track, self.truth.centers.copy(), self.reactive.copy()
        if track is None:
            raise RuntimeError("the clairvoyant planner was not given the obstacles' future")

        def planned(times: np.ndarray) -> np.ndarray:
            c = np.array(track(np.asarray(times, dtype=float)), dtype=float)
            if len(now) == c.shape[1]:
                c[:, reactive] = now[reactive]
            return c

        return planned

    def update(self, obs: Observation) -> ObstacleMap:
        """The truth last handed over.

        Args:
            obs: the observation (unused).

        Returns:
            The true obstacles now.
        """
        return self.truth


class ClairvoyantNavigator(Navigator):
    """Plan once in space and time with the obstacles' future; follow the timed path."""

    def __init__(self, params: PlannerParams, config: NavigatorConfig,
                 rng: np.random.Generator, world: FutureMap,
                 settings: Settings = Settings()) -> None:
        """Create the navigator.

        Args:
            params: planner parameters (unused but for the common interface).
            config: robot and arena (radius, max speed, tolerance, bounds).
            rng: unused (the planner is deterministic).
            world: the future channel (its horizon: the last time planned for).
            settings: the roadmap's resolution.
        """
        super().__init__(params, config, rng, world)
        self.future_map = world
        self.settings = settings
        self.plan: TimedPath | None = None
        self._plan_time = -np.inf
        self.no_way = False

    def reset(self, start: np.ndarray) -> None:
        """Forget the plan.

        Args:
            start: (2,) the start point.
        """
        super().reset(start)
        self.plan = None
        self._plan_time = -np.inf
        self.no_way = False

    def _replan(self, obs: Observation) -> None:
        world = FutureWorld(np.asarray(obs.position, float), np.asarray(obs.goal, float),
                            self.future_map.future(), self.future_map.radii,
                            self.future_map.reactive, self.future_map.arena,
                            self.config.max_speed, self.config.robot_radius,
                            self.config.goal_tolerance, self.future_map.horizon)
        self.plan = plan(world, t0=obs.time, settings=self.settings)
        self.no_way = self.plan is None
        self._plan_time = obs.time
        self.plans += 1
        if self.plan is not None:
            self.planned_path = [p.copy() for p in self.plan.points]

    def act(self, obs: Observation) -> Command:
        """Follow the timed path: steer to where the plan is one period ahead.

        Args:
            obs: the observation at this tick.

        Returns:
            The velocity command (zero while holding: no way found).
        """
        self.map = self.world.update(obs)
        p = np.asarray(obs.position, dtype=float)
        goal = np.asarray(obs.goal, dtype=float)
        if math.hypot(*(goal - p)) <= self.config.goal_tolerance:
            self.last = Decision("goal", None, None)
            return Command(0.0, 0.0)
        drift = self.plan is not None and np.hypot(*(self.plan.at(obs.time) - p)) > DRIFT
        people = bool(self.future_map.reactive.any())
        if (self.plan is None and obs.time - self._plan_time >= REACTIVE_REPLAN) or drift or (
                people and obs.time - self._plan_time >= REACTIVE_REPLAN):
            self._replan(obs)
        if self.plan is None:  # no way: held, counted (the episode's stall rule ends it)
            self.failed_plans += 1
            self.last = Decision("hold", None, None)
            return Command(0.0, 0.0)
        self.failed_plans = 0
        period = self.config.control_period
        target = self.plan.at(obs.time + period)
        v = (target - p) / period
        speed = math.hypot(*v)
        if speed > self.config.max_speed:
            v *= self.config.max_speed / speed
        self.last = Decision("pso", target, None)
        return Command(float(v[0]), float(v[1]))
