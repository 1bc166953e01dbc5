"""Obstacle Detection and Avoidance (ODA): eq. 27-29, the gap vector and Algorithm 2.

Sectors are numbered i = 1..12 in the paper; arrays here are 0-based, so index k holds
sector ``S_{k+1} = [30 k, 30 (k+1))`` degrees, fixed in the world frame (the robot
never turns, Assumption 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from psomfb.geometry import Circles, circles, point_segment_gap, segments_clear_kernel
from psomfb.sectors import N_SECTORS, SECTOR_WIDTH


def sector_vector_geometric(
    position: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    robot_radius: float,
    sensing_range: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's virtual sensors: the sensory vector Vs by eq. 27-29.

    An obstacle is sensed when it lies within SR surface to surface, that is when its
    centre is within ``Q = r_MR + r_Obs + SR``. It spans the bearings
    ``theta_T -+ asin(r_Obs / d)`` (eq. 27-29); every sector that span meets is
    occupied. The radius is the obstacle's own: Table 1 is consistent with it, not with
    the inflated radius.

    Args:
        position: (2,) robot centre.
        centers: (M, 2) obstacle centres.
        radii: (M,) physical obstacle radii.
        robot_radius: r_MR.
        sensing_range: SR.

    Returns:
        ``(vs, ranges)``: (12,) bool Vs, and (12,) the distance from the robot centre
        to the nearest sensed surface in each sector (``inf`` where free).
    """
    vs = np.zeros(N_SECTORS, dtype=bool)
    ranges = np.full(N_SECTORS, np.inf)
    if len(radii) == 0:
        return vs, ranges
    rel = centers - position
    d = np.hypot(rel[:, 0], rel[:, 1])
    sensed = d <= robot_radius + radii + sensing_range
    if not sensed.any():
        return vs, ranges
    d, r, rel = d[sensed], radii[sensed], rel[sensed]
    theta = np.arctan2(rel[:, 1], rel[:, 0])  # theta_T
    half = np.arcsin(np.clip(r / np.maximum(d, 1e-12), 0.0, 1.0))  # eq. 27
    lo = np.mod(theta - half, 2.0 * np.pi)  # eq. 28, wrapped to [0, 2 pi)
    width = 2.0 * half  # theta_Tp2 - theta_Tp1 (eq. 29 - eq. 28)
    start = np.arange(N_SECTORS) * SECTOR_WIDTH
    # The arc [lo, lo + width] meets [start, start + 30 deg) on the circle: test the
    # sector at its own place and one turn up, so arcs across 0 deg are caught.
    meets = np.zeros((len(d), N_SECTORS), dtype=bool)
    for turn in (0.0, 2.0 * np.pi):
        s = start[None, :] + turn
        meets |= (lo[:, None] < s + SECTOR_WIDTH) & (lo[:, None] + width[:, None] >= s)
    vs = meets.any(axis=0)
    surface = np.where(meets, (d - r)[:, None], np.inf)
    ranges = surface.min(axis=0)
    return vs, ranges


@numba.njit(cache=True)
def gaps_of(vs: np.ndarray) -> np.ndarray:
    """The gap vector Vg of one Vs: gap mu is occupied where sector mu or mu + 1 is.

    Indices wrap, so gap 12 joins sector 12 and sector 1.

    Args:
        vs: (12,) bool sensory vector.

    Returns:
        (12,) bool Vg, True where the gap is occupied.
    """
    n = len(vs)
    vg = np.empty(n, dtype=np.bool_)
    for mu in range(n):
        vg[mu] = vs[mu] or vs[(mu + 1) % n]
    return vg


def gap_vector(vs: np.ndarray) -> np.ndarray:
    """The gap vector Vg from Vs, row by row (:func:`gaps_of`).

    Gap mu is free (0) where sectors mu and mu+1 are free.

    Args:
        vs: (..., 12) bool sensory vector(s).

    Returns:
        (..., 12) bool Vg, True where the gap is occupied.
    """
    vs = np.asarray(vs, dtype=bool)
    rows = np.ascontiguousarray(vs.reshape(-1, N_SECTORS))
    return np.array([gaps_of(row) for row in rows]).reshape(vs.shape)


def gap_angles() -> np.ndarray:
    """Bearing psi_mu = 30 mu degrees of each gap mu = 1..12, in radians.

    Returns:
        (12,) angles; index k is gap mu = k + 1.
    """
    return np.arange(1, N_SECTORS + 1) * SECTOR_WIDTH


_GAP_UNITS = np.stack([np.cos(gap_angles()), np.sin(gap_angles())], axis=1)
_GAP_UNITS.flags.writeable = False


