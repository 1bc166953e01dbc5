"""BARN's difficulty metrics on worlds worked by hand (bench/difficulty.py)."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from bench.difficulty import (
    characteristic_dimensions,
    difficulty,
    dispersions,
    obstacle_distances,
    ray_lengths,
)
from bench.worlds import suite_world
from tests.conftest import ROOT
from world.generators import world_scenario


def _world(start, goal, obstacles, bounds, radius=0.3):
    return world_scenario({
        "name": "hand", "robot": {"start": list(start), "goal": list(goal), "radius": radius},
        "arena": {"bounds": list(bounds)}, "obstacles": obstacles})


def test_empty_arena_path_is_straight_and_rays_end_at_the_walls():
    # 2 m x 2 m, no obstacle; start and goal on the mid-line y = 1.
    world = _world([0.5, 1.0], [1.5, 1.0], [], [0.0, 0.0, 2.0, 2.0])
    # resolution 2: one cell, centred at (1, 1). 8 rays: 4 along the axes reach a wall
    # at 1 m, 4 diagonals reach a corner at sqrt(2) m, all under the 4 m cap.
    d = difficulty(world, resolution=2.0, rays=8)
    assert d.solvable and d.tortuosity == 1.0 and d.path_length == pytest.approx(1.0)
    assert d.average_visibility == pytest.approx((4 * 1.0 + 4 * math.sqrt(2)) / 8)
    # a 1.2 m cap cuts the diagonals: (4 * 1 + 4 * 1.2) / 8
    assert difficulty(world, resolution=2.0, rays=8, ray_cap=1.2).average_visibility == (
        pytest.approx(1.1))
    # The path's samples at resolution 0.05: x = 0.5, 0.55, .., 1.5 (21); the nearest occupied
    # point is the left or right wall at min(x, 2 - x) (the top and bottom walls are 1
    # m away): 2 (0.5 + 0.55 + .. + 0.95) + 1.0 = 2 * 7.25 + 1 = 15.5 over 21.
    assert difficulty(world).closest_obstacle == pytest.approx(15.5 / 21)


def test_cap_binds_everywhere_in_a_large_empty_arena():
    # 1 m cells in a 10 m arena: every centre is >= 0.5 m from every wall, so every ray
    # with a 0.5 m cap has exactly the cap's length.
    world = _world([1.5, 1.5], [8.5, 8.5], [], [0.0, 0.0, 10.0, 10.0])
    assert difficulty(world, resolution=1.0, ray_cap=0.5).average_visibility == (
        pytest.approx(0.5))
    # and from a corner cell (0.5, 0.5), 8 rays capped at 2 m: the walls x = 0 and y = 0
    # at 0.5 m along -x and -y, at 0.5 sqrt 2 along the diagonals 135, 225 and 315 deg
    lengths = ray_lengths(np.array([[0.5, 0.5]]), 8, np.zeros((0, 2)), np.zeros(0),
                          np.array([0.0, 0.0, 10.0, 10.0]), 2.0)[0]
    np.testing.assert_allclose(lengths, [2.0, 2.0, 2.0, 0.5 * math.sqrt(2), 0.5,
                                         0.5 * math.sqrt(2), 0.5, 0.5 * math.sqrt(2)])


def test_a_point_outside_the_arena_sees_nothing():
    lengths = ray_lengths(np.array([[-0.1, 5.0], [5.0, 10.5]]), 8, np.zeros((0, 2)),
                          np.zeros(0), np.array([0.0, 0.0, 10.0, 10.0]), 2.0)
    assert (lengths == 0.0).all()
    # inside a circle (r 1 at (5, 5)) too
    inside = ray_lengths(np.array([[5.5, 5.0]]), 8, np.array([[5.0, 5.0]]), np.array([1.0]),
                         np.array([0.0, 0.0, 10.0, 10.0]), 2.0)
    assert (inside == 0.0).all()


def test_a_circle_whose_centre_is_beyond_the_cap_still_ends_rays():
    # centre 4.2 m along +x, r 0.5: its surface is 3.7 m away, under the 4 m cap
    lengths = ray_lengths(np.zeros((1, 2)), 8, np.array([[4.2, 0.0]]), np.array([0.5]),
                          np.array([-9.0, -9.0, 9.0, 9.0]), 4.0)
    np.testing.assert_allclose(lengths[0], [3.7] + [4.0] * 7)


def test_only_free_cells_are_averaged():
    # A 2 m x 4 m arena at resolution 2: cells at (1, 1) and (1, 3). A circle at
    # (1, 3.5) of r 0.55 covers (1, 3), so only (1, 1) counts. Its 8 rays: the walls at
    # 1 m along 0, 180 and 270 deg, sqrt 2 along the four diagonals (the circle spans
    # y >= 2.95 and x in [0.45, 1.55], off the 45 and 135 deg rays before they leave
    # at y = 2), and the circle's bottom at 2.95 - 1 = 1.95 m along 90 deg.
    world = _world([0.5, 0.5], [1.5, 1.5], [{"center": [1.0, 3.5], "radius": 0.55}],
                   [0.0, 0.0, 2.0, 4.0])
    d = difficulty(world, resolution=2.0, rays=8)
    assert d.average_visibility == pytest.approx((3 * 1.0 + 1.95 + 4 * math.sqrt(2)) / 8)


def test_nearest_obstacle_is_a_circle_or_the_edge():
    # Arena [0, 10]^2, a circle of r 1 at (3, 5): from (0.3, 5) the edge is 0.3 m away
    # (the circle 1.7 m), from (1.5, 5) the circle's surface 0.5 m, inside it 0.
    got = obstacle_distances(np.array([[0.3, 5.0], [1.5, 5.0], [3.2, 5.0]]),
                             np.array([[3.0, 5.0]]), np.array([1.0]),
                             np.array([0.0, 0.0, 10.0, 10.0]))
    np.testing.assert_allclose(got, [0.3, 0.5, 0.0])


def test_one_circle_shadow_across_ray_zero():
    # A circle of r 0.4 seen 2 m away at 10 deg: its shadow is 10 +- asin(0.2) =
    # -1.54 .. 21.54 deg, so with 64 rays (5.625 deg apart) rays 0, 1, 2, 3 meet it and
    # ray 63 (-5.625 deg) does not: one hit arc across the first ray, 2 changes.
    a = math.radians(10.0)
    lengths = ray_lengths(np.zeros((1, 2)), 64, np.array([[2 * math.cos(a), 2 * math.sin(a)]]),
                          np.array([0.4]), np.array([-9.0, -9.0, 9.0, 9.0]), 4.0)
    hit = lengths[0] < 4.0
    assert hit[:4].all() and not hit[4:].any()
    assert dispersions(lengths, 4.0)[0] == 2.0
    # ray 0 along +x: b = 2 cos 10 deg, h = 2 sin 10 deg, t = b - sqrt(0.4^2 - h^2)
    b, h = 2 * math.cos(a), 2 * math.sin(a)
    assert lengths[0, 0] == pytest.approx(b - math.sqrt(0.16 - h * h))


@pytest.mark.parametrize("motion", [{}, {"motion": "linear", "speed": 0.2, "heading_deg": 90.0}])
def test_one_circle_on_the_straight_line(motion):
    # Start (1, 2), goal (5, 2), an obstacle of radius 0.5 at (3, 2) (moving or not:
    # the metrics take it at t = 0). Inflated by r_MR 0.3 + clearance 0.05: R = 0.85 at
    # d = 2 from each end. The path: a tangent of sqrt(d^2 - R^2), an arc of R (pi - 2
    # acos(R / d)), the other tangent.
    rho, R, dist = 0.5, 0.85, 2.0
    world = _world([1.0, 2.0], [5.0, 2.0], [{"center": [3.0, 2.0], "radius": rho, **motion}],
                   [-5.0, -5.0, 11.0, 9.0])
    d = difficulty(world)
    tangent = math.sqrt(dist**2 - R**2)
    arc = R * (math.pi - 2.0 * math.acos(R / dist))
    length = 2 * tangent + arc
    assert d.path_length == pytest.approx(length, abs=1e-9)
    assert d.tortuosity == pytest.approx(length / 4.0, abs=1e-9)
    assert d.straight_distance == 4.0
    # Closest obstacle, continuous mean along the path (the walls are >= 6 m away): on
    # a tangent at x from the tangent point the centre is sqrt(R^2 + x^2) away, so the
    # surface sqrt(R^2 + x^2) - rho; its integral over [0, T] is
    # (T d + R^2 asinh(T / R)) / 2 - rho T; on the arc it is R - rho = 0.35 throughout.
    tangent_integral = (tangent * dist + R**2 * math.asinh(tangent / R)) / 2 - rho * tangent
    mean = (2 * tangent_integral + arc * (R - rho)) / length
    assert d.closest_obstacle == pytest.approx(mean, abs=0.01)  # 5 cm samples, not the integral


def test_corridor_dispersion_and_characteristic_dimension_at_a_point():
    # Two rows of overlapping circles (r = 0.3, centres every 0.2 m at x = -1 .. 1) at
    # y = +1 and y = -1, arena walls 10 m away. From the origin every point of a row is
    # within sqrt(1.3^2 + 1.3^2) < 4 m, so a ray meets a row before the cap exactly when
    # it is inside the row's angular shadow: the upper row's spans 45 deg +- asin(0.3 /
    # sqrt 2) = 32.75 deg to 147.25 deg, the lower one's its mirror image; the rays along
    # the corridor meet nothing. Hit, free, hit, free round the circle: 4 changes.
    xs = np.round(np.arange(-1.0, 1.0001, 0.2), 10)
    centers = np.array([[x, y] for y in (1.0, -1.0) for x in xs])
    radii = np.full(len(centers), 0.3)
    bounds = np.array([-10.0, -10.0, 10.0, 10.0])
    lengths = ray_lengths(np.zeros((1, 2)), 64, centers, radii, bounds, 4.0)
    assert dispersions(lengths, 4.0)[0] == 4.0
    # 64 rays of 5.625 deg: ray 6 (33.75 deg) is the first in the shadow, ray 5 not
    hit = lengths[0] < 4.0
    assert hit[6:27].all() and not hit[:6].any() and not hit[27:38].any()
    # Ray 16 (straight up) meets the circle at (0, 1) at y = 0.7, ray 48 its mirror;
    # no circle point is nearer than |y| >= 0.7, so the narrowest axis is 0.7 + 0.7.
    assert lengths[0, 16] == pytest.approx(0.7) and lengths[0, 48] == pytest.approx(0.7)
    assert lengths[0, 0] == 4.0
    assert characteristic_dimensions(lengths)[0] == pytest.approx(1.4)
    # Half-way to the upper row, at (0, 0.5): the same 4 changes, and the narrowest
    # axis is still the corridor's width (an axis tilted by phi from the vertical
    # meets points with |y| >= 0.7, so it is >= (0.2 + 1.2) / cos phi), not twice the
    # nearest ray (0.2 m).
    off = ray_lengths(np.array([[0.0, 0.5]]), 64, centers, radii, bounds, 4.0)
    assert off[0, 16] == pytest.approx(0.2) and off[0, 48] == pytest.approx(1.2)
    assert dispersions(off, 4.0)[0] == 4.0
    assert characteristic_dimensions(off)[0] == pytest.approx(1.4)


def test_more_clutter_means_longer_paths_and_less_visibility():
    # Seeded cluttered worlds with their obstacles added one block at a time: the
    # shortest path can only get longer, the free cells' rays only shorter.
    for k in (0, 1, 4):
        world = suite_world("cluttered", k)
        obstacles = world["obstacles"]
        seen = [difficulty(world_scenario({**world, "obstacles": obstacles[:n]}),
                           resolution=0.1)
                for n in range(0, len(obstacles) + 1, 3)]
        tort = [d.tortuosity for d in seen]
        vis = [d.average_visibility for d in seen]
        assert tort[0] == pytest.approx(1.0)
        assert all(b >= a - 1e-12 for a, b in zip(tort, tort[1:], strict=False)), (k, tort)
        assert tort[-1] > 1.0, k
        assert all(b < a for a, b in zip(vis, vis[1:], strict=False)), (k, vis)


def test_the_same_world_gives_the_same_metrics():
    a = difficulty(world_scenario(suite_world("stress", 7)))
    b = difficulty(world_scenario(suite_world("stress", 7)))
    assert a == b
    assert a != difficulty(world_scenario(suite_world("stress", 8)))


def test_an_enclosed_goal_has_no_path():
    # Twelve circles of r = 0.3 on a ring of radius 1.5 about the goal: neighbours are
    # 2 * 1.5 * sin(15 deg) = 0.776 m apart, a 0.176 m gap, narrower than the robot's
    # inflated 2 * (0.3 + 0.05) = 0.7 m: no path at that clearance.
    ring = [{"center": [5.0 + 1.5 * math.cos(a), 5.0 + 1.5 * math.sin(a)], "radius": 0.3}
            for a in np.arange(12) * math.pi / 6]
    world = _world([1.0, 1.0], [5.0, 5.0], ring, [0.0, 0.0, 10.0, 10.0])
    d = difficulty(world, resolution=0.1)
    assert not d.solvable and d.tortuosity == math.inf and d.path_length == math.inf
    assert math.isnan(d.closest_obstacle) and math.isnan(d.dispersion)
    assert math.isnan(d.characteristic_dimension) and math.isnan(d.path_visibility)
    assert 0.0 < d.average_visibility < 4.0  # the free cells are still measured
    # a robot of 0.05 m with no clearance fits through the 0.176 m gap
    small = _world([1.0, 1.0], [5.0, 5.0], ring, [0.0, 0.0, 10.0, 10.0], radius=0.05)
    assert difficulty(small, clearance=0.0, resolution=0.1).solvable


def test_bad_settings_are_refused():
    world = _world([0.5, 1.0], [1.5, 1.0], [], [0.0, 0.0, 2.0, 2.0])
    for kwargs in ({"rays": 7}, {"rays": 2}, {"resolution": 0.0}, {"ray_cap": -1.0}):
        with pytest.raises(ValueError):
            difficulty(world, **kwargs)


def test_the_kernel_runs_as_plain_python():
    # NUMBA_DISABLE_JIT=1 (for a debugger) gives the compiled kernel's rays exactly.
    code = ("import numpy as np; from bench.difficulty import ray_lengths; "
            "c = np.array([[1.0, 0.5], [-0.7, 0.2], [0.1, -1.3]]); "
            "p = np.array([[0.0, 0.0], [0.4, -0.2], [2.5, 2.5]]); "
            "print(repr(ray_lengths(p, 16, c, np.array([0.4, 0.3, 0.6]), "
            "np.array([-3.0, -3.0, 3.0, 3.0]), 2.0).tolist()))")
    out = {}
    for jit in ("0", "1"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": jit}
        out[jit] = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env,
                                  capture_output=True, text=True, check=True).stdout
    assert out["0"] == out["1"]
