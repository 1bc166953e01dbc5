"""``pso-mfb-global``: whole-path planning from the paper's parts.

1. Routes in several homotopy classes: the straight segment's blocking obstacles are
   passed on the left or the right (every combination, up to ``max_sides`` of them),
   each route a vector of via points just outside the obstacles; and the route the
   paper's own PSO-MFB greedy planner finds (Algorithm 3 without physics).
2. Local Search repairs every route (eq. 19-26, via point by via point).
3. Tightening, vectorised over all routes and vertices: the polyline is pulled taut
   (each vertex toward the midpoint of its neighbours) and any vertex that enters an
   obstacle is ousted radially to ``r + eps`` (eq. 20-21), at ever finer resolution;
   then a visibility shortcut keeps only the vertices the path needs. The result hugs
   the obstacles' tangents and arcs: the locally shortest path of each class.
4. The shortest feasible route wins.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from psomfb.bat import PlanningProblem
from psomfb.hybrid import pso_mfb
from psomfb.local_search import Obstacles, Repairer
from psomfb.objective import path_length
from psomfb.params import PlannerParams

#: ``(start, goal, inflated obstacles, bounds) -> (K, 2) path or None``.
PathPlanner = Callable[[np.ndarray, np.ndarray, Obstacles, np.ndarray], np.ndarray | None]


@dataclass
class GlobalPlan:
    """A whole path.

    Attributes:
        points: (K, 2) polyline from start to goal.
        length: its length (m).
        routes: number of candidate routes tightened.
    """

    points: np.ndarray
    length: float
    routes: int


def _blocking(start: np.ndarray, goal: np.ndarray, obstacles: Obstacles) -> np.ndarray:
    """Indices of the circles the straight segment meets, in order along it."""
    u = goal - start
    rel = obstacles.centers - start
    t = np.clip(rel @ u / (u @ u), 0.0, 1.0)
    closest = start + t[:, None] * u
    d = np.linalg.norm(obstacles.centers - closest, axis=1)
    hit = np.flatnonzero(d <= obstacles.radii)
    return hit[np.argsort(t[hit])]


def _side_routes(start: np.ndarray, goal: np.ndarray, obstacles: Obstacles, eps: float,
                 max_sides: int) -> list[np.ndarray]:
    u = goal - start
    n = np.array([-u[1], u[0]]) / np.linalg.norm(u)
    hit = _blocking(start, goal, obstacles)[:max_sides]
    routes = []
    for mask in range(2 ** len(hit)):
        vias = []
        for b, i in enumerate(hit):
            side = 1.0 if (mask >> b) & 1 else -1.0
            vias.append(obstacles.centers[i] + side * (obstacles.radii[i] + eps) * n)
        routes.append(np.vstack([start, *vias, goal]) if vias else np.vstack([start, goal]))
    return routes


def _repair_route(route: np.ndarray, obstacles: Obstacles, ds: float, delta: float,
                  passes: int) -> np.ndarray:
    """LS (eq. 19-26) on each via point from its predecessor.

    Via points that stay infeasible are dropped (the tightening and the final check
    decide).
    """
    out = [route[0]]
    for v in route[1:-1]:
        fixed, ok = Repairer(out[-1], obstacles, ds, delta, passes)(v[None, :])
        if ok[0]:
            out.append(fixed[0])
    out.append(route[-1])
    return np.array(out)


def _resample(route: np.ndarray, n: int) -> np.ndarray:
    """N points evenly spaced by arc length along a polyline."""
    seg = np.linalg.norm(np.diff(route, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    q = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(q, s, route[:, 0]), np.interp(q, s, route[:, 1])])


def _oust(x: np.ndarray, obstacles: Obstacles, r_out: np.ndarray) -> np.ndarray:
    """Eq. 20-21 for every vertex inside a circle of radius ``r_out``: push it radially out."""
    diff = x[..., None, :] - obstacles.centers  # (..., M, 2)
    d = np.linalg.norm(diff, axis=-1)
    gain = np.where(d < r_out, (r_out - d) / np.maximum(d, 1e-12), 0.0)
    j = np.argmax(gain, axis=-1)
    g = np.take_along_axis(gain, j[..., None], axis=-1)
    dj = np.take_along_axis(diff, j[..., None, None].repeat(2, axis=-1), axis=-2)[..., 0, :]
    return x + g * dj


def _tighten(routes: np.ndarray, obstacles: Obstacles, eps: float, levels: int,
             iters: int) -> np.ndarray:
    """Pull (R, N, 2) polylines taut around the circles, doubling the resolution each level."""
    r_out = obstacles.radii + eps
    x = routes
    for level in range(levels):
        for _ in range(iters):
            mid = 0.5 * (x[:, :-2] + x[:, 2:])
            inner = x[:, 1:-1] + 0.9 * (mid - x[:, 1:-1])
            x = np.concatenate([x[:, :1], _oust(inner, obstacles, r_out), x[:, -1:]], axis=1)
        if level < levels - 1:
            halfway = 0.5 * (x[:, :-1] + x[:, 1:])
            dense = np.empty((x.shape[0], 2 * x.shape[1] - 1, 2))
            dense[:, 0::2] = x
            dense[:, 1::2] = halfway
            x = dense
    return x


def _shortcut(route: np.ndarray, obstacles: Obstacles) -> np.ndarray:
    """Keep, from each kept vertex, the farthest later vertex in plain sight."""
    out = [0]
    i = 0
    n = len(route)
    while i < n - 1:
        clear = Repairer(route[i], obstacles, 0.05, 0.6, 1).clear(route[i + 1:])
        blocked = np.flatnonzero(~clear)
        j = i + 1 + (blocked[0] - 1 if len(blocked) else n - 2 - i)
        j = max(j, i + 1)
        out.append(j)
        i = j
    return route[out]


def plan_global(start: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
                seeds: list[np.ndarray] | None = None, eps: float = 0.004,
                ds: float = 0.05, delta: float = 0.6, max_sides: int = 5,
                levels: int = 5, iters: int = 60) -> GlobalPlan | None:
    """The shortest of the tightened routes, or None if none is feasible.

    Args:
        start: (2,) start, outside every obstacle.
        goal: (2,) goal.
        obstacles: inflated obstacles (the path must not enter them).
        seeds: extra routes (e.g. the paper's greedy PSO-MFB path).
        eps: vertices are ousted to ``r + eps`` (keeps the chords outside ``r``).
        ds: LS safety distance for the route repair.
        delta: LS perpendicular step factor.
        max_sides: blocking obstacles whose sides are enumerated (2^k routes).
        levels: resolution doublings in the tightening.
        iters: tightening iterations per level.

    Returns:
        The plan.
    """
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    # An obstacle standing on the goal (a mover passing over it) is left out of the
    # route: the last leg is re-planned when it has moved on.
    off_goal = np.linalg.norm(obstacles.centers - goal, axis=1) > obstacles.radii
    obstacles = Obstacles(obstacles.centers[off_goal], obstacles.radii[off_goal])
    sight = Repairer(start, obstacles, ds, delta, 1)
    if sight.clear(goal[None, :])[0]:
        pts = np.vstack([start, goal])
        return GlobalPlan(pts, path_length(pts), 1)
    candidates = _side_routes(start, goal, obstacles, eps + ds, max_sides) + list(seeds or [])
    repaired = [_repair_route(c, obstacles, ds, delta, 4) for c in candidates]
    coarse = np.stack([_resample(r, 9) for r in repaired])
    taut = _tighten(coarse, obstacles, eps, levels, iters)
    best: np.ndarray | None = None
    best_len = np.inf
    for route in taut:
        short = _shortcut(route, obstacles)
        ok = all(Repairer(a, obstacles, ds, delta, 1).clear(b[None, :])[0]
                 for a, b in zip(short[:-1], short[1:], strict=False))
        length = path_length(short)
        if ok and length < best_len:
            best, best_len = short, length
    if best is None:
        return None
    return GlobalPlan(best, best_len, len(repaired))


def pso_mfb_chain(start: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
                  bounds: np.ndarray, params: PlannerParams, rng: np.random.Generator,
                  max_steps: int = 25) -> np.ndarray | None:
    """The paper's greedy route without a robot: PSO-MFB waypoint after waypoint.

    Args:
        start: (2,) start.
        goal: (2,) goal.
        obstacles: inflated obstacles.
        bounds: (4,) arena.
        params: planner parameters (Table 2 and the window size).
        rng: random generator.
        max_steps: waypoints before giving up.

    Returns:
        (K, 2) route from start to goal, or None.
    """
    route = [np.asarray(start, dtype=float)]
    for _ in range(max_steps):
        p = route[-1]
        if Repairer(p, obstacles, params.safety_distance, params.delta, 1).clear(goal[None])[0]:
            route.append(np.asarray(goal, dtype=float))
            return np.array(route)
        problem = PlanningProblem.around(p, goal, obstacles, bounds, params.search_radius)
        choice = pso_mfb(problem, params, rng)
        if choice.point is None:
            return None
        route.append(choice.point)
    return None


def make_global_planner(params: PlannerParams, rng: np.random.Generator) -> PathPlanner:
    """The ``pso-mfb-global`` path planner ``(start, goal, obstacles, bounds) -> path``."""

    def plan(start: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
             bounds: np.ndarray) -> np.ndarray | None:
        seed = pso_mfb_chain(start, goal, obstacles, bounds, params, rng)
        result = plan_global(start, goal, obstacles, seeds=[] if seed is None else [seed],
                             ds=params.safety_distance, delta=params.delta)
        if result is not None:
            return result.points
        # No tightened route is clear (a mover in the way): take the paper's next
        # waypoint, one PSO-MFB step, and try again from there.
        problem = PlanningProblem.around(start, goal, obstacles, bounds, params.search_radius)
        choice = pso_mfb(problem, params, rng)
        return None if choice.point is None else np.vstack([start, choice.point])

    return plan