def gap_directions() -> np.ndarray:
    """Unit vector (cos psi_mu, sin psi_mu) of each gap's bearing (Algorithm 2, lines 11, 13).

    Returns:
        (12, 2), read-only; row k is gap mu = k + 1.
    """
    return _GAP_UNITS


@dataclass
class Avoidance:
    """What Algorithm 2 decided.

    Attributes:
        vg: (12,) bool gap vector (True = occupied).
        free_gaps: 1-based indices mu of the free gaps, ascending.
        positions: (len(free_gaps), 2) suggested positions g_mu.
        distances: (len(free_gaps),) their distances to the goal.
        chosen: 1-based index of the chosen gap mu (``fallback`` False), or of the
            bearing psi_mu the fallback took (``fallback`` True); None when nothing is
            chosen.
        target: (2,) the chosen position, or None.
        step: the step length used (``d_sh`` or ``1.5 d_sh``).
        q: Q = r_MR + r_Obs + SR.
        fallback: True when no free gap kept the body clear and ``chosen`` is the
            clearest of the twelve bearings (:func:`algorithm_2`).
    """

    vg: np.ndarray
    free_gaps: np.ndarray
    positions: np.ndarray
    distances: np.ndarray
    chosen: int | None
    target: np.ndarray | None
    step: float
    q: float
    fallback: bool = False


@numba.njit(cache=True)
def algorithm_2(position: np.ndarray, goal: np.ndarray, vg: np.ndarray, d_sh: float,
                q: float, body: Circles
                ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, int, bool]:
    """Algorithm 2's choice of a gap, with the body check and its fallback.

    The step is ``1.5 d_sh`` when ``d_sh < Q/2``, else ``d_sh`` (lines 10-14; d_sh ==
    Q/2, Table 1's case, takes line 13 whatever the order in which Q's three terms were
    summed: equality is judged to within rounding). Each free gap mu suggests
    ``g_mu = p + step (cos psi_mu, sin psi_mu)`` (lines 11, 13); the one nearest the goal
    is chosen (lines 16-18). With ``body`` circles (the sensed obstacles inflated by
    r_MR + margin), a gap counts only if the straight move to g_mu meets none of them;
    if no free gap does (none being free included), the fallback takes, of the twelve
    bearings, the move that keeps the most clearance from them (rounded to 1 nm), ties
    to the one that ends farthest from them, then to the first: the robot backs away
    rather than stands in the path of a moving obstacle.

    Args:
        position: (2,) robot centre MR_Pos.
        goal: (2,) goal GP_Pos.
        vg: (12,) bool gap vector.
        d_sh: the distance to the nearest sensed obstacle (lines 1-5).
        q: Q = r_MR + r_Obs + SR.
        body: the inflated sensed circles (none: the paper's point robot).

    Returns:
        ``(step, free gaps (0-based), their positions g_mu, their distances to the goal,
        the chosen gap (0-based, -1: none), fallback)``.
    """
    units = _GAP_UNITS
    px, py = position[0], position[1]
    step = 1.5 * d_sh if d_sh < q / 2.0 - 1e-9 else d_sh  # lines 10-14
    n = 0
    for mu in range(len(vg)):
        if not vg[mu]:
            n += 1
    free = np.empty(n, np.int64)  # line 7
    positions = np.empty((n, 2))
    distances = np.empty(n)
    k = 0
    for mu in range(len(vg)):
        if not vg[mu]:
            free[k] = mu
            positions[k, 0] = px + step * units[mu, 0]  # lines 11/13
            positions[k, 1] = py + step * units[mu, 1]
            dx, dy = positions[k, 0] - goal[0], positions[k, 1] - goal[1]
            distances[k] = math.sqrt(dx * dx + dy * dy)  # line 16
            k += 1
    checked = len(body.radii) > 0
    usable = np.ones(n, np.bool_)
    if checked and n:
        usable = segments_clear_kernel(position.reshape(1, 2), positions, body.centers,
                                       body.radii)
    chosen, best = -1, math.inf
    for k in range(n):  # line 18: the nearest to the goal among the usable
        if usable[k] and (chosen < 0 or distances[k] < best):
            chosen, best = k, distances[k]
    if chosen >= 0:
        return step, free, positions, distances, free[chosen], False
    if not checked:
        return step, free, positions, distances, -1, False
    # no free gap keeps the body clear: the clearest of the twelve bearings
    best_mu, best_gap, best_end = -1, 0.0, 0.0
    for mu in range(len(units)):
        ex, ey = px + step * units[mu, 0], py + step * units[mu, 1]
        gap, end = math.inf, math.inf
        for j in range(len(body.radii)):
            cx, cy, r = body.centers[j, 0], body.centers[j, 1], body.radii[j]
            gap = min(gap, point_segment_gap(cx, cy, px, py, ex, ey) - r)
            fx, fy = ex - cx, ey - cy
            end = min(end, math.sqrt(fx * fx + fy * fy) - r)
        gap = np.rint(gap * 1e9) / 1e9
        if best_mu < 0 or gap > best_gap or (gap == best_gap and end > best_end):
            best_mu, best_gap, best_end = mu, gap, end
    return step, free, positions, distances, best_mu, True


