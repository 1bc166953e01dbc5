"""Obstacle Detection and Avoidance (ODA): eq. 27-29, the gap vector and Algorithm 2.

Sectors are numbered i = 1..12 in the paper; arrays here are 0-based, so index k holds
sector ``S_{k+1} = [30 k, 30 (k+1))`` degrees, fixed in the world frame (the robot
never turns, Assumption 4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psomfb import compiled
from psomfb.geometry import point_segment_distance, segments_clear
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


_NEXT_SECTOR = (np.arange(N_SECTORS) + 1) % N_SECTORS  # sector mu + 1 of each mu, wrapping


def gap_vector(vs: np.ndarray) -> np.ndarray:
    """The gap vector Vg from Vs: gap mu is free (0) where sectors mu and mu+1 are free.

    Indices wrap, so gap 12 joins sector 12 and sector 1.

    Args:
        vs: (..., 12) bool sensory vector(s).

    Returns:
        (..., 12) bool Vg, True where the gap is occupied.
    """
    vs = np.asarray(vs, dtype=bool)
    return vs | vs[..., _NEXT_SECTOR]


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
        chosen: 1-based index of the chosen gap, or None when no gap is free.
        target: (2,) the chosen position, or None.
        step: the step length used (``d_sh`` or ``1.5 d_sh``).
        q: Q = r_MR + r_Obs + SR.
    """

    vg: np.ndarray
    free_gaps: np.ndarray
    positions: np.ndarray
    distances: np.ndarray
    chosen: int | None
    target: np.ndarray | None
    step: float
    q: float


def compiled_avoidance(position: np.ndarray, vg: np.ndarray, step: float, q: float,
                       free: np.ndarray, positions: np.ndarray, distances: np.ndarray,
                       chosen: int, fallback: bool) -> Avoidance:
    """The :class:`Avoidance` of the compiled Algorithm 2's result.

    Args:
        position: (2,) robot centre.
        vg: (12,) bool gap vector.
        step: the step length.
        q: Q of the nearest sensed obstacle.
        free: the free gaps, 0-based.
        positions: (len(free), 2) their positions.
        distances: their distances to the goal.
        chosen: the chosen entry of ``free`` (-1: none), or with ``fallback`` the
            chosen bearing (``compiled.avoid_fallback``), both 0-based.
        fallback: no free gap's move clears the body.

    Returns:
        The decision, as :func:`avoid` reports it.
    """
    if fallback:
        target = np.asarray(position, dtype=float) + step * gap_directions()[chosen]
        return Avoidance(vg, free + 1, positions, distances, chosen + 1, target, step, q)
    if chosen < 0:
        return Avoidance(vg, free + 1, positions, distances, None, None, step, q)
    return Avoidance(vg, free + 1, positions, distances, int(free[chosen] + 1),
                     positions[chosen].copy(), step, q)


def avoid(
    position: np.ndarray,
    goal: np.ndarray,
    vs: np.ndarray,
    d_sh: float,
    obstacle_radius: float,
    robot_radius: float,
    sensing_range: float,
    sensed_centers: np.ndarray | None = None,
    sensed_radii: np.ndarray | None = None,
    margin: float = 0.0,
    reference: bool = False,
) -> Avoidance:
    """Algorithm 2 (Obstacle Avoidance): choose the free gap whose position is nearest GP.

    The paper treats the robot as a point when it reads Vs (eq. 27 uses r_Obs), so a
    free gap can still lead the robot's body into an obstacle. When the sensed
    obstacles are given, a free gap counts only if the straight move to its position
    keeps clear of them inflated by ``r_MR + margin``; if no free gap does, the
    direction (of the twelve gap bearings) with the most clearance is taken, so the
    robot backs away rather than stands still in the path of a moving obstacle.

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
        reference: run this NumPy code rather than its compiled form
            (``psomfb.compiled.avoid`` and ``avoid_fallback``: the same arithmetic),
            which the navigator uses.

    Returns:
        The gap vector, every free gap's position and distance, and the choice.
    """
    q = robot_radius + obstacle_radius + sensing_range  # line 6
    vg = gap_vector(vs)
    if not reference:
        given = sensed_centers is not None and len(sensed_centers) > 0
        centers = (np.ascontiguousarray(sensed_centers, dtype=float).reshape(-1, 2) if given
                   else np.zeros((0, 2)))
        inflated = (np.ascontiguousarray(sensed_radii + robot_radius + margin, dtype=float)
                    if given else np.zeros(0))
        step, free, positions, distances, k, fallback = compiled.avoid(
            float(position[0]), float(position[1]), float(goal[0]), float(goal[1]), vg,
            float(d_sh), q, gap_directions(), centers, inflated)
        if fallback:
            k = compiled.avoid_fallback(float(position[0]), float(position[1]), step,
                                        gap_directions(), centers, inflated)
        return compiled_avoidance(position, vg, step, q, free, positions, distances, k,
                                  fallback)
    free = np.flatnonzero(~vg)  # line 7, 0-based
    # lines 10-14; d_sh == Q/2 (Table 1's case) takes line 13 whatever the order in which
    # Q's three terms were summed: equality is judged to within rounding.
    step = 1.5 * d_sh if d_sh < q / 2.0 - 1e-9 else d_sh
    all_positions = position + step * gap_directions()  # lines 11/13
    positions = all_positions[free]
    distances = np.linalg.norm(positions - goal, axis=1)  # line 16
    usable = np.ones(len(free), dtype=bool)
    if sensed_centers is not None and len(sensed_centers):
        inflated = sensed_radii + robot_radius + margin
        usable = segments_clear(position, positions, sensed_centers, inflated)
        if not usable.any():
            # No free gap keeps the body clear: back away along the clearest bearing.
            # When the robot is already inside the margin every bearing ties on the
            # clearance along its move (it is least at the start): the one that ends
            # farthest from the obstacles (straight away from the nearest) wins.
            gap = point_segment_distance(sensed_centers[None, :, :], position,
                                         all_positions[:, None, :]) - inflated
            end = (np.linalg.norm(all_positions[:, None, :] - sensed_centers[None], axis=2)
                   - inflated).min(axis=1)
            k = int(np.lexsort((-end, -np.round(gap.min(axis=1), 9)))[0])
            return Avoidance(vg, free + 1, positions, distances, k + 1,
                             all_positions[k].copy(), step, q)
    if len(free) == 0:
        return Avoidance(vg, free + 1, positions, distances, None, None, step, q)
    k = int(np.argmin(np.where(usable, distances, np.inf)))  # line 18
    return Avoidance(vg, free + 1, positions, distances, int(free[k] + 1),
                     positions[k].copy(), step, q)
