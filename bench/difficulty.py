"""How hard a world is: BARN's five difficulty metrics, on the testbed's circles.

BARN (Perille, Truong, Xiao and Stone, "Benchmarking Metric Ground Navigation", SSRR
2020) ranks its worlds by five metrics of an occupancy grid: distance to
the closest obstacle, average visibility, dispersion, characteristic dimension and the
tortuosity of the optimal path. The testbed's worlds are circles in a box, so every
ray and every distance here is the closed form against the circles (no rasterised
obstacle, no ray marching); only the points the metrics are averaged over are a grid
(the free cells of the arena) or samples (along the optimal path). The optimal path is
the exact shortest path among the circles inflated by the robot radius and a clearance
(:func:`planners.tangent_graph.shortest_path`, as the sweeps' optimum). What is
computed, and where it follows or leaves BARN, is written out in ``docs/difficulty.md``.

The occupied space of the map is the obstacles at t = 0 (moving ones too) and
everything outside the arena (``[arena] bounds``, or the box the robot is told,
:meth:`world.scenario.Scenario.known_bounds`): as at the border of a finite grid, a ray
ends at the arena's edge.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from planners.tangent_graph import shortest_path
from psomfb.geometry import ray_entry
from world.scenario import Scenario

__all__ = ["DEFAULTS", "Difficulty", "DifficultySettings", "characteristic_dimensions",
           "difficulty", "dispersions", "grid_cells", "obstacle_distances",
           "path_samples", "ray_directions", "ray_lengths", "world_difficulty"]

#: Points per block of the grid's rays (a block's (points, rays) lengths: 8 MB at 64 rays).
BLOCK = 1 << 14


class Difficulty(NamedTuple):
    """A world's difficulty metrics (``docs/difficulty.md`` defines each).

    Attributes:
        closest_obstacle: m, mean over the optimal path's samples of the distance from
            the sample to the nearest occupied point (obstacle surface or arena edge);
            BARN's "distance to closest obstacle". NaN where no path exists.
        average_visibility: m, mean over the arena's free cells of the mean length of
            the cell centre's rays, each ended by the first obstacle, the arena edge or
            the cap. NaN where no cell is free.
        dispersion: mean over the path's samples of the number of changes, round the
            sample's rays in order (cyclically), between a ray that meets an obstacle or
            the edge within the cap and one that does not. NaN where no path exists.
        characteristic_dimension: m, mean over the path's samples of the shortest axis
            through the sample: the least, over the ray pairs k, k + rays/2, of the two
            rays' summed lengths (each capped). NaN where no path exists.
        tortuosity: the optimal path's length over the start-goal distance (>= 1;
            1 where start and goal coincide); ``inf`` where no path exists.
        solvable: a path exists among the inflated circles.
        path_length: m, the optimal path's length (``inf`` where none exists).
        straight_distance: m, the start-goal distance.
        path_visibility: m, the mean over the path's samples of their rays' mean
            length (BARN's per-point visibility on the path; NaN where no path exists).
    """

    closest_obstacle: float
    average_visibility: float
    dispersion: float
    characteristic_dimension: float
    tortuosity: float
    solvable: bool
    path_length: float
    straight_distance: float
    path_visibility: float


class DifficultySettings(NamedTuple):
    """How the metrics are taken.

    Attributes:
        clearance: m, added to every obstacle's radius and the robot's for the optimal
            path (the sweeps' ``CLEARANCE``).
        resolution: m, the grid's cell side and the spacing of the path's samples.
        rays: rays per point, evenly spaced from angle 0 (even, >= 4).
        ray_cap: m, the longest a ray is followed.
    """

    clearance: float = 0.05
    resolution: float = 0.05
    rays: int = 64
    ray_cap: float = 4.0


#: The settings :func:`difficulty` uses by default.
DEFAULTS = DifficultySettings()


def ray_directions(rays: int) -> np.ndarray:
    """Unit vectors at angles 2 pi k / rays, k = 0 .. rays - 1.

    Args:
        rays: how many.

    Returns:
        (rays, 2) directions.
    """
    theta = 2.0 * math.pi * np.arange(rays) / rays
    return np.stack([np.cos(theta), np.sin(theta)], axis=1)


@numba.njit(cache=False)
def _cast_rays(points: np.ndarray, ux: np.ndarray, uy: np.ndarray, centers: np.ndarray,
               radii: np.ndarray, bounds: np.ndarray, cap: float, out: np.ndarray,
               free: np.ndarray) -> None:
    """Fill ``out[i, k]`` with ray k's length from point i, ``free[i]`` with its freedom.

    A ray starts at the cap or the arena's edge, whichever is nearer (the least
    positive (edge - p) / u over the two axes); then each circle lowers it where the
    ray enters it first, by :func:`psomfb.geometry.ray_entry` (the rangefinder's rule,
    closed form; a ray that only touches a circle misses it). Only the rays inside a
    circle's angular shadow, phi +- asin(r / |c - p|) widened by a ray either side
    against rounding, are tested (the others miss it), and circles whose surface is
    beyond the cap are skipped. A point outside the arena or inside a circle is not
    free and its rays have length 0. Measured: 0.05-0.12 s a world of the suites at
    the defaults, where NumPy blocks over every (point, circle, ray) took 0.25-1.3 s. Not cached
    (``cache=False``): the kernel cache covers the packages of
    :data:`psomfb.kernel_cache.KERNEL_PACKAGES`, not ``bench``; compiling takes about
    0.3 s once a process.
    """
    rays = len(ux)
    step = 2.0 * math.pi / rays
    xmin, ymin, xmax, ymax = bounds[0], bounds[1], bounds[2], bounds[3]
    for i in range(len(points)):
        px, py = points[i, 0], points[i, 1]
        free[i] = xmin <= px <= xmax and ymin <= py <= ymax
        if not free[i]:
            out[i, :] = 0.0
            continue
        for k in range(rays):
            t = cap
            if ux[k] > 0.0:
                t = min(t, (xmax - px) / ux[k])
            elif ux[k] < 0.0:
                t = min(t, (xmin - px) / ux[k])
            if uy[k] > 0.0:
                t = min(t, (ymax - py) / uy[k])
            elif uy[k] < 0.0:
                t = min(t, (ymin - py) / uy[k])
            out[i, k] = t
        for m in range(len(radii)):
            dx, dy, r = centers[m, 0] - px, centers[m, 1] - py, radii[m]
            dd = dx * dx + dy * dy
            if dd <= r * r:
                out[i, :] = 0.0
                free[i] = False
                break
            dist = math.sqrt(dd)
            if dist - r >= cap:
                continue
            phi, alpha = math.atan2(dy, dx), math.asin(r / dist)
            for kk in range(math.floor((phi - alpha) / step) - 1,
                            math.ceil((phi + alpha) / step) + 2):
                k = kk % rays
                t = ray_entry(px, py, ux[k], uy[k], centers[m, 0], centers[m, 1], r)
                if t < out[i, k]:
                    out[i, k] = t


def _rays_and_free(points: np.ndarray, rays: int, centers: np.ndarray, radii: np.ndarray,
                   bounds: np.ndarray, cap: float) -> tuple[np.ndarray, np.ndarray]:
    """(P, R) ray lengths and (P,) whether each point is free (:func:`_cast_rays`)."""
    points = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
    directions = ray_directions(rays)
    out = np.empty((len(points), rays))
    free = np.empty(len(points), dtype=np.bool_)
    _cast_rays(points, np.ascontiguousarray(directions[:, 0]),
               np.ascontiguousarray(directions[:, 1]),
               np.ascontiguousarray(centers, dtype=float).reshape(-1, 2),
               np.ascontiguousarray(radii, dtype=float).reshape(-1),
               np.ascontiguousarray(bounds, dtype=float), float(cap), out, free)
    return out, free


def ray_lengths(points: np.ndarray, rays: int, centers: np.ndarray, radii: np.ndarray,
                bounds: np.ndarray, cap: float) -> np.ndarray:
    """Each ray's length to the first circle or the arena's edge, at most the cap.

    A ray p + t u enters the circle |x - c| = r at t = b - sqrt(b^2 - |c - p|^2 + r^2),
    b = u . (c - p), where that is real, positive and not a mere touch
    (:func:`psomfb.geometry.ray_entry`, the rangefinder's rule); it leaves the arena
    at the least positive (edge - p) / u over the two axes. A point inside a circle or
    outside the arena has rays of length 0.

    Args:
        points: (P, 2) ray origins.
        rays: R, the rays at angles 2 pi k / R (:func:`ray_directions`).
        centers: (M, 2) circle centres.
        radii: (M,) radii.
        bounds: (4,) arena ``[xmin, ymin, xmax, ymax]``.
        cap: the longest ray (m).

    Returns:
        (P, R) lengths in [0, cap].
    """
    return _rays_and_free(points, rays, centers, radii, bounds, cap)[0]


def obstacle_distances(points: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                       bounds: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest circle's surface or the arena's edge.

    BARN's distance to the closest obstacle (there to the nearest occupied cell).

    Args:
        points: (P, 2) points.
        centers: (M, 2) circle centres.
        radii: (M,) radii.
        bounds: (4,) arena ``[xmin, ymin, xmax, ymax]``.

    Returns:
        (P,) distances, 0 for a point inside a circle or outside the arena.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    bounds = np.asarray(bounds, dtype=float)
    walls = np.minimum(points - bounds[:2], bounds[2:] - points).min(axis=1)
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    if len(centers):
        gap = np.linalg.norm(points[:, None, :] - centers[None], axis=2) - np.asarray(radii)
        walls = np.minimum(walls, gap.min(axis=1))
    return np.maximum(walls, 0.0)


def dispersions(lengths: np.ndarray, cap: float) -> np.ndarray:
    """BARN's dispersion at each point: hit/free changes round its rays.

    A ray is a hit where it ends before the cap (it met an obstacle or the arena's
    edge); the count runs over consecutive rays, the last and the first included.

    Args:
        lengths: (P, R) ray lengths from :func:`ray_lengths`, rays in angular order.
        cap: the cap they were cut at.

    Returns:
        (P,) counts (even integers, as floats).
    """
    hit = lengths < cap
    return (hit != np.roll(hit, -1, axis=1)).sum(axis=1).astype(float)


def characteristic_dimensions(lengths: np.ndarray) -> np.ndarray:
    """The shortest axis through each point: min over k of ray k + ray k + R/2.

    BARN's characteristic dimension: the visibility of the axis (a ray and its
    opposite) with the lowest visibility.

    Args:
        lengths: (P, R) ray lengths, R even, rays in angular order from angle 0.

    Returns:
        (P,) lengths (m), at most twice the cap.
    """
    half = lengths.shape[1] // 2
    return (lengths[:, :half] + lengths[:, half:2 * half]).min(axis=1)


def grid_cells(bounds: np.ndarray, resolution: float) -> np.ndarray:
    """Centres of the arena's grid: square cells of side ``resolution``.

    ``n = floor(width / resolution)`` cells per axis (at least one), the grid centred
    in the arena (a width not a multiple of the resolution leaves equal margins).

    Args:
        bounds: (4,) ``[xmin, ymin, xmax, ymax]``.
        resolution: cell side (m).

    Returns:
        (nx * ny, 2) centres, x fastest.
    """
    bounds = np.asarray(bounds, dtype=float)
    axes = []
    for axis in (0, 1):
        width = bounds[axis + 2] - bounds[axis]
        n = max(1, int(math.floor(width / resolution + 1e-9)))
        margin = (width - n * resolution) / 2.0
        axes.append(bounds[axis] + margin + (np.arange(n) + 0.5) * resolution)
    gx, gy = np.meshgrid(axes[0], axes[1])
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def path_samples(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points evenly spaced along a polyline, both ends included.

    Args:
        points: (K, 2) polyline.
        spacing: the largest gap between samples (m).

    Returns:
        (n + 1, 2) samples, n = ceil(polyline length / spacing) (one point for a
        polyline of length 0).
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 0.0])
    points, seg = points[keep], seg[seg > 0.0]
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] == 0.0:
        return points[:1]
    at = np.linspace(0.0, s[-1], int(math.ceil(s[-1] / spacing - 1e-9)) + 1)
    return np.stack([np.interp(at, s, points[:, 0]), np.interp(at, s, points[:, 1])], axis=1)


def world_difficulty(start: np.ndarray, goal: np.ndarray, centers: np.ndarray,
                     radii: np.ndarray, robot_radius: float, bounds: np.ndarray,
                     settings: DifficultySettings = DEFAULTS) -> Difficulty:
    """The metrics of a world given as geometry.

    Args:
        start: (2,) the robot's start.
        goal: (2,) its goal.
        centers: (M, 2) obstacle centres.
        radii: (M,) obstacle radii (not inflated).
        robot_radius: r_MR (m).
        bounds: (4,) arena ``[xmin, ymin, xmax, ymax]``.
        settings: clearance, grid, rays and cap.

    Returns:
        The metrics.

    Raises:
        ValueError: a resolution, clearance or cap out of range, or an odd or too
            small ray count.
    """
    clearance, resolution, rays, cap = settings
    if not (resolution > 0 and cap > 0 and clearance >= 0):
        raise ValueError(f"resolution and ray_cap must be > 0, clearance >= 0: {settings}")
    if rays < 4 or rays % 2:
        raise ValueError(f"rays must be even and >= 4, got {rays}")
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    bounds = np.asarray(bounds, dtype=float)

    total, count = 0.0, 0
    cells = grid_cells(bounds, resolution)
    for i in range(0, len(cells), BLOCK):
        lengths, free = _rays_and_free(cells[i:i + BLOCK], rays, centers, radii, bounds, cap)
        total += float(lengths[free].sum())
        count += int(free.sum())
    visibility = total / (count * rays) if count else math.nan

    straight = float(np.linalg.norm(goal - start))
    sp = shortest_path(start, goal, centers, radii + robot_radius + clearance)
    if sp is None:
        return Difficulty(math.nan, visibility, math.nan, math.nan, math.inf, False,
                          math.inf, straight, math.nan)
    samples = path_samples(sp.points, resolution)
    lengths = ray_lengths(samples, rays, centers, radii, bounds, cap)
    return Difficulty(
        closest_obstacle=float(obstacle_distances(samples, centers, radii, bounds).mean()),
        average_visibility=visibility,
        dispersion=float(dispersions(lengths, cap).mean()),
        characteristic_dimension=float(characteristic_dimensions(lengths).mean()),
        tortuosity=sp.length / straight if straight > 0 else 1.0,
        solvable=True,
        path_length=float(sp.length),
        straight_distance=straight,
        path_visibility=float(lengths.mean()),
    )


def difficulty(scenario: Scenario, clearance: float = 0.05, resolution: float = 0.05,
               rays: int = 64, ray_cap: float = 4.0) -> Difficulty:
    """The BARN difficulty metrics of a world (its obstacles at t = 0).

    Args:
        scenario: the world; its arena is ``[arena] bounds`` or, without them, the
            box the robot is told (:meth:`~world.scenario.Scenario.known_bounds`).
        clearance: m, added to the inflated radii of the optimal path.
        resolution: m, grid cell side and path sample spacing.
        rays: rays per point (even, >= 4).
        ray_cap: m, the longest ray.

    Returns:
        The metrics (:class:`Difficulty`).
    """
    return world_difficulty(scenario.start, scenario.goal, scenario.motion.center0,
                            scenario.motion.radii, scenario.robot_radius,
                            scenario.known_bounds(),
                            DifficultySettings(clearance, resolution, rays, ray_cap))