def avoidance_of(position: np.ndarray, vg: np.ndarray, q: float, result: tuple) -> Avoidance:
    """The :class:`Avoidance` of :func:`algorithm_2`'s result.

    Args:
        position: (2,) robot centre.
        vg: (12,) bool gap vector.
        q: Q of the nearest sensed obstacle.
        result: what :func:`algorithm_2` returned.

    Returns:
        The decision (1-based gap indices; the target ``p + step u_mu`` of the chosen gap).
    """
    step, free, positions, distances, mu, fallback = result
    if mu < 0:
        return Avoidance(vg, free + 1, positions, distances, None, None, step, q)
    target = np.asarray(position, dtype=float) + step * _GAP_UNITS[mu]
    return Avoidance(vg, free + 1, positions, distances, int(mu) + 1, target, step, q,
                     bool(fallback))


class Sensing(NamedTuple):
    """The robot's size and sensing as Algorithm 2 uses them.

    Attributes:
        robot_radius: r_MR (m).
        sensing_range: SR (m).
        margin: ODA's clearance margin around the body (m).
    """

    robot_radius: float
    sensing_range: float
    margin: float


@numba.njit(cache=True)
def q_of(robot_radius: float, obstacle_radius: float, sensing_range: float) -> float:
    """Algorithm 2, line 6: ``Q = r_MR + r_Obs + SR``, the sensing reach of an obstacle.

    Args:
        robot_radius: r_MR.
        obstacle_radius: r_Obs.
        sensing_range: SR.

    Returns:
        Q (m).
    """
    return robot_radius + obstacle_radius + sensing_range


@numba.njit(cache=True)
def reach(px: float, py: float, centers: np.ndarray, radii: np.ndarray,
          robot_radius: float, sensing_range: float) -> tuple[np.ndarray, np.ndarray]:
    """Each obstacle's centre distance from the robot and its Q (Algorithm 2, line 6).

    Args:
        px: robot centre x.
        py: robot centre y.
        centers: (M, 2) the map's centres.
        radii: (M,) their physical radii.
        robot_radius: r_MR.
        sensing_range: SR.

    Returns:
        ``(dist, q)``, both (M,): ``|c - p|`` and ``Q = r_MR + r_Obs + SR``.
    """
    m = len(radii)
    dist = np.empty(m)
    q = np.empty(m)
    for i in range(m):
        dx = centers[i, 0] - px
        dy = centers[i, 1] - py
        dist[i] = math.sqrt(dx * dx + dy * dy)  # lines 1-3: d_i = d(MR_Pos, obs_i_Pos)
        q[i] = q_of(robot_radius, radii[i], sensing_range)  # line 6
    return dist, q


@numba.njit(cache=True)
def avoid_sensed(position: np.ndarray, goal: np.ndarray, occupied: np.ndarray, d_sh: float,
                 obstacle_radius: float, sensed: Circles, sensing: Sensing
                 ) -> tuple[float, np.ndarray, tuple]:
    """Algorithm 2 from line 6 on, once d_sh and r_Obs are known (lines 1-5).

    Q (line 6); Vg, the gap vector of Vs (line 7); the sensed obstacles inflated by
    ``r_MR + margin`` are :func:`algorithm_2`'s body check (none: the paper's point
    robot, no check).

    Args:
        position: (2,) robot centre MR_Pos.
        goal: (2,) goal GP_Pos.
        occupied: (12,) bool Vs.
        d_sh: the shortest centre distance to a sensed obstacle (lines 1-5).
        obstacle_radius: r_Obs of that obstacle.
        sensed: the sensed obstacles' centres and physical radii (or none).
        sensing: r_MR, SR and the margin.

    Returns:
        ``(Q, vg, algorithm_2's result)``.
    """
    q = q_of(sensing.robot_radius, obstacle_radius, sensing.sensing_range)  # line 6
    vg = gaps_of(occupied)  # line 7
    inflated = np.empty(len(sensed.radii))
    for j in range(len(sensed.radii)):
        inflated[j] = sensed.radii[j] + sensing.robot_radius + sensing.margin
    result = algorithm_2(position, goal, vg, d_sh, q, Circles(sensed.centers, inflated))
    return q, vg, result


