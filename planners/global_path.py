"""``pso-mfb-global``: whole paths in every homotopy class that matters, timed against movers.

1. Homotopy classes from a structure that sees every obstacle: the tangent graph of the
   believed map (:class:`planners.tangent_graph.TangentGraph`) gives the k shortest
   routes in different classes, each the locally shortest path of its class (tangent
   segments and arcs), overlapping circles and pockets included.
2. Time-indexed feasibility: movers are left out of the graph and each route, started
   after a wait of 0 to 4 s, is swept against their predicted motion (constant
   velocity, inflated radii): the robot is at arc length s at t = wait + s / v_max,
   checked up to a horizon. The earliest arrival among the feasible (route, wait) pairs
   wins, so the robot passes in front of a mover, behind it, round the other side, or
   gives way and waits, whichever reaches the goal first.
3. Where the graph has no route at all (a mover pressing the robot into a pocket), the
   paper's PSO-MFB chooses the next waypoint (Algorithm 3's step, eq. 6-26) and the
   follower re-plans from there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from planners.tangent_graph import ShortestPath, TangentGraph
from psomfb.bat import PlanningProblem
from psomfb.hybrid import pso_mfb
from psomfb.local_search import Obstacles, clear_from
from psomfb.objective import path_length
from psomfb.params import PlannerParams

#: ``(start, goal, inflated obstacles, bounds) -> (K, 2) path or None``: a whole-path
#: planner for :class:`planners.path_follower.PathNavigator` (the baselines).
PathPlanner = Callable[[np.ndarray, np.ndarray, Obstacles, np.ndarray], np.ndarray | None]
#: Waits (s) before setting off that the planner considers against movers.
WAITS = (0.0, 0.5, 1.0, 2.0, 4.0)
#: Routes (homotopy classes) taken from the tangent graph.
ROUTES = 6
#: Predictions of the movers are trusted this far ahead (s).
HORIZON = 4.0
#: Movers (closing in fastest) the robot considers stepping aside from.
SIDE_MOVERS = 2
#: How far (m) the robot steps aside, perpendicular to a mover's velocity.
SIDE_STEPS = (0.8, 1.6)
#: Seconds of arrival a plan pays per metre of predicted overlap with a mover.
DEFICIT_COST = 200.0
#: Seconds of arrival a new route must save to replace the one being followed.
HYSTERESIS = 1.0
#: Spacing (m) of the samples along a route in the time-indexed check.
SAMPLE_SPACING = 0.05


@dataclass(frozen=True)
class Movers:
    """Obstacles believed to move, as the planner predicts them.

    Attributes:
        centers: (J, 2) centres now.
        radii: (J,) inflated radii (the robot's centre must stay outside).
        velocities: (J, 2) estimated velocities (m/s).
    """

    centers: np.ndarray
    radii: np.ndarray
    velocities: np.ndarray

    @staticmethod
    def none() -> Movers:
        """No movers."""
        return Movers(np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))


@dataclass
class GlobalPlan:
    """A whole path.

    Attributes:
        points: (K, 2) polyline from start to goal (or to the paper's next waypoint).
        length: its length (m).
        routes: number of candidate routes considered.
        wait: seconds to hold before setting off (giving way to a mover).
        clearance: least predicted gap (m) to a mover over the horizon (inf without).
    """

    points: np.ndarray
    length: float
    routes: int
    wait: float = 0.0
    clearance: float = np.inf


@numba.njit(cache=True)
def _interp(s: float, cum: np.ndarray, fp: np.ndarray, j: int) -> float:
    """``np.interp(s, cum, fp)`` (NumPy's formula) with ``cum[j] <= s < cum[j + 1]``."""
    if s == cum[j]:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (cum[j + 1] - cum[j])
    res = slope * (s - cum[j]) + fp[j]
    if math.isnan(res):
        res = slope * (s - cum[j + 1]) + fp[j + 1]
        if math.isnan(res) and fp[j] == fp[j + 1]:
            res = fp[j]
    return res


@numba.njit(cache=True)
def mover_clearance_kernel(route: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                           velocities: np.ndarray, speed: float, waits: np.ndarray,
                           horizon: float, spacing: float) -> np.ndarray:
    """:func:`mover_clearance` compiled (its arithmetic, sample by sample).

    Callable from other kernels: every array C-contiguous float64.

    Args:
        route: (K, 2) polyline.
        centers: (M, 2) the movers' centres now.
        radii: (M,) their inflated radii.
        velocities: (M, 2) their velocities.
        speed: the robot's speed along the route (m/s).
        waits: (W,) waits (s).
        horizon: seconds of driving that are checked.
        spacing: metres between samples along the route.

    Returns:
        (W,) min over samples and movers of ``distance - inflated radius`` (m).
    """
    k_pts = len(route)
    cum = np.zeros(k_pts)
    for i in range(1, k_pts):
        dx, dy = route[i, 0] - route[i - 1, 0], route[i, 1] - route[i - 1, 1]
        cum[i] = cum[i - 1] + math.sqrt(dx * dx + dy * dy)
    # samples every `spacing` along the route up to `speed * horizon`, and its end
    stop = min(speed * horizon, cum[-1])
    n_s = max(int(math.ceil((stop + 1e-12) / spacing)), 0) + 1
    s = np.empty(n_s)
    for i in range(n_s - 1):
        s[i] = i * spacing
    s[n_s - 1] = stop
    xs, ys = np.empty(n_s), np.empty(n_s)
    j = 0
    for i in range(n_s):
        if s[i] >= cum[-1]:
            xs[i], ys[i] = route[-1, 0], route[-1, 1]
            continue
        while j + 2 < k_pts and cum[j + 1] <= s[i]:
            j += 1
        xs[i] = _interp(s[i], cum, route[:, 0], j)
        ys[i] = _interp(s[i], cum, route[:, 1], j)
    dt = spacing / speed
    out = np.empty(len(waits))
    for k in range(len(waits)):
        w = waits[k]
        best = np.inf
        n_hold = max(int(math.ceil((w + 1e-12) / dt)), 0)
        for i in range(n_hold + n_s):
            if i < n_hold:
                t, x, y = i * dt, route[0, 0], route[0, 1]
            else:
                t, x, y = w + s[i - n_hold] / speed, xs[i - n_hold], ys[i - n_hold]
            if t > w + horizon:
                continue
            for m in range(len(radii)):
                fx = centers[m, 0] + t * velocities[m, 0]
                fy = centers[m, 1] + t * velocities[m, 1]
                gap = math.sqrt((x - fx) ** 2 + (y - fy) ** 2) - radii[m]
                if gap < best:
                    best = gap
        out[k] = best
    return out


def mover_clearance(route: np.ndarray, movers: Movers, speed: float,
                    waits: np.ndarray, horizon: float = HORIZON,
                    spacing: float = SAMPLE_SPACING) -> np.ndarray:
    """Least predicted gap between the robot on a route and the movers, per wait.

    The robot holds at ``route[0]`` for the wait, then drives the route at ``speed``;
    each mover keeps its velocity. The first ``horizon`` seconds of driving are
    checked (so a long wait does not hide the route behind the horizon). Samples: every
    ``spacing / speed`` seconds of the hold, then every ``spacing`` metres of the route
    and its end (or where the horizon ends it). Compiled: it is on the per-tick path.

    Args:
        route: (K, 2) polyline.
        movers: the movers now.
        speed: the robot's speed along the route (m/s).
        waits: (W,) waits (s).
        horizon: seconds of driving that are checked.
        spacing: metres between samples along the route.

    Returns:
        (W,) min over samples and movers of ``distance - inflated radius`` (m); inf
        without movers.
    """
    waits = np.ascontiguousarray(waits, dtype=float).reshape(-1)
    if len(movers.radii) == 0:
        return np.full(len(waits), np.inf)
    return mover_clearance_kernel(np.ascontiguousarray(route, dtype=float),
                                  np.ascontiguousarray(movers.centers, dtype=float),
                                  np.ascontiguousarray(movers.radii, dtype=float),
                                  np.ascontiguousarray(movers.velocities, dtype=float),
                                  float(speed), waits, float(horizon), float(spacing))


def _side_steps(start: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
                movers: Movers) -> list[ShortestPath]:
    """Routes that first step off the way of the nearest approaching movers.

    For each of the ``SIDE_MOVERS`` movers closing in fastest, the robot steps
    perpendicular to the mover's velocity (either side, ``SIDE_STEPS`` metres beyond
    its inflated radius) and goes on to the goal by the static map's shortest path:
    the way out when a mover overtakes from behind or comes head on.
    """
    rel = start - movers.centers
    closing = np.einsum("ij,ij->i", rel, movers.velocities) / np.maximum(
        np.linalg.norm(rel, axis=1), 1e-9)
    out: list[ShortestPath] = []
    for j in np.argsort(-closing)[:SIDE_MOVERS]:
        speed = float(np.linalg.norm(movers.velocities[j]))
        if closing[j] <= 0.0 or speed < 1e-6:
            continue
        n = np.array([-movers.velocities[j, 1], movers.velocities[j, 0]]) / speed
        for side in (1.0, -1.0):
            for step in SIDE_STEPS:
                via = start + side * n * step
                if np.any(np.linalg.norm(obstacles.centers - via, axis=1) <= obstacles.radii):
                    continue
                if not clear_from(start, obstacles, via[None])[0]:
                    continue
                rest = TangentGraph(via, goal, obstacles.centers, obstacles.radii).shortest()
                if rest is None:
                    continue
                pts = np.vstack([start, rest.points])
                out.append(ShortestPath(path_length(pts), pts, np.vstack([start, rest.waypoints])))
    return out


def _turning(found: list[ShortestPath], velocity: np.ndarray, speed: float, accel: float,
             waits: np.ndarray) -> np.ndarray:
    """(R, W) seconds of arrival lost while the drive turns onto each route.

    Setting off at once, the velocity changes from ``velocity`` to ``speed`` along the
    route's first leg at ``accel``: half the change's duration is lost. After a wait
    the robot first stops (within the wait, or losing half of what is left) and then
    starts from rest, the same for every route.
    """
    v = np.asarray(velocity, dtype=float)
    heads = []
    for r in found:
        d = np.diff(r.points, axis=0)
        n = np.linalg.norm(d, axis=1)
        k = np.flatnonzero(n > 1e-9)
        heads.append(d[k[0]] / n[k[0]] if len(k) else np.zeros(2))
    dv = np.linalg.norm(speed * np.array(heads) - v, axis=1)  # (R,)
    out = np.empty((len(found), len(waits)))
    out[:, waits <= 0.0] = (dv / (2.0 * accel))[:, None]
    stop = float(np.linalg.norm(v)) / accel
    later = waits > 0.0
    out[:, later] = (speed / (2.0 * accel) + 0.5 * np.maximum(stop - waits[later], 0.0))[None]
    return out


def plan_global(start: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
                movers: Movers | None = None, speed: float = 0.5, routes: int = ROUTES,
                waits: tuple[float, ...] = WAITS, keep: np.ndarray | None = None,
                velocity: np.ndarray | None = None, accel: float = np.inf
                ) -> GlobalPlan | None:
    """The route (and wait) that reaches the goal first without meeting a mover.

    Args:
        start: (2,) start, outside every obstacle.
        goal: (2,) goal.
        obstacles: inflated static obstacles (the path must not enter them).
        movers: inflated movers with their velocities (default none).
        speed: the robot's cruising speed (m/s).
        routes: homotopy classes taken from the tangent graph (of the static map, and
            of the static map with the movers where they are now).
        waits: waits considered before setting off (s).
        keep: (K, 2) the route being followed, from ``start``: kept unless another
            arrives ``HYSTERESIS`` seconds sooner (no dithering between classes).
        velocity: (2,) the robot's velocity now; with a finite ``accel`` each pair pays
            the time the drive needs to turn onto its route (a reversal costs most).
        accel: the drive's acceleration limit (m/s^2).

    Returns:
        The plan (``clearance < 0`` when every pair meets a mover), or None if the
        static map has no path.
    """
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    movers = movers or Movers.none()
    # An obstacle standing on the goal (a mover passing over it) is left out of the
    # route: the last leg is re-planned when it has moved on.
    off_goal = np.linalg.norm(obstacles.centers - goal, axis=1) > obstacles.radii
    graph = TangentGraph(start, goal, obstacles.centers[off_goal], obstacles.radii[off_goal])
    found = graph.routes(routes)
    if not found:
        return None
    if len(movers.radii):
        # Also the classes round the movers where they stand now (in front of, behind).
        dist = np.linalg.norm(movers.centers - start, axis=1)
        here = Obstacles(np.vstack([obstacles.centers, movers.centers]),
                         np.concatenate([obstacles.radii,
                                         np.minimum(movers.radii, dist - 1e-6)]))
        off_goal = np.linalg.norm(here.centers - goal, axis=1) > here.radii
        found += TangentGraph(start, goal, here.centers[off_goal],
                              here.radii[off_goal]).routes(routes)
        found += _side_steps(start, goal, obstacles, movers)
    bonus = np.zeros(len(found))
    if keep is not None and len(keep) >= 2:
        found.append(ShortestPath(path_length(keep), np.asarray(keep, dtype=float),
                                  np.asarray(keep, dtype=float)))
        bonus = np.append(bonus, HYSTERESIS)
    w = np.asarray(waits, dtype=float)
    clear = np.stack([mover_clearance(r.points, movers, speed, w) for r in found])  # (R, W)
    arrival = w[None, :] + np.array([r.length for r in found])[:, None] / speed
    # Earliest arrival; a pair that meets a mover pays DEFICIT_COST seconds per metre
    # of predicted overlap, so a slight, far-off conflict (ODA's business) beats a
    # long detour, and no pair is ever refused outright.
    cost = arrival + DEFICIT_COST * np.maximum(-clear, 0.0) - bonus[:, None]
    if velocity is not None and np.isfinite(accel):
        cost = cost + _turning(found, velocity, speed, accel, w)
    i, k = np.unravel_index(int(np.argmin(cost)), cost.shape)
    best_clear = float(clear[i, k])
    pts = found[i].points
    return GlobalPlan(pts, path_length(pts), len(found), float(w[k]), best_clear)


class GlobalPlanner:
    """The ``pso-mfb-global`` planner: :func:`plan_global`, the paper's step where it fails."""

    def __init__(self, params: PlannerParams, rng: np.random.Generator, speed: float,
                 accel: float = np.inf) -> None:
        """Create the planner.

        Args:
            params: planner parameters (Table 2, the window size).
            rng: random generator (the swarm's).
            speed: the robot's cruising speed (m/s).
            accel: the drive's acceleration limit (m/s^2), for the cost of turning.
        """
        self.params = params
        self.rng = rng
        self.speed = speed
        self.accel = accel
        self.evaluations = 0

    def __call__(self, start: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
                 bounds: np.ndarray, movers: Movers | None = None,
                 keep: np.ndarray | None = None, velocity: np.ndarray | None = None
                 ) -> GlobalPlan | None:
        """Plan from start to goal.

        Args:
            start: (2,) the robot.
            goal: (2,) the goal.
            obstacles: inflated static obstacles.
            bounds: (4,) the arena.
            movers: inflated movers with velocities.
            keep: the route being followed (see :func:`plan_global`).
            velocity: (2,) the robot's velocity now (None: at rest).

        Returns:
            The plan, or None when neither the graph nor the swarm finds a way.
        """
        plan = plan_global(start, goal, obstacles, movers, self.speed, keep=keep,
                           velocity=velocity, accel=self.accel)
        if plan is not None:
            return plan
        # No route in the graph (a mover or the stall memory closes every way): take the
        # paper's next waypoint, one PSO-MFB step, and re-plan from there.
        every = obstacles
        if movers is not None and len(movers.radii):
            every = Obstacles(np.vstack([obstacles.centers, movers.centers]),
                              np.concatenate([obstacles.radii, movers.radii]))
        problem = PlanningProblem.around(start, goal, every, bounds, self.params.search_radius)
        choice = pso_mfb(problem, self.params, self.rng)
        self.evaluations += choice.evaluations
        if choice.point is None:
            return None
        pts = np.vstack([start, choice.point])
        return GlobalPlan(pts, path_length(pts), 0)