@numba.njit(cache=True)
def avoid_on_map(position: np.ndarray, goal: np.ndarray, occupied: np.ndarray,
                 dist: np.ndarray, q: np.ndarray, obstacles: Circles, sensing: Sensing
                 ) -> tuple[float, np.ndarray, tuple]:
    """Algorithm 2 on the map's obstacles within Q (the nearest alone if none is).

    The sensed obstacles are those within their Q; the nearest of them gives ``d_sh``
    and ``r_Obs`` (lines 1-5); then :func:`avoid_sensed` (line 6 on), the sensed ones
    being the body check.

    Args:
        position: (2,) robot centre.
        goal: (2,) goal.
        occupied: (12,) bool Vs.
        dist: (M,) centre distances (M >= 1).
        q: (M,) each one's Q (:func:`reach`).
        obstacles: the map's centres and physical radii.
        sensing: r_MR, SR and the margin.

    Returns:
        ``(Q of the nearest, vg, algorithm_2's result)``.
    """
    m = len(dist)
    sensed = np.empty(m, np.bool_)
    k = 0
    for i in range(m):  # lines 1-3: the obstacles sensed (d_i within their Q)
        sensed[i] = dist[i] <= q[i]
        if sensed[i]:
            k += 1
    if k == 0:  # none within Q: the nearest stands for them
        low = dist[0]
        for i in range(1, m):
            low = min(low, dist[i])
        for i in range(m):
            sensed[i] = dist[i] == low
            if sensed[i]:
                k += 1
    nearest, best = 0, math.inf
    for i in range(m):  # lines 4-5: d_sh = min(d_1, ..., d_m), and its r_Obs
        if sensed[i] and dist[i] < best:
            nearest, best = i, dist[i]
    centers = np.empty((k, 2))
    radii = np.empty(k)
    j = 0
    for i in range(m):
        if sensed[i]:
            centers[j, 0], centers[j, 1] = obstacles.centers[i, 0], obstacles.centers[i, 1]
            radii[j] = obstacles.radii[i]
            j += 1
    return avoid_sensed(position, goal, occupied, dist[nearest], obstacles.radii[nearest],
                        Circles(centers, radii), sensing)


def avoid(    position: np.ndarray,
    goal: np.ndarray,
    vs: np.ndarray,
    d_sh: float,
    obstacle_radius: float,
    robot_radius: float,
    sensing_range: float,
    sensed_centers: np.ndarray | None = None,
    sensed_radii: np.ndarray | None = None,
    margin: float = 0.0,
) -> Avoidance:
    """Algorithm 2 (Obstacle Avoidance): choose the free gap whose position is nearest GP.

    The paper treats the robot as a point when it reads Vs (eq. 27 uses r_Obs), so a
    free gap can still lead the robot's body into an obstacle. When the sensed
    obstacles are given, a free gap counts only if the straight move to its position
    keeps clear of them inflated by ``r_MR + margin``; if no free gap does, the
    direction (of the twelve gap bearings) with the most clearance is taken
    (:func:`algorithm_2`).

    Args:
        position: (2,) robot centre MR_Pos.
        goal: (2,) goal GP_Pos.
        vs: (12,) bool sensory vector.
        d_sh: shortest centre-to-centre distance to a sensed obstacle (lines 1-5).
        obstacle_radius: r_Obs of the nearest sensed obstacle.
        robot_radius: r_MR.
        sensing_range: SR.
        sensed_centers: (K, 2) centres of the sensed obstacles, or None (paper only).
        sensed_radii: (K,) their physical radii.
        margin: extra clearance for the body check (m).

    Returns:
        The gap vector, every free gap's position and distance, and the choice.
    """
    if sensed_centers is not None and len(sensed_centers):
        sensed = circles(sensed_centers, sensed_radii)
    else:
        sensed = circles(np.zeros((0, 2)), np.zeros(0))
    p = np.ascontiguousarray(position, dtype=float).reshape(2)
    q, vg, result = avoid_sensed(
        p, np.ascontiguousarray(goal, dtype=float).reshape(2),
        np.ascontiguousarray(vs, dtype=bool).reshape(N_SECTORS), float(d_sh),
        float(obstacle_radius),
        sensed, Sensing(float(robot_radius), float(sensing_range), float(margin)))
    return avoidance_of(p, vg, q, result)
